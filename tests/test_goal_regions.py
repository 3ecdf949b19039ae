"""The goal test and replay against hand-placed poses just inside and just outside every goal region, and
paths that touch an obstacle, leave the bounds or block the car, each invalid on replay."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import krex_scene, wall
from rearrange import load_scene, planner_options, solve
from rearrange.path import replay
from rearrange.robots import Action, make_robot, start_configuration
from rearrange.scene import MovableObject, bundled_scene_names

# the paper's scenes: one disk goal each (the bundled multi-goal, keep-clear, hard and pusher scenes are tested apart)
PAPER_SCENES = [
    n for n in bundled_scene_names() if n.split("-")[0] in ("krex", "herb") and n.split("-")[1] in ("easy", "difficult")
]

MARGIN = 1e-3  # m inside or outside the goal circle
DIRECTIONS = (0.0, 2.0, 4.0)  # rad, where on the circle the object is put


def with_target_at(scene, xy):
    """The scene with its goal object's start moved to `xy`."""
    objects = tuple(
        dataclasses.replace(o, pose=(float(xy[0]), float(xy[1]), o.pose[2])) if o.name == scene.goal.object else o
        for o in scene.objects
    )
    return dataclasses.replace(scene, objects=objects)


def on_circle(scene, distance, angle):
    cx, cy = scene.goal.center
    return cx + distance * math.cos(angle), cy + distance * math.sin(angle)


@pytest.mark.parametrize("name", PAPER_SCENES)
def test_replay_accepts_the_goal_object_just_inside_and_refuses_it_just_outside(name):
    scene = load_scene(name)
    robot = make_robot(scene, 0.01)
    column = robot.dof + 3 * scene.target_index
    r = scene.goal.radius
    for angle in DIRECTIONS:
        for distance, inside in ((r - MARGIN, True), (r + MARGIN, False), (0.0, True)):
            start = start_configuration(scene, robot)
            start[column : column + 2] = on_circle(scene, distance, angle)
            result = replay(scene, start, [])
            assert result.valid and result.reached_goal is inside, (angle, distance)
            assert (result.problem == "") is inside


@pytest.mark.parametrize("name", PAPER_SCENES)
def test_the_planner_stops_at_once_only_when_the_goal_object_starts_inside(name):
    scene = load_scene(name)
    r = scene.goal.radius
    for distance, inside in ((r - MARGIN, True), (r + MARGIN, False)):
        moved = with_target_at(scene, on_circle(scene, distance, 1.0))
        solution = solve(moved, planner_options("hybrid", seed=0, max_iterations=0, time_limit=10))
        assert solution.solved is inside and solution.result.edges == []
        assert solution.result.stats.best_distance == pytest.approx(0.0 if inside else MARGIN, abs=1e-9)


def idle(seconds=0.5):
    return [Action("random", {"v": 0.0, "steer": 0.0}, int(round(seconds / 0.01)))]


@pytest.mark.parametrize("distance, inside", [(0.5 - 0.002, True), (0.5 + 0.002, False)])
def test_replay_after_physics_judges_the_settled_box_against_the_goal_circle(distance, inside):
    # The car idles far from the box, which stays where it was put (untouched objects do not drift).
    scene = krex_scene(
        objects=(MovableObject("box", "box", (0.5, 0.5), (12.0 - distance, 5.0, 0.0), 10.0),),
        goal=("box", (12.0, 5.0), 0.5),
    )
    robot = make_robot(scene, 0.01)
    result = replay(scene, start_configuration(scene, robot), [idle(), idle(0.3), idle(0.2) + idle(0.1)])
    assert result.valid and result.reached_goal is inside
    assert len(result.edge_ends) == 3
    assert result.configs[-1][3] == pytest.approx(12.0 - distance, abs=1e-6)
    # a configuration per step: the start, then each edge's steps and its 15 settle steps
    assert len(result.configs) == 1 + (50 + 15) + (30 + 15) + (20 + 10 + 15)
    assert np.issubdtype(result.action_of_step.dtype, np.integer)
    assert result.action_of_step[0] == 0 and result.action_of_step[-1] == 3
    assert list(result.action_of_step[[1, 65, 66, 110, 111, 130, 131, 155]]) == [0, 0, 1, 1, 2, 2, 3, 3]
    # each action ends at its last step; an edge's last action with the edge's settle
    assert list(result.action_end_step) == [65, 110, 130, 155]


