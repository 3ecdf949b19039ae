"""Shared helpers: small scenes built in code (the car's by default) and written as TOML."""

from __future__ import annotations

import dataclasses
import json

import pytest

from rearrange.robots.krex import KRexSpec
from rearrange.scene import Bounds, Goal, MovableObject, Obstacle, Scene


def krex_scene(
    robot=(2.0, 5.0, 0.0),
    objects=None,
    obstacles=(),
    goal=("box", (12.0, 5.0), 0.5),
    name="test-scene",
    bounds=((0.0, 15.0), (0.0, 10.0)),
    description="",
    tags=(),
) -> Scene:
    """A 15 x 10 m floor with the car and, by default, one 10 kg box straight ahead. `robot` is the car's
    start pose, or any robot's spec."""
    if objects is None:
        objects = (MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0),)
    spec = robot if hasattr(robot, "type") else KRexSpec(pose=tuple(robot))
    return Scene(
        name,
        description,
        Bounds(*bounds),
        spec,
        tuple(objects),
        tuple(obstacles),
        (Goal.disk(goal[0], tuple(goal[1]), goal[2]),),
        tags=tuple(tags),
    )


def wall(x: float, y: float = 5.0, length: float = 4.0, name: str = "wall") -> Obstacle:
    return Obstacle(name, "box", (0.3, length), (x, y, 0.0))


def sealing_walls() -> tuple[Obstacle, ...]:
    """Four walls around the default box at (6, 5): the car may not touch them, so no plan exists."""
    return (
        wall(5.4, 5.0, 1.6, "w1"),
        wall(6.6, 5.0, 1.6, "w2"),
        Obstacle("w3", "box", (1.5, 0.3), (6.0, 4.1, 0.0)),
        Obstacle("w4", "box", (1.5, 0.3), (6.0, 5.9, 0.0)),
    )


def scene_toml(scene: Scene) -> str:
    """A scene built in code (one disk goal) as the TOML text a user would write: the robot's table holds its
    type, its start and whatever differs from its spec's defaults."""
    lines = [f'name = "{scene.name}"']
    if scene.description:
        lines.append(f"description = {json.dumps(scene.description)}")
    if scene.tags:
        lines.append(f"tags = {json.dumps(list(scene.tags))}")
    lines += [
        "[world]",
        f"bounds = {{ x = {list(scene.bounds.x)}, y = {list(scene.bounds.y)} }}",
        "[robot]",
        f'type = "{scene.robot.type}"',
    ]
    for f in dataclasses.fields(scene.robot):  # type: ignore[arg-type]
        value = getattr(scene.robot, f.name)
        if f.name != "type" and (f.default is dataclasses.MISSING or value != f.default):
            lines.append(f"{f.name} = {json.dumps(list(value) if isinstance(value, tuple) else value)}")
    for table, bodies in (("objects", scene.objects), ("obstacles", scene.obstacles)):
        for b in bodies:
            lines += [
                f"[[{table}]]",
                f'name = "{b.name}"',
                f'shape = "{b.shape}"',
                f"size = {list(b.size)}",
                f"pose = {list(b.pose)}",
            ] + ([f"mass = {b.mass}"] if table == "objects" else [])
    g = scene.goal
    lines += ["[goal]", f'object = "{g.object}"', f"center = {list(g.center)}", f"radius = {g.radius}"]
    return "\n".join(lines) + "\n"


def interrupt_once_shown(args: list[str], marker: bytes, pause: float = 0.0) -> tuple[int, bytes]:
    """Run `python -m rearrange ARGS` with stderr on a terminal, so its live progress line shows; send
    Ctrl-C once `marker` has appeared (then `pause` s more), however long the start takes on a loaded
    machine. Returns the exit code and what stderr showed."""
    import os
    import pty
    import signal
    import subprocess
    import sys
    import time

    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "rearrange", *args], stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    seen = b""
    deadline = time.monotonic() + 120
    try:
        while marker not in seen and time.monotonic() < deadline:
            seen += os.read(master, 4096)
        time.sleep(pause)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
    finally:
        os.close(master)
    return proc.returncode, seen


