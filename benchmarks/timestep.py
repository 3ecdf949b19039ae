"""Time step and settle length: how coarse can the planner's physics be before its paths stop being real?

    .venv/bin/python benchmarks/timestep.py krex-easy-1 krex-easy-2 --timesteps 0.005,0.01,0.02,0.04 \
        --settles 0.05,0.15,0.3 --seeds 5 --time-limit 30

For each scene, time step dt and settle time: the hybrid planner on --seeds seeds with that physics, then
every solved path re-timed (each action's steps scaled by dt / dt_ref) and replayed in a reference physics
(--reference-timestep, settle 0.3 s). A coarse setting is only useful if its paths still replay validly to
the goal there. Prints, per setting: solved runs, the median physics steps and plan time of the solved
runs, and how many of their paths transfer to the reference physics.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import replace

from rearrange import load_scene, planner_options, solve
from rearrange.path import replay
from rearrange.robots import Action
from rearrange.world import physics_for


def retimed(actions, factor: float) -> list[Action]:
    return [Action(a.type, a.params, max(1, round(a.steps * factor)), a.object) for a in actions]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="+")
    parser.add_argument("--timesteps", default="0.005,0.01,0.02,0.04")
    parser.add_argument("--settles", default="0.05,0.15,0.3")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--time-limit", type=float, default=30.0)
    parser.add_argument("--reference-timestep", type=float, default=0.0025)
    args = parser.parse_args()
    for name in args.scenes:
        scene = load_scene(name)
        base = physics_for(scene)
        reference = replace(base, timestep=args.reference_timestep, settle_time=0.3)
        print(
            f"{scene.name}: hybrid, {args.seeds} seeds, {args.time_limit:g} s limit; "
            f"reference dt {reference.timestep:g} s, settle {reference.settle_time:g} s"
        )
        print(
            f"{'dt s':>7s} {'settle s':>9s} {'solved':>7s} {'median steps':>13s} {'median time s':>14s} "
            f"{'replay at reference':>20s}"
        )
        for dt in (float(v) for v in args.timesteps.split(",")):
            for settle in (float(v) for v in args.settles.split(",")):
                physics = replace(base, timestep=dt, settle_time=settle)
                steps, times, transferred, solved = [], [], 0, 0
                for seed in range(args.seeds):
                    sol = solve(scene, planner_options("hybrid", seed=seed, time_limit=args.time_limit), physics)
                    if not sol.solved:
                        continue
                    solved += 1
                    steps.append(sol.document["stats"]["physics_steps"])
                    times.append(sol.document["stats"]["plan_time"])
                    edges = [retimed(e.actions, dt / reference.timestep) for e in sol.result.edges]
                    check = replay(scene, sol.result.start, edges, reference)
                    transferred += check.valid and check.reached_goal
                median = lambda xs: statistics.median(xs) if xs else float("nan")  # noqa: E731
                print(
                    f"{dt:7.4f} {settle:9.2f} {solved:>4d}/{args.seeds:<2d} {median(steps):13,.0f} "
                    f"{median(times):14.2f} {transferred:>11d}/{solved:<2d}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
