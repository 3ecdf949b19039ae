"""Solved count, median plan time and physics share per planner over several seeds, on one scene.

    .venv/bin/python benchmarks/planners.py krex-easy-1 --seeds 10 --time-limit 60

Runs sequentially in this process (one run at a time, so timings are not disturbed by each other).
"""

from __future__ import annotations

import argparse
import statistics

from rearrange import load_scene, planner_options, solve
from rearrange.planner import PLANNERS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--planners", default=",".join(PLANNERS))
    args = parser.parse_args()
    scene = load_scene(args.scene)
    print(f"{scene.name}: {args.seeds} seeds, {args.time_limit:g} s limit")
    print(f"{'planner':16s} {'solved':>7s} {'median s':>9s} {'mean s':>8s} {'physics share':>14s} {'iterations':>11s}")
    for name in args.planners.split(","):
        times, shares, solved, iters = [], [], 0, []
        for seed in range(args.seeds):
            sol = solve(scene, planner_options(name, seed=seed, time_limit=args.time_limit))
            st = sol.document["stats"]
            solved += sol.solved
            times.append(st["plan_time"] if sol.solved else args.time_limit)
            shares.append(st["physics_share"])
            iters.append(st["iterations"])
        print(
            f"{name:16s} {solved:>4d}/{args.seeds:<2d} {statistics.median(times):9.2f} {statistics.mean(times):8.2f} "
            f"{statistics.median(shares):14.2f} {statistics.median(iters):11.0f}",
            flush=True,
        )
    print("(unsolved runs count at the time limit in the median and mean)")


if __name__ == "__main__":
    main()
