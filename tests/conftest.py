"""Shared helpers: small KRex scenes built in code."""

from __future__ import annotations

import pytest

from rearrange.robots.krex import KRexSpec
from rearrange.scene import Bounds, Goal, MovableObject, Obstacle, Scene


def krex_scene(
    robot=(2.0, 5.0, 0.0), objects=None, obstacles=(), goal=("box", (12.0, 5.0), 0.5), name="test-scene"
) -> Scene:
    """A 15 x 10 m floor with the car and, by default, one 10 kg box straight ahead."""
    if objects is None:
        objects = (MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0),)
    return Scene(
        name,
        "",
        Bounds((0.0, 15.0), (0.0, 10.0)),
        KRexSpec(pose=tuple(robot)),
        tuple(objects),
        tuple(obstacles),
        (Goal.disk(goal[0], tuple(goal[1]), goal[2]),),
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
    """A KRex scene built in code as the TOML text a user would write, for tests of the command line."""
    lines = [
        f'name = "{scene.name}"',
        "[world]",
        f"bounds = {{ x = {list(scene.bounds.x)}, y = {list(scene.bounds.y)} }}",
        "[robot]",
        'type = "krex"',
        f"pose = {list(scene.robot.pose)}",
    ]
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
    "test_invalid_steps.py",
    "test_krex_rows.py",
    "test_paper_numbers.py",
    "test_path_format.py",
    "test_planner.py",
    "test_planner_parts.py",
    "test_robot_parts.py",
    "test_scene.py",
    "test_scene_errors.py",
    "test_stats_known.py",
    "test_store_concurrency.py",
    "test_store_rows.py",
    "test_survival_known.py",
    "test_validity.py",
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
}


def pytest_collection_modifyitems(items):
    for item in items:
        if item.path.name in CORE_FILES and item.originalname not in NOT_CORE:
            item.add_marker(pytest.mark.core)
