"""Time to turn one extension's candidates into per-step controls (HERB: the IK loops), without physics.

    .venv/bin/python benchmarks/controls.py herb-easy-1 --sets 20
    .venv/bin/python benchmarks/controls.py krex-easy-2 --sets 200

Each set is 5 random and 5 push candidates from the scene's start; prints the median time per set. For a
robot with lazy controls (the car) it also prints the time to make only each candidate's first roll-out
chunk (`--first-rows`), which is all a candidate that hits something early costs.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from rearrange import load_scene, planner_options
from rearrange.robots import make_robot
from rearrange.world import physics_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene")
    parser.add_argument("--sets", type=int, default=20)
    parser.add_argument("--first-rows", type=int, default=25, help="rows of the first chunk (the world's default)")
    args = parser.parse_args()
    scene = load_scene(args.scene)
    robot = make_robot(scene, physics_for(scene).timestep)  # compiles (or loads) the robot's numba loops first
    start = robot.start_config(scene)
    rng = np.random.default_rng(7)
    box, goal = np.array(scene.objects[scene.target_index].pose), np.array(scene.goal.center)
    noise = planner_options().noise
    times, first_times, rows = [], [], 0
    lazy = getattr(robot, "lazy_controls", None)
    for _ in range(args.sets):
        candidates = [robot.random_actions(rng, 1) for _ in range(5)]
        candidates += [robot.push(rng, start, scene.target_index, box, goal, noise) for _ in range(5)]
        t0 = time.perf_counter()
        rows += sum(len(robot.controls(c, start)) for c in candidates)
        times.append(time.perf_counter() - t0)
        if lazy is not None:
            t0 = time.perf_counter()
            for c in candidates:
                lazy(c, start).segment(0, args.first_rows)
            first_times.append(time.perf_counter() - t0)
    print(
        f"{scene.name}: median {statistics.median(times) * 1e3:.2f} ms per set of 10 candidates "
        f"({rows / args.sets:.0f} control rows per set)"
    )
    if first_times:
        print(
            f"{scene.name}: median {statistics.median(first_times) * 1e3:.3f} ms per set for the first "
            f"{args.first_rows} rows of each candidate"
        )


if __name__ == "__main__":
    main()
