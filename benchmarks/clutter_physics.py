"""Cost per physics step in clutter: 1, 5, 20 and 50 objects, with MuJoCo's island sleeping off and on.

    .venv/bin/python benchmarks/clutter_physics.py --objects 1,5,20,50 --candidates 200

For each object count, a fresh process builds a KRex floor with that many boxes and drums in a grid (the car
at its left edge), draws `--candidates` robot-centric random actions from the start with a fixed seed and
rolls them out through `World.simulate` in batches of 10 on one roll-out thread, as the planner does. It
prints the physics steps simulated, the wall time per step (all of `simulate`, and the part inside MuJoCo),
and the process's peak RSS, with MuJoCo's island sleeping off and on (`PhysicsOptions.sleep`: bodies at
rest for `mjMINAWAKE` steps stop being simulated until touched), and reports whether the candidates' ends
are the same bit for bit as without it, and on 1 and 2 roll-out threads.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np

from rearrange.robots import make_robot
from rearrange.robots.krex import KRexSpec
from rearrange.scene import Bounds, Goal, MovableObject, Scene
from rearrange.world import World, physics_for


def clutter_scene(n: int) -> Scene:
    """A floor with `n` objects in a grid of columns 1.2 m apart, the car at the left, the goal far away."""
    rows = max(1, math.ceil(math.sqrt(n / 2)))
    cols = math.ceil(n / rows)
    width = max(15.0, 4.0 + 1.2 * cols + 2.0)
    height = max(10.0, 1.2 * rows + 2.0)
    objects = []
    for i in range(n):
        x = 4.0 + 1.2 * (i // rows)
        y = height / 2 + 1.2 * ((i % rows) - (rows - 1) / 2)
        shape, size = ("box", (0.5, 0.5)) if i % 2 == 0 else ("cylinder", (0.25,))
        objects.append(MovableObject(f"o{i}", shape, size, (x, y, 0.0), 10.0))
    return Scene(
        f"clutter-{n}",
        f"{n} objects",
        Bounds((0.0, width), (0.0, height)),
        KRexSpec(pose=(1.5, height / 2, 0.0)),
        tuple(objects),
        (),
        (Goal.disk("o0", (width - 1.0, 1.0), 0.5),),
    )


def measure(n: int, candidates: int, sleep: bool, threads: int, seed: int) -> dict:
    """Roll out the candidates; steps, times, peak RSS and a digest of every candidate's end."""
    scene = clutter_scene(n)
    physics = replace(physics_for(scene), nthread=threads, sleep=sleep)
    robot = make_robot(scene, physics.timestep)
    rng = np.random.default_rng(seed)
    actions = robot.random_actions(rng, candidates)
    steps = physics_time = 0.0
    ends = []
    with World(scene, robot, physics) as world:
        start = world.start_config()
        t0 = time.perf_counter()
        for b in range(0, candidates, 10):
            batch = actions[b : b + 10]
            controls = [robot.lazy_controls([a], start[: robot.dof]) for a in batch]
            out = world.simulate(start[None], controls)
            steps += out.steps_simulated
            physics_time += out.physics_seconds
            ends.append(out.end.copy())
        wall = time.perf_counter() - t0
    digest = np.concatenate(ends)
    return {
        "objects": n,
        "sleep": sleep,
        "threads": threads,
        "steps": int(steps),
        "us_per_step": 1e6 * wall / steps,
        "physics_us_per_step": 1e6 * physics_time / steps,
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "ends_bytes": digest.tobytes().hex(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", default="1,5,20,50")
    parser.add_argument("--candidates", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--one", help=argparse.SUPPRESS)  # n,sleep,threads: measure in this process
    args = parser.parse_args()
    if args.one:
        n, sleep, threads = (int(v) for v in args.one.split(","))
        print(json.dumps(measure(n, args.candidates, bool(sleep), threads, args.seed)))
        return
    print(f"{'objects':>7s} {'sleep':>5s} {'steps':>9s} {'us/step':>8s} {'in MuJoCo':>9s} {'peak RSS':>9s}  ends")
    for n in (int(v) for v in args.objects.split(",")):
        results = {}
        for sleep, threads in ((0, 1), (1, 1), (1, 2)):
            cmd = [sys.executable, __file__, "--one", f"{n},{sleep},{threads}", "--candidates", str(args.candidates)]
            cmd += ["--seed", str(args.seed)]
            results[(sleep, threads)] = r = json.loads(
                subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            )
            same = ""
            if sleep:
                same = (
                    "same as without sleeping"
                    if r["ends_bytes"] == results[(0, 1)]["ends_bytes"]
                    else "differ from without"
                )
                if threads == 2:
                    same = (
                        "same on 1 and 2 threads"
                        if r["ends_bytes"] == results[(1, 1)]["ends_bytes"]
                        else "differ by threads"
                    )
            print(
                f"{n:7d} {'on' if sleep else 'off':>5s} {r['steps']:9d} {r['us_per_step']:8.1f} "
                f"{r['physics_us_per_step']:9.1f} {r['peak_mb']:7.0f} MB  {same}"
                + (f" ({threads} threads)" if threads > 1 else ""),
                flush=True,
            )


if __name__ == "__main__":
    main()
