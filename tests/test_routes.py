"""Routes of the goal's object round the static obstacles (`rearrange.routes`) and the goal samples that
follow them (`goal_route`): the way goes round a wall, never through it, and ends in the goal; samples lie
ahead along it; a plan guided by it reaches the goal and replays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import krex_scene, wall
from rearrange.path import replay
from rearrange.pipeline import solve
from rearrange.planner import planner_options, sample_configuration
from rearrange.robots import make_robot, start_configuration
from rearrange.routes import route_field, route_guide
from rearrange.scene import MovableObject

# A wall across the floor from its bottom edge (y = 0) up to y = 8, at x = 9, 0.3 m thick: the box (0.5 m
# square, inscribed radius 0.25) at (6, 5) reaches the goal at (12, 5) only over the wall's top end, through
# the 2 m gap between it and the floor's top edge at y = 10.
WALL = wall(9.0, y=4.0, length=8.0)
BOX_RADIUS = 0.25
# the shortest way for the box's centre: to the top of the wall grown by the box's radius, across it, and
# down to the goal disk's edge
OVER_THE_TOP = 2 * math.hypot(9.0 - 0.15 - BOX_RADIUS - 6.0, 8.0 + BOX_RADIUS - 5.0) + 0.3 + 2 * BOX_RADIUS - 0.5


def walled_scene():
    return krex_scene(obstacles=(WALL,))


def clearance_from_wall(x, y):
    """Distance of a point from the wall's footprint, computed here from its corners."""
    dx = max(abs(x - 9.0) - 0.15, 0.0)
    dy = max(y - 8.0, 0.0, -y)
    return math.hypot(dx, dy)


def walk(field, start, step=0.25, limit=400):
    """The points of the way from `start`, `step` metres of route apart, up to the goal's cell."""
    points = [start]
    for _ in range(limit):
        nxt = field.ahead(*points[-1], step)
        if nxt == points[-1]:
            break
        points.append(nxt)
    return points


def test_the_way_goes_over_the_wall_s_end_never_through_it_and_ends_in_the_goal():
    scene = walled_scene()
    field = route_field(scene, scene.goals[0])
    assert field is not None
    points = walk(field, (6.0, 5.0))
    assert len(points) > 10
    for x, y in points[1:]:
        assert clearance_from_wall(x, y) > BOX_RADIUS, (x, y)
        assert BOX_RADIUS < y < 10.0 - BOX_RADIUS and BOX_RADIUS < x < 15.0 - BOX_RADIUS, (x, y)
    crossing = [y for x, y in points if abs(x - 9.0) < 0.15 + BOX_RADIUS]
    assert crossing and min(crossing) > 8.0 + BOX_RADIUS  # it crosses x = 9 only above the wall
    end = points[-1]
    assert math.hypot(end[0] - 12.0, end[1] - 5.0) <= 0.5
    # along the way the length to the goal is never shorter than the shortest way round the wall
    assert field.distance_at(6.0, 5.0) >= OVER_THE_TOP - 0.1
    assert field.distance_at(*end) == 0.0


def test_without_the_wall_the_way_is_the_straight_line():
    scene = krex_scene()
    field = route_field(scene, scene.goals[0])
    assert field is not None
    assert field.distance_at(6.0, 5.0) == pytest.approx(6.0 - 0.5, abs=0.1)
    for x, y in walk(field, (6.0, 5.0)):
        assert abs(y - 5.0) < 0.1


def test_a_goal_inside_an_obstacle_has_no_route():
    # a goal disk of radius 0.1 inside a 0.3 m thick wall: no cell of it keeps the box's centre clear
    scene = krex_scene(obstacles=(wall(12.0, y=5.0, length=2.0),), goal=("box", (12.0, 5.0), 0.1))
    assert route_field(scene, scene.goals[0]) is None
    assert route_guide(scene, 3) is None


def test_route_samples_lie_ahead_along_the_way_and_plain_goal_samples_in_the_goal():
    scene = walled_scene()
    robot = make_robot(scene, 0.01)
    guide = route_guide(scene, 3)  # the box's x is column 3, after the car's x, y, yaw
    assert guide is not None
    guide.note(np.array([2.0, 5.0, 0.0, 6.0, 5.0, 0.0]))
    field = guide.field
    rng = np.random.default_rng(0)
    start_distance = field.distance_at(6.0, 5.0)
    boxes = np.array(
        [sample_configuration(rng, robot, scene, 1.0, route=guide, goal_route=1.0)[3:5] for _ in range(200)]
    )
    # the way is longer than the farthest a sample reaches ahead (a quarter of the floor's diagonal), so every
    # sample is a point of the way: clear of the wall, nearer the goal along it, and none in the goal itself
    assert start_distance > 0.25 * math.hypot(15.0, 10.0)
    for x, y in boxes:
        assert clearance_from_wall(x, y) > BOX_RADIUS
        assert field.distance_at(x, y) < start_distance
        assert math.hypot(x - 12.0, y - 5.0) > 0.5
    plain = np.array(
        [sample_configuration(rng, robot, scene, 1.0, route=guide, goal_route=0.0)[3:5] for _ in range(50)]
    )
    assert np.all(np.hypot(plain[:, 0] - 12.0, plain[:, 1] - 5.0) <= 0.5)


def test_the_front_is_the_node_farthest_along_the_way():
    scene = walled_scene()
    guide = route_guide(scene, 3)
    assert guide is not None
    field = guide.field
    # straight toward the goal, at the wall's foot, is nearer the goal but farther along the way than a
    # point beside the wall's top
    behind_the_wall, over_the_top = (8.4, 5.0), (8.0, 8.8)
    assert math.dist(behind_the_wall, (12.0, 5.0)) < math.dist(over_the_top, (12.0, 5.0))
    for xy in [(6.0, 5.0), behind_the_wall, over_the_top, (5.0, 5.0)]:
        guide.note(np.array([2.0, 5.0, 0.0, *xy, 0.0]))
    assert guide.front == over_the_top
    assert guide.front_distance == field.distance_at(*over_the_top)


def test_a_plan_guided_round_a_wall_reaches_the_goal_and_replays():
    # the box at (5, 5), a 3 m wall across its way at x = 7, the goal behind the wall at (8.5, 5)
    box = MovableObject("box", "box", (0.5, 0.5), (5.0, 5.0, 0.0), 10.0)
    scene = krex_scene(objects=(box,), obstacles=(wall(7.0, y=5.0, length=3.0),), goal=("box", (8.5, 5.0), 0.5))
    solution = solve(scene, planner_options("hybrid", seed=0, time_limit=60, goal_route=1.0))
    assert solution.solved
    assert solution.document["planner"]["goal_route"] == 1.0
    box_end = solution.document["trajectory"][-1]["objects"]["box"]
    assert math.dist(box_end[:2], (8.5, 5.0)) <= 0.5
    robot = make_robot(scene, 0.01)
    again = replay(scene, start_configuration(scene, robot), [list(e.actions) for e in solution.result.edges])
    assert again.valid and again.reached_goal  # never touching the wall on the way


def test_goal_route_is_a_probability():
    from rearrange.options import OptionsError

    with pytest.raises(OptionsError, match=r"goal_route must be a number in \[0, 1\], got 1.5"):
        planner_options("hybrid", goal_route=1.5)
