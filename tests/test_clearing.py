"""Pushes that clear a goal region (`clear_goal`): which objects are in the way of an unmet goal, where
their pushes aim, and that such a push, rolled out, moves the object out of the goal."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import krex_scene
from rearrange.clearing import goal_intruders
from rearrange.options import planner_options
from rearrange.policy import PUSH_OTHER, build_candidate
from rearrange.robots import make_robot, start_configuration
from rearrange.scene import Disk, KeepClear, MovableObject
from rearrange.state import StateLayout
from rearrange.world import PhysicsOptions, World

BOX = MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0)  # radius hypot(0.25, 0.25) = 0.354


def crate(x, y, name="crate"):
    return MovableObject(name, "box", (0.6, 0.8), (x, y, 0.0), 20.0)  # radius 0.5


def intruders(scene, config=None):
    robot = make_robot(scene, 0.01)
    config = start_configuration(scene, robot) if config is None else config
    return [
        (scene.objects[j].name, aim) for j, aim in goal_intruders(scene, StateLayout(3, len(scene.objects)), config)
    ]


def test_an_object_in_the_goal_is_pushed_out_sideways_of_the_box_s_way_in():
    # The box comes from the left along y = 5; the crate sits in the goal (12, 5), r 0.5, a little above the
    # centre line, so it goes up, out by its diameter (1.0) plus the box's radius (0.354) beyond the edge.
    scene = krex_scene(objects=(BOX, crate(12.1, 5.2)))
    [(name, aim)] = intruders(scene)
    assert name == "crate"
    np.testing.assert_allclose(aim, [12.0, 5.0 + 0.5 + 1.0 + math.hypot(0.25, 0.25)], atol=1e-9)


def test_the_push_goes_the_other_way_when_its_side_leaves_the_bounds():
    # Bounds y in [0, 7]: up would put the crate's centre at y = 6.85, within 0.5 of the top; down fits.
    scene = krex_scene(objects=(BOX, crate(12.1, 5.2)), bounds=((0.0, 15.0), (0.0, 7.0)))
    [(_, aim)] = intruders(scene)
    np.testing.assert_allclose(aim, [12.0, 5.0 - 1.5 - math.hypot(0.25, 0.25)], atol=1e-9)


def test_only_objects_near_an_unmet_goal_are_in_the_way():
    # In the way: centre within 0.5 + 0.354 of the disk's edge, i.e. closer than 1.354 m to (12, 5).
    near = crate(12.0, 5.0 + 1.30, "near")
    far = crate(12.0, 5.0 + 1.40, "far")
    scene = krex_scene(objects=(BOX, near, far))
    assert [name for name, _ in intruders(scene)] == ["near"]
    # With the box in the goal the condition holds, and nothing is in its way.
    config = start_configuration(scene, make_robot(scene, 0.01))
    config[3:5] = (12.0, 5.0)
    assert intruders(scene, config) == []


def test_an_object_in_a_keep_clear_region_is_pushed_straight_out():
    scene = krex_scene(objects=(BOX, crate(3.0, 8.3)))
    scene = replace(scene, keep_clear=(KeepClear(Disk((3.0, 8.0), 0.4)),))
    [(name, aim)] = intruders(scene)
    assert name == "crate"
    np.testing.assert_allclose(aim, [3.0, 8.0 + 0.4 + 1.0], atol=1e-9)  # through the crate, its diameter out


@pytest.mark.parametrize("share", [0.0, 1.0])
def test_a_clearing_push_rolled_out_moves_the_object_out_of_the_goal(share):
    # The car at the start, the crate in the goal and the box on the way: a push of another object with
    # clear_goal 1 pushes the crate, and it ends out of the goal; with 0 it is an ordinary push of the crate
    # toward its pose in x_rand, here where it already is, so it stays in.
    scene = krex_scene(robot=(9.0, 3.0, 0.0), objects=(BOX, crate(12.1, 5.2)))
    robot = make_robot(scene, 0.01)
    start = start_configuration(scene, robot)
    options = planner_options("hybrid", clear_goal=share)
    ends = []
    with World(scene, robot, PhysicsOptions(nthread=1)) as world:
        for seed in range(4):
            actions = build_candidate(PUSH_OTHER, 1, np.random.default_rng(seed), robot, scene, start, start, options)
            out = world.simulate(start[None], [robot.controls(actions, start)])
            if out.ok[0]:
                ends.append(math.hypot(out.end[0][6] - 12.0, out.end[0][7] - 5.0))
    assert ends, "no push could be rolled out"
    if share:
        assert min(ends) > 0.5, ends  # every rolled-out push left the crate's centre outside the goal
    else:
        assert max(ends) < 0.5, ends
