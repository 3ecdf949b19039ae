"""Watching an edge as it runs (`rearrange.watch`, `execute(stop_margin=...)`, `Ensemble.run(stop=...)`): a
body that leaves its predicted track stops the robot there, and the world settles from that moment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import krex_scene, push_then_plan
from rearrange.ensemble import Draw, Ensemble, nominal_draw
from rearrange.execute import execute
from rearrange.path import replay
from rearrange.pipeline import Solution
from rearrange.planner import Edge, PlanResult, PlanStats, planner_options, truncate
from rearrange.robots import make_robot, start_configuration
from rearrange.scene import MovableObject, Obstacle
from rearrange.state import StateLayout
from rearrange.watch import TrackWatch
from rearrange.world import physics_for

BOX = MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0)
# ahead of the box and overlapping its line by 15 cm: the pushed box strikes it on a corner and spins it aside
CRATE = MovableObject("crate", "box", (0.5, 0.5), (8.5, 5.35, 0.0), 10.0)
OPTIONS = planner_options("hybrid", seed=0, time_limit=10.0)


class _Dot:
    """A robot whose trace point is the configuration's first two numbers."""

    def trace_points(self, configs):
        return np.asarray(configs, float)[:, :2]


def _watch(track_of_object, margin=0.05):
    """A watch over one object's predicted (x, y) track, the robot standing at the origin throughout."""
    predicted = np.array([[0.0, 0.0, x, y, 0.0] for x, y in track_of_object])
    return TrackWatch(_Dot(), StateLayout(2, 1), predicted, margin, ["crate"])


def test_lagging_along_the_track_is_not_straying_and_leaving_it_sideways_is():
    watch = _watch([(0.01 * i, 0.0) for i in range(101)])  # a straight track from (0, 0) to (1, 0)
    slow = np.array([[0.0, 0.0, 0.004 * i, 0.0, 0.0] for i in range(100)])  # the same way at 0.4x the pace
    assert watch.first_stray(0, slow) == -1 and watch.stray is None
    # drifting sideways 1 cm per step from x = 0.4: 6 cm off (more than 5) at the sixth step, index 5
    drift = np.array([[0.0, 0.0, 0.4, 0.01 * (i + 1), 0.0] for i in range(10)])
    assert watch.first_stray(0, drift) == 5
    assert watch.stray is not None
    assert (watch.stray.step, watch.stray.body) == (100 + 5, "crate")  # counted from the edge's start
    assert watch.stray.distance == pytest.approx(0.06)


def test_running_past_the_end_of_the_track_is_straying():
    watch = _watch([(0.0, 0.0), (0.5, 0.0)])  # two points: the object is predicted to stop at (0.5, 0)
    beyond = np.array([[0.0, 0.0, 0.5 + 0.02 * i, 0.0, 0.0] for i in range(5)])  # 0, 2, 4, 6, 8 cm past
    assert watch.first_stray(0, beyond) == 3


def test_the_robot_has_a_track_too():
    watch = _watch([(3.0, 3.0)])  # the object never moves
    robot_moves = np.array([[0.0, 0.02 * i, 3.0, 3.0, 0.0] for i in range(5)])  # the robot leaves the origin
    assert watch.first_stray(0, robot_moves) == 3
    assert watch.stray is not None and watch.stray.body == "robot"


def test_a_margin_must_be_positive():
    with pytest.raises(ValueError, match="margin"):
        _watch([(0.0, 0.0)], margin=0.0)


def test_a_run_stopped_at_a_step_ends_as_the_actions_cut_there_do():
    scene = krex_scene(objects=(BOX,))
    robot = make_robot(scene, physics_for(scene).timestep)
    config = start_configuration(scene, robot)
    push = robot.push(np.random.default_rng(0), config[:3], 0, config[3:6], np.array([12.0, 5.0]), None)
    stop_at = 1200  # well into the push: the box has moved

    seen = 0  # steps handed to the rule so far: it is called chunk by chunk

    def rule(world, configs):
        nonlocal seen
        first, seen = seen, seen + len(configs)
        return stop_at - first if first <= stop_at < seen else -1

    with Ensemble(scene, robot, [nominal_draw(scene)]) as ensemble:
        whole = ensemble.run(np.array([0]), config[None], push)
        stopped = ensemble.run(np.array([0]), config[None], push, record=True, stop=rule)
        cut = ensemble.run(np.array([0]), config[None], list(truncate(push, stop_at + 1)), record=True)
    assert stopped.ok[0] and int(stopped.stopped[0]) == stop_at
    assert int(whole.stopped[0]) == -1 and int(cut.stopped[0]) == -1
    np.testing.assert_array_equal(stopped.end[0], cut.end[0])  # the settle starts where the cut actions end
    assert stopped.qpos is not None and cut.qpos is not None
    np.testing.assert_array_equal(stopped.qpos[0], cut.qpos[0])
    layout = ensemble.layout
    box_stopped, box_whole = layout.object_xy(stopped.end[0], 0), layout.object_xy(whole.end[0], 0)
    assert 6.3 < box_stopped[0] < box_whole[0] - 1.0  # moved, but far short of where the whole push takes it