def run_cli(capsys, *argv):
    """Run the `rearrange` command line in-process: (exit code, stdout, stderr)."""
    from rearrange.cli import main

    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse errors exit directly
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture
def scene_factory():
    return krex_scene


# The `core` subset (`pytest -m core`): fast, in-process tests (each well under 2 s) of the core modules, which
# mutation testing runs for every mutant (TESTING.md). Whole files, less the slow tests named here.
CORE_FILES = {
    "test_bench_spec.py",
    "test_extension_choice.py",
    "test_fuzz_scenes.py",
    "test_goal_conditions.py",
    "test_goal_regions.py",
    "test_goals.py",
    "test_herb.py",
    "test_herb_parts.py",
    "test_invalid_steps.py",
    "test_krex.py",
    "test_krex_rows.py",
    "test_paper_numbers.py",
    "test_path_format.py",
    "test_planner.py",
    "test_planner_parts.py",
    "test_pusher_parts.py",
    "test_robot_parts.py",
    "test_routes.py",
    "test_scene.py",
    "test_scene_checks.py",
    "test_scene_errors.py",
    "test_stats_known.py",
    "test_store_concurrency.py",
    "test_store_rows.py",
    "test_survival.py",
    "test_survival_known.py",
    "test_validity.py",
    "test_wam_ik.py",
    "test_world.py",
}
NOT_CORE = {
    "test_clearing_a_doorway_plans_and_replays",
    "test_goal_samples_put_objects_in_their_regions_and_headings",
    "test_two_goals_plan_replay_and_the_path_file_records_each_condition",
    "test_keep_valid_adds_every_valid_candidate_and_its_paths_still_replay",
    "test_loader_accepts_or_rejects_with_one_line",
    "test_mjcf_model_matches_the_kinematics",
    "test_named_planners_differ_in_their_action_mix",
    "test_compiling_the_loops_compiles_them_for_the_arguments_the_arm_passes",
}


def pytest_collection_modifyitems(items):
    for item in items:
        if item.path.name in CORE_FILES and item.originalname not in NOT_CORE:
            item.add_marker(pytest.mark.core)


def push_then_plan(target=(12.0, 5.0)):
    """A planner for `rearrange.execute.execute`: its first plan is the straight push of the box from the
    scene's start to `target`; a replan (from a start) plans with `pipeline.solve`."""
    import numpy as np

    from rearrange.path import replay
    from rearrange.pipeline import Solution, solve
    from rearrange.planner import Edge, PlanResult, PlanStats
    from rearrange.robots import make_robot, start_configuration

    def planner(scene, options, physics, start, warm_start=()):
        if start is not None:
            return solve(scene, options, physics, start=start, warm_start=warm_start)
        robot = make_robot(scene, physics.timestep)
        config = start_configuration(scene, robot)
        actions = robot.push(np.random.default_rng(0), config[:3], 0, config[3:6], np.array(target, float), None)
        checked = replay(scene, config, [actions], physics, robot)
        result = PlanResult(True, config, [Edge(tuple(actions), checked.edge_ends[0])], PlanStats())
        return Solution(True, {}, result, checked, robot)

    return planner


def replanned_execution(folder) -> tuple[str, str]:
    """(scene file, execution file) of an execution that replans once, deterministically: the first plan pushes
    the box only to (9, 5), short of the goal at (12, 5), in a true world equal to the nominal one; when it
    has run out, the planner plans the rest from where the execution stands."""
    import numpy as np

    from rearrange.ensemble import Draw
    from rearrange.execute import execute
    from rearrange.loader import load_scene
    from rearrange.path import write_path
    from rearrange.planner import planner_options

    scene_file = folder / "scene.toml"
    scene_file.write_text(scene_toml(krex_scene()) + "[uncertainty]\n")
    scene = load_scene(str(scene_file))
    world = Draw(0, 0, np.zeros((1, 3)), np.ones(1), np.ones(1), 0.0)
    options = planner_options("hybrid", seed=0, time_limit=30.0, max_iterations=2000)
    run = execute(scene, options, world, replan=True, planner=push_then_plan((9.0, 5.0)))
    assert run.goal_reached and len(run.replans) == 1, (run.failure, run.replans)
    out = folder / "execution.json"
    write_path(run.document, out)
    return str(scene_file), str(out)
