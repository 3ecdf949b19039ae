"""Physics steps to a solution of the hybrid planner for several goal biases, over seeds, per scene.

    .venv/bin/python benchmarks/goal_bias.py krex-easy-3,krex-difficult-2 --values 0.1,0.3 --seeds 20

Counts physics steps and extensions, which a seed fixes unless a run stops at `--time-limit` first. Runs
that stop at `--max-iterations` or the time limit count as unsolved, with the steps they took. Roll-outs
use one thread, so two of these commands can share the machine's two cores.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from rearrange import load_scene, planner_options, solve
from rearrange.world import physics_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", help="comma-separated scene names or TOML files")
    parser.add_argument("--values", default="0.1,0.3", help="comma-separated goal biases")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=100)
    parser.add_argument("--max-iterations", type=int, default=2000, help="0: no cap")
    parser.add_argument("--time-limit", type=float, default=120.0)
    args = parser.parse_args()
    values = [float(v) for v in args.values.split(",")]
    cap = f"at most {args.max_iterations} extensions and " if args.max_iterations else ""
    print(f"{args.seeds} seeds from {args.first_seed}, {cap}{args.time_limit:g} s a run; physics steps in thousands")
    print(f"{'scene':18s} {'bias':>5s} {'solved':>7s} {'median':>7s} {'mean':>7s} {'p90':>7s} {'ext mean':>9s}")
    for name in args.scenes.split(","):
        scene = load_scene(name)
        physics = replace(physics_for(scene), nthread=1)
        for bias in values:
            steps, extensions, solved = [], [], 0
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                options = planner_options(
                    "hybrid",
                    seed=seed,
                    goal_bias=bias,
                    time_limit=args.time_limit,
                    max_iterations=args.max_iterations or None,
                )
                solution = solve(scene, options, physics)
                stats = solution.result.stats
                solved += solution.solved
                steps.append(stats.physics_steps / 1e3)
                extensions.append(stats.iterations)
            print(
                f"{scene.name:18s} {bias:5.2f} {solved:>4d}/{args.seeds:<2d} {np.median(steps):7.0f} "
                f"{np.mean(steps):7.0f} {np.percentile(steps, 90):7.0f} {np.mean(extensions):9.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
