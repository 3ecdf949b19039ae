"""A search whose tree starts with given edges (`solve(warm_start=...)`, `Search.new_tree`): the rest of an
earlier plan, as far as it runs valid from the start."""

from __future__ import annotations

import numpy as np

from conftest import krex_scene, wall
from rearrange.path import replay
from rearrange.pipeline import solve
from rearrange.planner import planner_options
from rearrange.robots import make_robot, start_configuration
from rearrange.world import physics_for


def _transit_then_push(scene):
    """Two edges from the scene's start: a transit of the car to (3, 5) facing the box, then a straight push of
    the box to (12, 5), made from where the transit ends."""
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    config = start_configuration(scene, robot)
    transit = robot.transit(None, config[:3], np.array([3.0, 5.0, 0.0]), None)
    config = replay(scene, config, [transit], physics, robot).configs[-1]
    push = robot.push(np.random.default_rng(0), config[:3], 0, config[3:6], np.array([12.0, 5.0]), None)
    return [transit, push]


def test_a_warm_start_that_reaches_the_goal_is_the_solution_without_a_single_extension():
    scene = krex_scene()  # the box at (6, 5), the goal disk at (12, 5)
    edges = _transit_then_push(scene)
    options = planner_options("hybrid", seed=0, time_limit=30.0)
    solution = solve(scene, options, warm_start=edges, shortcut=None)
    assert solution.solved and solution.stats.iterations == 0
    assert [list(e.actions) for e in solution.result.edges] == edges
    box = solution.replay.configs[-1][3:5]
    assert np.hypot(box[0] - 12.0, box[1] - 5.0) < 0.5  # the replayed path leaves the box in the goal


def test_a_warm_start_stops_at_its_first_edge_that_is_not_valid_from_the_start():
    # the push would drive the box, and the car behind it, into a wall across its way at x = 9
    edges = _transit_then_push(krex_scene())
    blocked = krex_scene(obstacles=(wall(9.0, 5.0, 3.0),))
    options = planner_options("hybrid", seed=0, time_limit=30.0)
    solution = solve(blocked, options, warm_start=edges, should_stop=lambda: True, shortcut=None)
    tree = solution.result.tree
    assert not solution.solved and tree is not None and tree.size == 2  # the start and the transit's end
    assert tree.edges[1] == tuple(edges[0]) and tree.parents[1] == 0
    car, box = tree.configs[1][:2], tree.configs[1][3:5]
    assert np.hypot(car[0] - 3.0, car[1] - 5.0) < 0.1 and np.allclose(box, (6.0, 5.0))  # the box not touched


def test_the_robust_planner_starts_its_tree_with_the_warm_start_too():
    from rearrange.robust import solve_robust

    scene = krex_scene()
    edges = _transit_then_push(scene)
    options = planner_options("hybrid", seed=0, time_limit=30.0)
    solution = solve_robust(scene, options, warm_start=edges, should_stop=lambda: True)
    tree = solution.result.tree
    assert tree is not None and tree.size == 3 and list(tree.parents[1:3]) == [0, 1]
    assert [tree.edges[1], tree.edges[2]] == [tuple(e) for e in edges]
