"""Raw roll-out step rate of a scene's model, with no planner around it (the planner's ceiling).

    .venv/bin/python benchmarks/rollout.py krex-easy-2 --candidates 10 --steps 300 --repeats 20

Compares, in one run on the same random-action controls: mujoco.rollout on 2 threads, on 1 thread, and a
plain Python mj_step loop. Prints medians over the repeats.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import mujoco.rollout
import numpy as np

from rearrange import load_scene
from rearrange.robots import make_robot
from rearrange.world import World, physics_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene")
    parser.add_argument("--candidates", type=int, default=10)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    scene = load_scene(args.scene)
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    with World(scene, robot, physics) as world:
        model = world.model
        start = world.start_config()
        rng = np.random.default_rng(0)
        # every candidate a random action of exactly --steps steps
        actions = [a.truncated(args.steps) for a in robot.random_actions(rng, args.candidates)]
        actions = [type(a)(a.type, a.params, args.steps, a.object) for a in actions]
        plans = [robot.controls([a], start[: robot.dof]) for a in actions]
        steps = min(len(p) for p in plans)  # an arm's plan may stop early (a joint limit): cut all alike
        controls = np.stack([p[:steps] for p in plans])
        args.steps = steps
        state0 = world._full_states(np.repeat(start[None], args.candidates, axis=0))
    n = args.candidates * args.steps
    results = {}
    for nthread in (2, 1):
        datas = [mujoco.MjData(model) for _ in range(nthread)]
        with mujoco.rollout.Rollout(nthread=nthread) as pool:
            times = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                pool.rollout(model, datas, state0, controls)
                times.append(time.perf_counter() - t0)
        results[f"rollout, {nthread} thread{'s' if nthread > 1 else ''}"] = statistics.median(times)
    data = mujoco.MjData(model)
    times = []
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
    for _ in range(max(3, args.repeats // 4)):
        t0 = time.perf_counter()
        for c in range(args.candidates):
            mujoco.mj_setState(model, data, state0[c], spec)
            for s in range(args.steps):
                data.ctrl[:] = controls[c, s]
                mujoco.mj_step(model, data)
        times.append(time.perf_counter() - t0)
    results["python mj_step loop"] = statistics.median(times)
    base = results["python mj_step loop"]
    print(f"{scene.name}: {args.candidates} candidates x {args.steps} steps, nq={model.nq}, dt={physics.timestep}")
    for name, t in results.items():
        print(
            f"  {name:24s} {t * 1e3:8.1f} ms  {n / t / 1e3:8.1f} k steps/s  {t / n * 1e6:6.2f} us/step  "
            f"x{base / t:4.2f} vs loop"
        )


if __name__ == "__main__":
    main()
