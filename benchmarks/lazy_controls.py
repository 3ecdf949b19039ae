"""The planner's own time with a robot's lazy controls against the same controls made whole up front.

    .venv/bin/python benchmarks/lazy_controls.py krex-easy-2 krex-difficult-1 krex-difficult-3 --iterations 60 --seeds 3

For each scene and seed, the hybrid planner runs a fixed number of extensions (the goal moved out of reach)
twice in one process, alternating: once as it plans (controls made chunk by chunk as the roll-out reaches
them), once with each candidate's controls made whole before its roll-out. Plans are the same bit for bit;
prints the median time per extension spent outside MuJoCo, and the physics steps per candidate (short
roll-outs are where lazy controls pay).
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import replace

from rearrange import load_scene
from rearrange.planner import plan_with, planner_options
from rearrange.robots import make_robot
from rearrange.scene import Goal
from rearrange.world import World, physics_for


class WholeControls:
    """The robot without its `lazy_controls`, so the planner makes every candidate's controls up front."""

    def __init__(self, robot):
        self._robot = robot

    def __getattr__(self, name):
        if name == "lazy_controls":
            raise AttributeError(name)
        return getattr(self._robot, name)


def own_time_per_extension(scene, seed: int, iterations: int, lazy: bool) -> tuple[float, float]:
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    options = planner_options("hybrid", seed=seed, max_iterations=iterations, time_limit=1e9, goal_bias=0.0)
    unreachable = replace(scene, goals=(Goal.disk(scene.goal.object, (1e6, 1e6), scene.goal.radius),))
    with World(scene, robot, physics) as world:
        result = plan_with(unreachable, robot if lazy else WholeControls(robot), world, world.start_config(), options)
    st = result.stats
    return (st.plan_time - st.physics_time) / st.iterations * 1e3, st.physics_steps / st.candidates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="+")
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    for name in args.scenes:
        scene = load_scene(name)
        times: dict[bool, list[float]] = {True: [], False: []}
        steps = []
        for seed in range(args.seeds):
            for lazy in (False, True):
                ms, per_candidate = own_time_per_extension(scene, seed, args.iterations, lazy)
                times[lazy].append(ms)
            steps.append(per_candidate)
        whole, lazy = statistics.median(times[False]), statistics.median(times[True])
        print(
            f"{name}: planner's own time per extension {whole:.2f} ms with whole controls, {lazy:.2f} ms lazy "
            f"({lazy / whole:.2f}x); {statistics.median(steps):.0f} physics steps per candidate"
        )


if __name__ == "__main__":
    main()
