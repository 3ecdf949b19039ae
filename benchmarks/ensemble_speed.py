"""How fast `rearrange robustness` replays a path in 100 perturbed worlds: all worlds of a group in the same
`mujoco.rollout` calls (the default, 100 a group) against one world at a time (a group of 1, so one call per
world and chunk, everything else the same). One roll-out thread.

    python benchmarks/ensemble_speed.py --scenes krex-easy-1,herb-easy-2 --worlds 100
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import rearrange.robustness as robustness
from rearrange.loader import load_scene
from rearrange.pipeline import solve
from rearrange.planner import planner_options
from rearrange.world import physics_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="krex-easy-1,herb-easy-2")
    parser.add_argument("--worlds", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    print("| scene | path steps | worlds | batched | one world at a time | steps/s batched |")
    print("|---|---|---|---|---|---|")
    for name in args.scenes.split(","):
        scene = load_scene(name)
        physics = replace(physics_for(scene), nthread=1)
        solution = solve(scene, planner_options("hybrid", seed=0, time_limit=60), physics)
        edges = [list(e.actions) for e in solution.result.edges]
        steps = sum(a.steps for e in edges for a in e) + len(edges) * physics.settle_steps
        times = {}
        for group in (100, 1):
            robustness.GROUP = group
            best = float("inf")
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                report = robustness.evaluate(scene, edges, args.worlds, 0, physics=physics, robot=solution.robot)
                best = min(best, time.perf_counter() - t0)
            times[group] = (best, report.steps_simulated)
        (batched, simulated), (single, _) = times[100], times[1]
        print(f"| {name} | {steps} | {args.worlds} | {batched:.2f} s | {single:.2f} s | {simulated / batched:,.0f} |")


if __name__ == "__main__":
    main()
