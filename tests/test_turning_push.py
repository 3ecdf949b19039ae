"""Pushes that turn an object toward its goal heading: the push moved off the object's centre turns it the
stated way in the physics, and the planner turns pushes only for an object whose heading goal does not hold."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import krex_scene
from rearrange import planner_options
from rearrange.loader import parse_scene
from rearrange.policy import turning
from rearrange.robots import make_robot, start_configuration
from rearrange.scene import Goal
from rearrange.world import World

PUSHER_SCENE = {
    "name": "pusher-turn",
    "world": {"bounds": {"x": [0.0, 6.0], "y": [0.0, 4.0]}},
    "robot": {"type": "pusher", "shape": "cylinder", "size": [0.15], "pose": [0.8, 2.0, 0.0]},
    "objects": [{"name": "box", "shape": "box", "size": [0.4, 0.4], "pose": [2.0, 2.0, 0.0], "mass": 5.0}],
    "goal": {"object": "box", "center": [4.5, 2.0], "radius": 0.3},
}


def box_yaw_after_push(scene, turn: float) -> float:
    """The box's heading (degrees) after a noise-free push toward a point 4 m (car) or 2.5 m (pusher) ahead."""
    robot = make_robot(scene)
    start = start_configuration(scene, robot)
    dof = robot.dof
    pose = start[dof : dof + 3]
    target = pose[:2] + np.array([4.0 if scene.robot.type == "krex" else 2.5, 0.0])
    actions = robot.push(None, start[:dof], 0, pose, target, None, turn=turn)
    with World(scene, robot) as world:
        out = world.simulate(start[None], [robot.controls(actions, start[:dof])])
    assert out.ok[0]
    return math.degrees(out.end[0][dof + 2])


@pytest.mark.parametrize("robot", ["krex", "pusher"])
def test_a_push_off_the_centre_turns_the_box_the_stated_way_and_a_centred_one_does_not(robot):
    scene = krex_scene() if robot == "krex" else parse_scene(PUSHER_SCENE, source="pusher-turn.toml")
    assert abs(box_yaw_after_push(scene, 0.0)) < 3.0
    left_of_centre, right_of_centre = box_yaw_after_push(scene, -0.5), box_yaw_after_push(scene, 0.5)
    assert right_of_centre > 20.0  # pushed right of its centre: counterclockwise
    assert left_of_centre < -20.0


def heading_scene(box_yaw: float, goal_yaw: float = 0.0, tolerance: float = 0.2):
    scene = krex_scene()
    box = dataclasses.replace(scene.objects[0], pose=(6.0, 5.0, box_yaw))
    goal = dataclasses.replace(Goal.disk("box", (12.0, 5.0), 0.5), yaw=goal_yaw, yaw_tolerance=tolerance)
    return dataclasses.replace(scene, objects=(box,), goals=(goal,))


def test_pushes_turn_toward_an_unmet_heading_the_short_way_in_the_stated_share():
    rng = np.random.default_rng(5)
    n = 4000
    # the box at +0.5 rad, the goal at 0: turn clockwise (negative); the box at -3 rad, the goal at +3 rad:
    # the short way is clockwise across -pi (3 - (-3) = 6 rad is -0.28 rad wrapped); the box at -0.5: counter-
    # clockwise
    for box_yaw, goal_yaw, sign in ((0.5, 0.0, -1.0), (-3.0, 3.0, -1.0), (-0.5, 0.0, 1.0)):
        scene = heading_scene(box_yaw, goal_yaw)
        turns = np.array([turning(rng, scene, 0, np.array([6.0, 5.0, box_yaw]), 0.3) for _ in range(n)])
        chosen = turns[turns != 0.0]
        sd = math.sqrt(n * 0.3 * 0.7)
        assert abs(len(chosen) - 0.3 * n) <= 5 * sd
        assert np.all(np.sign(chosen) == sign) and np.all((np.abs(chosen) >= 0.2) & (np.abs(chosen) <= 0.8))


def test_no_turn_and_no_draw_when_the_heading_holds_or_there_is_none():
    for scene, yaw in ((heading_scene(0.1), 0.1), (krex_scene(), 0.9)):
        rng = np.random.default_rng(1)
        assert all(turning(rng, scene, 0, np.array([6.0, 5.0, yaw]), 1.0) == 0.0 for _ in range(50))
        assert rng.random() == np.random.default_rng(1).random()  # nothing was drawn
    assert planner_options("hybrid", preset="paper").turn_push == 0.0