def test_replay_judges_the_goal_object_wherever_it_is_in_the_configuration():
    # the goal's object is the second one; the first sits in the goal disk and does not count
    def scene_with(box_x):
        return krex_scene(
            objects=(
                MovableObject("ring", "cylinder", (0.3,), (12.0, 5.0, 0.0), 5.0),
                MovableObject("box", "box", (0.5, 0.5), (box_x, 8.0, 0.0), 10.0),
            ),
            goal=("box", (12.0, 8.0), 0.5),
        )

    for box_x, inside in ((12.4, True), (12.6, False)):
        scene = scene_with(box_x)
        robot = make_robot(scene, 0.01)
        result = replay(scene, start_configuration(scene, robot), [idle(0.1)])
        assert result.valid and result.reached_goal is inside


def drive(v, seconds, steer=0.0):
    return [Action("random", {"v": v, "steer": steer}, int(round(seconds / 0.01)))]


def test_a_path_that_touches_a_wall_is_invalid_and_cut_just_before_the_car_reaches_it():
    # The car's front starts at x = 2.6 and drives at 0.5 m/s (5 mm a step) toward the wall's face at
    # x = 4.85: it touches it after 2.25 m, in step 450 (counting from 1). The candidate keeps the steps up to
    # 0.05 s (5 steps) before that one, and replay reports how many it kept.
    scene = krex_scene(
        objects=(MovableObject("box", "box", (0.5, 0.5), (6.0, 1.0, 0.0), 10.0),),
        obstacles=(wall(5.0),),
        goal=("box", (12.0, 1.0), 0.5),
    )
    robot = make_robot(scene, 0.01)
    start = start_configuration(scene, robot)
    result = replay(scene, start, [drive(0.5, 5.0)])
    assert not result.valid and not result.reached_goal
    assert result.problem.startswith("edge 0: invalid at step ") and result.problem.endswith("(obstacle)")
    kept = int(result.problem.split("invalid at step ")[1].split()[0])
    assert 450 - 5 - 2 <= kept <= 450 - 5 + 1
    steps = [Action("random", {"v": 0.5, "steer": 0.0}, n) for n in (kept, kept + 5 + 3)]
    assert replay(scene, start, [[steps[0]]]).problem == "goal conditions not met at the end: box in disk (12, 1) r 0.5"
    assert "(obstacle)" in replay(scene, start, [[steps[1]]]).problem
    # a path whose first edge is fine and whose second touches the wall names the second
    two = replay(scene, start, [drive(0.5, 1.0), drive(0.5, 5.0)])
    assert two.problem.startswith("edge 1: ") and two.problem.endswith("(obstacle)")


@pytest.mark.parametrize(
    "robot_pose, box_pose, obstacles, reason",
    [
        ((2.0, 5.0, math.pi), (6.0, 5.0, 0.0), (), "bounds"),  # the car drives out over x = 0
        ((11.0, 5.0, 0.0), (13.5, 5.0, 0.0), (), "bounds"),  # the car pushes the box over x = 15
        ((2.0, 5.0, 0.0), (6.0, 5.0, 0.0), (wall(7.0),), ("robot", "penetration")),  # the box wedged, the car blocked
    ],
)
def test_leaving_the_bounds_and_a_blocked_car_are_each_invalid_on_replay(robot_pose, box_pose, obstacles, reason):
    scene = krex_scene(
        robot=robot_pose,
        objects=(MovableObject("box", "box", (0.5, 0.5), box_pose, 10.0),),
        obstacles=obstacles,
        goal=("box", (8.0, 8.0), 0.5),
    )
    robot = make_robot(scene, 0.01)
    result = replay(scene, start_configuration(scene, robot), [drive(0.5, 10.0)])
    assert not result.valid and not result.reached_goal
    found = result.problem.rsplit("(", 1)[1].rstrip(")")
    assert found in (reason if isinstance(reason, tuple) else (reason,))


def test_an_invalid_path_is_not_judged_at_the_goal_even_if_it_ends_there():
    # The box starts in the goal; the car then drives out of the bounds: the path is invalid all the same.
    scene = krex_scene(
        robot=(2.0, 5.0, math.pi),
        objects=(MovableObject("box", "box", (0.5, 0.5), (12.0, 5.0, 0.0), 10.0),),
    )
    robot = make_robot(scene, 0.01)
    result = replay(scene, start_configuration(scene, robot), [drive(0.5, 6.0)])
    assert not result.valid and not result.reached_goal and "(bounds)" in result.problem
    assert np.isfinite(result.configs).all()
