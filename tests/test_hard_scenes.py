"""The bundled `hard` scenes: each has a solution, a path found once by the planner and kept in tests/data/hard,
which still replays to the goal in a fresh world."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rearrange.loader import load_scene
from rearrange.path import edges_from_document, replay
from rearrange.robots import make_robot, start_configuration
from rearrange.scene import bundled_scene_names
from rearrange.world import physics_for

PATHS = Path(__file__).parent / "data" / "hard"
HARD = [n for n in bundled_scene_names() if "hard" in load_scene(n).tags]


def test_the_hard_scenes_are_bundled_and_tagged():
    assert set(HARD) >= {
        "krex-hard-maze",
        "krex-hard-pocket",
        "krex-hard-crowd",
        "herb-hard-clutter",
        "herb-hard-reach",
        "herb-hard-edge",
    }
    assert len(load_scene("krex-hard-crowd").objects) == 10
    assert len(load_scene("herb-hard-clutter").objects) >= 7  # the box and six or more in the way


@pytest.mark.parametrize("name", HARD)
def test_a_found_path_replays_to_the_goal(name):
    doc = json.loads((PATHS / f"{name}.json").read_text())
    scene = load_scene(name)
    # the paths were found awake (also in the scenes that sleep by default) and with the arm held at once
    physics = physics_for(scene, sleep=False, stop_time=0.0)
    robot = make_robot(scene, physics.timestep)
    edges = edges_from_document(doc, scene, str(PATHS / f"{name}.json"), robot)
    result = replay(scene, start_configuration(scene, robot), edges, physics, robot)
    assert result.valid and result.reached_goal, result.problem
