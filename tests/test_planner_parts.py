"""Parts of the planner against hand-computed answers: named options and their errors, the metric, the
nearest-node query past the size where it switches to a k-d tree, the start a result reports."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import krex_scene
from rearrange import planner_options
from rearrange.planner import MetricWeights, Tree, make_embedding, plan_with, sample_configuration
from rearrange.robots import make_robot, start_configuration
from rearrange.scene import MovableObject


def test_named_planners_and_presets_and_their_errors():
    assert (planner_options("hybrid").p_rand, planner_options("hybrid").k) == (0.5, 10)
    assert planner_options("object-centric").p_rand == 0.0 and planner_options("robot-centric").p_rand == 1.0
    assert (planner_options("ompl-rrt").k, planner_options("ompl-kpiece").k) == (1, 1)  # one control an iteration
    assert planner_options("hybrid", k=3).k == 3 and planner_options("robot-centric").name == "robot-centric"
    paper = planner_options("hybrid", preset="paper")
    assert (paper.goal_test, paper.keep, paper.goal_bias, paper.preset) == ("end", "nearest", 0.0, "paper")
    assert planner_options("hybrid", preset="paper", goal_bias=0.2).goal_bias == 0.2  # overrides win
    assert planner_options("hybrid").preset == "default"
    with pytest.raises(ValueError, match=r"^unknown planner 'fast' \(known: hybrid, object-centric, robot-centric, "):
        planner_options("fast")
    with pytest.raises(ValueError, match=r"^unknown preset 'quick' \(known: default, paper\)$"):
        planner_options("hybrid", preset="quick")
    with pytest.raises(ValueError, match=r"^goal_test must be one of all, chosen, end, got 'never'$"):
        planner_options("hybrid", goal_test="never")
    with pytest.raises(ValueError, match=r"^keep must be one of valid, nearest, got 'all'$"):
        planner_options("hybrid", keep="all")
    assert planner_options("hybrid", keep="nearest").keep == "nearest"
    assert planner_options("hybrid", goal_test="chosen").goal_test == "chosen"


KNOWN_PLANNERS = "hybrid, object-centric, robot-centric, sequential, adaptive, ompl-rrt, ompl-kpiece, ompl-est"


@pytest.mark.parametrize(
    ("values", "field", "message"),
    [
        ({"name": "fast"}, "name", f"name must be one of {KNOWN_PLANNERS}, got 'fast'"),
        ({"p_rand": 1.5}, "p_rand", "p_rand must be a number in [0, 1], got 1.5"),
        ({"goal_bias": -0.1}, "goal_bias", "goal_bias must be a number in [0, 1], got -0.1"),
        ({"transit_probability": True}, "transit_probability", "transit_probability must be a number in [0, 1], got True"),
        ({"target_probability": "0.5"}, "target_probability", "target_probability must be a number in [0, 1], got '0.5'"),
        ({"goal_push": 1.01}, "goal_push", "goal_push must be a number in [0, 1], got 1.01"),
        ({"turn_push": -0.5}, "turn_push", "turn_push must be a number in [0, 1], got -0.5"),
        ({"clear_goal": 2}, "clear_goal", "clear_goal must be a number in [0, 1], got 2"),
        ({"k": 0}, "k", "k must be a whole number >= 1, got 0"),
        ({"k": 2.0}, "k", "k must be a whole number >= 1, got 2.0"),
        ({"time_limit": -1.0}, "time_limit", "time_limit must be a number of seconds >= 0, got -1.0"),
        ({"time_limit": math.nan}, "time_limit", "time_limit must be a number of seconds >= 0, got nan"),
        ({"time_limit": "5"}, "time_limit", "time_limit must be a number of seconds >= 0, got '5'"),
        ({"seed": -1}, "seed", "seed must be a whole number >= 0, got -1"),
        ({"seed": 1.0}, "seed", "seed must be a whole number >= 0, got 1.0"),
        ({"max_iterations": -1}, "max_iterations", "max_iterations must be a whole number >= 0, got -1"),
        ({"max_iterations": 2.5}, "max_iterations", "max_iterations must be a whole number >= 0, got 2.5"),
        ({"goal_test": "never"}, "goal_test", "goal_test must be one of all, chosen, end, got 'never'"),
        ({"keep": "all"}, "keep", "keep must be one of valid, nearest, got 'all'"),
        ({"preset": "quick"}, "preset", "preset must be one of default, paper, got 'quick'"),
    ],
)  # fmt: skip
def test_each_option_out_of_range_names_its_field_in_one_line(values, field, message):
    from rearrange.options import OptionsError, PlannerOptions

    with pytest.raises(OptionsError) as caught:
        PlannerOptions(**values)
    assert (caught.value.field, str(caught.value)) == (field, message)


@pytest.mark.parametrize(
    ("name", "overrides", "field", "message"),
    [
        ("fast", {}, "planner", f"unknown planner 'fast' (known: {KNOWN_PLANNERS})"),
        ("hybrid", {"preset": "quick"}, "preset", "unknown preset 'quick' (known: default, paper)"),
        ("hybrid", {"speed": 2.0}, "speed", "speed is not a planner option"),
    ],
)
def test_planner_options_errors_name_the_planner_preset_or_key(name, overrides, field, message):
    from rearrange.options import OptionsError

    with pytest.raises(OptionsError) as caught:
        planner_options(name, **overrides)
    assert (caught.value.field, str(caught.value)) == (field, message)


def two_object_scene():
    return krex_scene(
        objects=(
            MovableObject("other", "cylinder", (0.3,), (3.0, 8.0, 0.0), 5.0),
            MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0),
        )
    )


def test_the_metric_weighs_each_part_as_documented():
    # Weights per metre: car 0.25, other objects 0.5, the goal's object 1.0; headings count as the chord
    # 2 sin(|d|/2) of the angle, times 0.1 for the car and 0.05 for objects.
    scene = two_object_scene()
    robot = make_robot(scene, 0.01)
    embed = make_embedding(robot, 2, 1, MetricWeights())
    base = np.array([5.0, 5.0, 0.0, 3.0, 8.0, 0.0, 6.0, 5.0, 0.0])

    def distance(change):
        moved = base.copy()
        for column, delta in change.items():
            moved[column] += delta
        return float(np.linalg.norm(embed(moved[None]) - embed(base[None])))

    assert distance({0: 1.0}) == pytest.approx(0.25)
    assert distance({1: 2.0}) == pytest.approx(0.5)
    assert distance({2: math.pi}) == pytest.approx(0.1 * 2.0)  # the chord of a half turn is 2
    assert distance({2: 2 * math.pi}) == pytest.approx(0.0, abs=1e-12)  # a full turn is no change
    assert distance({3: 1.0}) == pytest.approx(0.5)  # the other object
    assert distance({6: 1.0}) == pytest.approx(1.0)  # the goal's object
    assert distance({7: -1.0, 6: 1.0}) == pytest.approx(math.sqrt(2.0))
    assert distance({5: math.pi / 3}) == pytest.approx(0.05 * 2 * math.sin(math.pi / 6))
    assert distance({8: math.pi}) == pytest.approx(0.05 * 2.0)
    weights = MetricWeights(robot=1.0, robot_heading=0.0, objects=0.0, object_heading=0.0, target=3.0)
    other = make_embedding(robot, 2, 1, weights)
    moved = base.copy()
    moved[[0, 2, 3, 6]] += (1.0, 1.0, 1.0, 1.0)
    assert float(np.linalg.norm(other(moved[None]) - other(base[None]))) == pytest.approx(math.sqrt(1 + 9))


def test_the_nearest_node_is_exact_past_the_k_d_tree_threshold():
    rng = np.random.default_rng(10)
    tree = Tree(lambda c: np.asarray(c, float), 2, capacity=16)
    points = rng.uniform(0.0, 10.0, (Tree.KD_TREE_AFTER + 2500, 2))
    for i, p in enumerate(points):
        tree.add(p, i - 1, ())
        if i + 1 in (Tree.KD_TREE_AFTER + 1, Tree.KD_TREE_AFTER + 600, len(points)):
            for q in rng.uniform(-1.0, 11.0, (40, 2)):
                expected = int(np.argmin(np.hypot(*(points[: i + 1] - q).T)))
                assert tree.nearest(q) == expected
    # a query right on a node added after the last rebuild finds that node
    assert tree.nearest(points[-1]) == len(points) - 1
    assert tree.size == len(points) and tree.path_to(3) == [0, 1, 2, 3]
    assert tree.configs[: tree.size] == pytest.approx(points)


def test_goal_biased_samples_cover_every_direction_of_the_goal_disk():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(11)
    samples = np.array([sample_configuration(rng, robot, scene, 1.0, 0) for _ in range(2000)])
    dx, dy = samples[:, 3] - 12.0, samples[:, 4] - 5.0
    assert np.hypot(dx, dy).max() <= 0.5
    sd = math.sqrt(2000 * 0.25)  # binomial, p = 1/2
    for values in (dx, dy):
        assert abs(np.sum(values > 0) - 1000) <= 5 * sd
    quadrant = np.sum((dx > 0) & (dy > 0))
    assert abs(quadrant - 500) <= 5 * math.sqrt(2000 * 0.25 * 0.75)


class Never:
    """A propagator that must not be asked: the plan ends before any extension."""

    reason_names = ("ok",)

    def simulate(self, starts, controls, deadline=None, clock=None, *, columns=None):
        raise AssertionError("no extension expected")


def test_a_result_reports_its_start():
    scene = krex_scene(goal=("box", (6.2, 5.0), 0.5))  # the box starts in the goal
    robot = make_robot(scene, 0.01)
    start = start_configuration(scene, robot)
    result = plan_with(scene, robot, Never(), start, planner_options("hybrid"))
    assert result.solved and result.edges == []
    assert result.start == pytest.approx([2.0, 5.0, 0.0, 6.0, 5.0, 0.0])
    assert result.stats.nodes == 1 and result.stats.best_distance == 0.0