def test_a_crate_that_resists_more_than_predicted_stops_the_push_where_it_leaves_its_track():
    scene = krex_scene(objects=(BOX, CRATE))
    # the true crate slides five times as hard as the planner believes: struck, it turns and moves otherwise
    world = Draw(0, 0, np.zeros((2, 3)), np.ones(2), np.array([1.0, 5.0]), 0.0)
    plan = push_then_plan()
    common = {"replan": True, "tolerance": 0.5, "max_replans": 1, "planner": plan}
    blind = execute(scene, OPTIONS, world, **common)
    watched = execute(scene, OPTIONS, world, stop_margin=0.05, **common)
    assert blind.stops == [] and blind.replans == []  # unwatched, the push runs to its end ...
    assert [(s["edge"], s["body"]) for s in watched.stops] == [(0, "crate")]
    assert [r["before_edge"] for r in watched.replans] == [1]  # ... watched, it stops and replans there
    # the crate's track in the nominal physics, from a replay of the same push
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    config = start_configuration(scene, robot)
    push = robot.push(np.random.default_rng(0), config[:3], 0, config[3:6], np.array([12.0, 5.0]), None)
    track = StateLayout(robot.dof, 2).object_xy(replay(scene, config, [push], physics, robot).configs, 1)

    def off_track(xy) -> float:
        return float(np.hypot(track[:, 0] - xy[0], track[:, 1] - xy[1]).min())

    transit, cut = watched.document["actions"][:2]
    stop_time = (watched.stops[0]["step"] + 1) * physics.timestep
    assert transit["type"] == "transit" and cut["type"] == "push"
    assert cut["start_time"] + cut["duration"] == pytest.approx(stop_time)  # the push cut where it stopped
    before = [p["objects"]["crate"] for p in watched.document["trajectory"] if p["t"] < stop_time - 1e-9]
    assert max(off_track(xy) for xy in before) <= 0.05  # on its track until then ...
    assert off_track(cut["end_state"]["objects"]["crate"]) > 0.05  # ... and off it where the edge ended
    car_blind = blind.document["actions"][1]["end_state"]["robot"]
    car_watched = cut["end_state"]["robot"]
    assert car_watched[0] < car_blind[0] - 1.0  # the car stopped well short of the whole push's end


def test_the_viewer_marks_a_replan_after_a_stop_as_a_stop_naming_the_body():
    from rearrange.view_results import execution_data

    scene = krex_scene(objects=(BOX, CRATE))
    world = Draw(0, 0, np.zeros((2, 3)), np.ones(2), np.array([1.0, 5.0]), 0.0)
    run = execute(
        scene, OPTIONS, world, replan=True, tolerance=0.5, max_replans=1, planner=push_then_plan(), stop_margin=0.05
    )
    data, _ = execution_data(scene, run.document)
    (replan,) = data["replans"]
    assert replan["kind"] == "stopped" and replan["beforeEdge"] == 1
    assert "edge 0 stopped, crate off its track" in replan["text"]


def test_an_edge_predicted_to_fail_from_the_observed_state_is_replanned_before_it_runs():
    # The first plan pushes the box on to (12, 5), through the goal and into a wall at x = 9.6: its edge is
    # invalid whatever the world. Checked before it runs, it is replaced; unchecked, it runs and fails.
    wall = Obstacle("wall", "box", (0.2, 1.5), (9.6, 5.0, 0.0))
    scene = krex_scene(objects=(BOX,), obstacles=(wall,), goal=("box", (8.3, 5.0), 0.5))
    solve_from_start = push_then_plan()

    def planner(scene, options, physics, start, warm_start=()):
        if start is not None:
            return solve_from_start(scene, options, physics, start, warm_start)
        robot = make_robot(scene, physics.timestep)
        config = start_configuration(scene, robot)
        push = robot.push(np.random.default_rng(0), config[:3], 0, config[3:6], np.array([12.0, 5.0]), None)
        nominal = replay(scene, config, [push], physics, robot)
        assert not nominal.valid  # the wall is in the way
        edge = Edge(tuple(push), nominal.configs[-1])
        return Solution(True, {}, PlanResult(True, config, [edge], PlanStats()), None, robot)

    common = {"replan": True, "tolerance": 0.5, "planner": planner}
    # unchecked and without the stop of a blocked car, the push runs into the wall
    blind = execute(scene, OPTIONS, nominal_draw(scene), stop_blocked=False, **common)
    checked = execute(scene, OPTIONS, nominal_draw(scene), stop_margin=0.05, **common)
    assert not blind.goal_reached and blind.failure.startswith("edge 0 is invalid in the true world")
    assert checked.goal_reached, checked.failure
    first = checked.replans[0]
    assert first["before_edge"] == 0 and "invalid in its edge 0" in first["reason"]
    x, y, _ = checked.document["trajectory"][-1]["objects"]["box"]
    assert math.dist((x, y), (8.3, 5.0)) <= 0.5
