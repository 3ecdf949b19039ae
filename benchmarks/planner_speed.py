"""Where plan time goes: extension and candidate rates, physics share, and the batched roll-out speed-up.

    .venv/bin/python benchmarks/planner_speed.py krex-easy-2 herb-easy-2 --iterations 60

For each scene, in one run:
- the hybrid planner for a fixed number of extensions (no goal stop): extensions/s, candidates/s,
  physics steps per second of plan time, the share of plan wall time spent inside MuJoCo roll-outs (some
  roll-out thread in MuJoCo), the roll-out threads' own share (their time in MuJoCo over threads x plan
  time: below the first while one thread runs Python or waits for the other), and the planner's own time
  (outside MuJoCo) per extension;
- the same model's raw roll-out rate with no planner around it (the ceiling);
- the same candidates rolled out as one batch on 2 threads vs one at a time on 1 thread (candidates/s),
  and the time `World.simulate` spends outside MuJoCo per batch (validity checks, bookkeeping).
Medians over --repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import replace

import numpy as np

from rearrange import load_scene
from rearrange.planner import plan_with, planner_options, primitive_candidate, sample_configuration
from rearrange.robots import make_robot
from rearrange.scene import Goal
from rearrange.world import World, physics_for


def planner_rates(scene, iterations: int, seed: int) -> dict:
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    # the goal is moved out of reach (and not sampled) so every run does exactly `iterations` extensions
    options = planner_options("hybrid", seed=seed, max_iterations=iterations, time_limit=1e9, goal_bias=0.0)
    with World(scene, robot, physics) as world:
        start = world.start_config()
        unreachable = replace(scene, goals=(Goal.disk(scene.goal.object, (1e6, 1e6), scene.goal.radius),))
        result = plan_with(unreachable, robot, world, start, options)
    st = result.stats
    return {
        "extensions/s": st.iterations / st.plan_time,
        "candidates/s": st.candidates / st.plan_time,
        "physics steps/s of plan time": st.physics_steps / st.plan_time,
        "share in MuJoCo": st.physics_time / st.plan_time,
        "roll-out threads' share in MuJoCo": st.physics_thread_time / (physics.nthread * st.plan_time),
        "planner's own time per extension (ms)": (st.plan_time - st.physics_time) / st.iterations * 1e3,
        "raw roll-out steps/s (in the planner)": st.physics_steps / st.physics_time,
    }


def candidate_batches(scene, n_batches: int, seed: int) -> list[tuple[np.ndarray, list[np.ndarray]]]:
    """Extensions' worth of hybrid candidates (controls) from the start configuration."""
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    rng = np.random.default_rng(seed)
    options = planner_options("hybrid")
    with World(scene, robot, physics) as world:
        start = world.start_config()
    batches = []
    for _ in range(n_batches):
        x_rand = sample_configuration(rng, robot, scene, options.goal_bias)
        cands = [
            robot.random_actions(rng, 1)
            if rng.random() < 0.5
            else primitive_candidate(rng, robot, scene, start, x_rand, scene.target_index, options)
            for _ in range(options.k)
        ]
        batches.append((start, [robot.controls(c, start[: robot.dof]) for c in cands]))
    return batches


def batch_vs_sequential(scene, batches) -> dict:
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    out = {}
    n = sum(len(c) for _, c in batches)
    with World(scene, robot, replace(physics, nthread=2)) as world:
        physics_seconds = 0.0
        t0 = time.perf_counter()
        for start, controls in batches:
            physics_seconds += world.simulate(start[None], controls).physics_seconds
        elapsed = time.perf_counter() - t0
        out["batch, 2 threads (candidates/s)"] = n / elapsed
        out["simulate's own time per batch (ms)"] = (elapsed - physics_seconds) / len(batches) * 1e3
    with World(scene, robot, replace(physics, nthread=1)) as world:
        t0 = time.perf_counter()
        for start, controls in batches:
            for c in controls:
                world.simulate(start[None], [c])
        out["one at a time, 1 thread (candidates/s)"] = n / (time.perf_counter() - t0)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="+")
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batches", type=int, default=20)
    args = parser.parse_args()
    for name in args.scenes:
        scene = load_scene(name)
        rows: dict[str, list[float]] = {}
        for r in range(args.repeats):
            for key, value in planner_rates(scene, args.iterations, seed=r).items():
                rows.setdefault(key, []).append(value)
            for key, value in batch_vs_sequential(scene, candidate_batches(scene, args.batches, seed=r)).items():
                rows.setdefault(key, []).append(value)
        print(
            f"{scene.name} ({scene.robot.type}, {len(scene.objects)} objects, dt {physics_for(scene).timestep} s): "
            f"medians of {args.repeats} repeats"
        )
        for key, values in rows.items():
            v = statistics.median(values)
            digits = 3 if v < 10 else 1 if v < 1000 else 0
            print(f"  {key:44s} {v:12.{digits}f}")
        batch = statistics.median(rows["batch, 2 threads (candidates/s)"])
        single = statistics.median(rows["one at a time, 1 thread (candidates/s)"])
        print(f"  {'batch speed-up over one at a time':44s} {batch / single:12.2f}x")


if __name__ == "__main__":
    main()
