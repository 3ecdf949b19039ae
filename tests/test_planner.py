"""The hybrid RRT through its public entry points: solved paths replay, seeds reproduce bits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import krex_scene, sealing_walls, wall
from rearrange.loader import load_scene
from rearrange.path import replay
from rearrange.pipeline import solve
from rearrange.planner import PlannerOptions, Tree, planner_options, sample_configuration, truncate
from rearrange.robots import Action, make_robot, start_configuration
from rearrange.tree import make_embedding


def test_hybrid_solves_krex_easy_1_and_the_path_replays_to_the_goal():
    scene = load_scene("krex-easy-1")
    solution = solve(scene, planner_options("hybrid", seed=0, time_limit=30))
    assert solution.solved
    doc = solution.document
    assert doc["stats"]["replay_error"] == 0.0  # the replay reproduces the planner's states bit for bit
    box = doc["trajectory"][-1]["objects"]["box"]
    assert math.dist(box[:2], scene.goal.center) <= scene.goal.radius
    # an independent replay of the same actions, from the scene's start
    robot = make_robot(scene, 0.01)
    edges = [list(e.actions) for e in solution.result.edges]
    again = replay(scene, start_configuration(scene, robot), edges)
    assert again.valid and again.reached_goal


@pytest.mark.parametrize("name", ["object-centric", "robot-centric"])
def test_named_planners_differ_in_their_action_mix(name):
    solution = solve(load_scene("krex-easy-1"), planner_options(name, seed=1, max_iterations=15, time_limit=30))
    stats = solution.document["stats"]
    if name == "object-centric":
        assert stats["random_candidates"] == 0 and stats["primitive_candidates"] > 0
    else:
        assert stats["primitive_candidates"] == 0 and stats["random_candidates"] > 0


def test_same_seed_same_path_bit_for_bit_and_other_seed_differs():
    scene = load_scene("krex-easy-3")
    runs = [solve(scene, planner_options("hybrid", seed=s, max_iterations=25, time_limit=60)) for s in (7, 7, 8)]

    def strip(d):
        return {k: v for k, v in d["stats"].items() if "time" not in k and k != "physics_share"}

    a, b, c = (r.document for r in runs)
    assert a["actions"] == b["actions"] and a["trajectory"] == b["trajectory"] and strip(a) == strip(b)
    assert runs[0].stats.nodes == runs[1].stats.nodes
    assert (a["actions"], strip(a)) != (c["actions"], strip(c))


@pytest.mark.parametrize("keep", ["nearest", "valid"])
def test_keep_valid_adds_every_valid_candidate_and_its_paths_still_replay(keep):
    scene = load_scene("krex-easy-2")
    options = planner_options("hybrid", seed=4, max_iterations=6, time_limit=60, keep=keep)
    stats = solve(scene, options).document["stats"]
    valid = stats["candidates"] - stats["discarded_candidates"]
    if keep == "nearest":  # one node per extension that had a valid candidate, plus the root
        assert stats["nodes"] == 1 + stats["iterations"] - stats["failed_extensions"]
    else:  # every valid candidate that moved joins the tree
        assert stats["iterations"] + 1 < stats["nodes"] <= 1 + valid
    solution = solve(load_scene("krex-easy-1"), planner_options("hybrid", seed=2, time_limit=60, keep=keep))
    assert solution.solved and solution.document["stats"]["replay_error"] == 0.0


def test_unsolved_run_reports_stats_and_no_path():
    # The box is sealed in by walls the car may not touch: no plan exists.
    scene = krex_scene(obstacles=sealing_walls())
    solution = solve(scene, planner_options("hybrid", seed=0, max_iterations=10))
    assert not solution.solved
    assert solution.document["actions"] == [] and solution.document["trajectory"] == []
    assert solution.document["stats"]["iterations"] == 10
    assert solution.document["stats"]["best_distance"] > 5.0


def test_time_limit_is_honoured():
    walls = (wall(5.4, 5.0, 1.6, "w1"), wall(6.6, 5.0, 1.6, "w2"))
    scene = krex_scene(obstacles=walls, goal=("box", (12.0, 8.0), 0.5))
    solution = solve(scene, planner_options("robot-centric", seed=0, time_limit=1.0))
    assert solution.document["stats"]["plan_time"] < 1.0 + 0.5


def test_start_already_in_goal_is_solved_with_an_empty_path():
    scene = krex_scene(goal=("box", (6.2, 5.0), 0.5))
    solution = solve(scene, planner_options("hybrid", seed=0))
    assert solution.solved and solution.document["actions"] == []


@pytest.mark.parametrize("kd_tree_after", [10_000, 50])  # the vectorised scan, and the cKDTree + scan
def test_nearest_matches_a_direct_wrapped_angle_distance(kd_tree_after):
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    weights = PlannerOptions().weights
    embed = make_embedding(robot, 1, 0, weights)
    rng = np.random.default_rng(0)
    configs = np.column_stack(
        [
            rng.uniform(0, 15, 500),
            rng.uniform(0, 10, 500),
            rng.uniform(-9, 9, 500),
            rng.uniform(0, 15, 500),
            rng.uniform(0, 10, 500),
            rng.uniform(-9, 9, 500),
        ]
    )
    tree = Tree(embed, 6, capacity=4)  # small capacity: exercises growth
    tree.KD_TREE_AFTER = kd_tree_after
    tree.REBUILD_GROWTH = 10.0  # no rebuild after the first: queries use the index and scan the tail
    for c in configs[:300]:
        tree.add(c, -1, ())
    tree.nearest(configs[0])  # builds the index over the first 300 nodes; the rest stay in the scanned tail
    for c in configs[300:]:
        tree.add(c, -1, ())

    def chord(a, b):
        return 2 * np.abs(np.sin((a - b) / 2))

    def distance(a, b):
        return math.sqrt(
            (weights.robot * np.hypot(*(a[:2] - b[:2]))) ** 2
            + (weights.robot_heading * chord(a[2], b[2])) ** 2
            + (weights.target * np.hypot(*(a[3:5] - b[3:5]))) ** 2
            + (weights.object_heading * chord(a[5], b[5])) ** 2
        )

    for q in configs[:20] + rng.normal(0, 0.3, (20, 6)):
        expected = min(range(len(configs)), key=lambda i: distance(configs[i], q))
        assert tree.nearest(q) == expected


def test_truncate_keeps_whole_actions_then_part_of_one():
    a = Action("transit", {"target": [0, 0, 0]}, 100)
    b = Action("push", {"start": [0, 0, 0], "distance": 1.0}, 50, "box")
    assert truncate([a, b], 150) == (a, b)
    assert truncate([a, b], 120) == (a, b.truncated(20))
    assert truncate([a, b], 60) == (a.truncated(60),)
    assert truncate([a, b], 0) == ()


@pytest.mark.parametrize("goal_bias", [0.0, 0.3, 1.0])
def test_goal_bias_is_the_share_of_samples_with_the_goal_object_in_the_goal_disk(goal_bias):
    scene = load_scene("krex-easy-3")
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(7)
    samples = np.stack([sample_configuration(rng, robot, scene, goal_bias) for _ in range(2000)])
    target = samples[:, robot.dof + 3 * scene.target_index : robot.dof + 3 * scene.target_index + 2]
    inside = np.hypot(*(target - np.array(scene.goal.center)).T) <= scene.goal.radius
    # a uniform sample lands in the disk with probability (disk area / bounds area), about 0.5%
    uniform = math.pi * scene.goal.radius**2 / (np.ptp(scene.bounds.x) * np.ptp(scene.bounds.y))
    expected = goal_bias + (1 - goal_bias) * uniform
    assert abs(inside.mean() - expected) < 4 * math.sqrt(expected * (1 - expected) / len(samples)) + 1e-9
    other = samples[:, robot.dof + 3 * (1 - scene.target_index) : robot.dof + 3 * (1 - scene.target_index) + 2]
    assert other[:, 0].min() >= scene.bounds.x[0] and other[:, 0].max() <= scene.bounds.x[1]
    assert np.ptp(other[:, 0]) > 0.9 * np.ptp(scene.bounds.x)  # the other object stays uniform over the bounds
