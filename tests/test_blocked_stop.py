"""A robot blocked in the true world (it lags its commands by more than its tracking tolerance) stops and is
replanned from, instead of failing (`execute(stop_blocked=True)`, `Ensemble.run(stop_invalid=...)`)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from rearrange.ensemble import Draw, Ensemble
from rearrange.execute import execute
from rearrange.loader import load_scene
from rearrange.pipeline import solve
from rearrange.planner import planner_options, truncate
from rearrange.robots import make_robot, start_configuration
from rearrange.world import physics_for

OPTIONS = planner_options("hybrid", seed=0, time_limit=20.0, max_iterations=400)
BACKOFF = 10  # steps: the physics' 0.05 s back-off on HERB's 0.005 s time step


@pytest.fixture(scope="module")
def arm_and_box():
    """herb-easy-1 and its first plan, and a true world whose box is ten times as heavy and slides ten times
    as hard as the planner believes: the arm pushing it is blocked."""
    scene = load_scene("herb-easy-1")
    first = solve(scene, OPTIONS, physics_for(scene), shortcut=None)
    assert first.solved
    n = len(scene.objects)
    heavy = Draw(0, 0, np.zeros((n, 3)), np.full(n, 10.0), np.full(n, 10.0), 0.0)
    return scene, first, heavy


def _planner(first):
    def planner(scene, options, physics, start, warm_start=()):
        return (
            first
            if start is None
            else solve(scene, options, physics, start=start, warm_start=warm_start, shortcut=None)
        )

    return planner


def _blocked_step(failure: str) -> int:
    found = re.fullmatch(r"edge 0 is invalid in the true world at step (\d+) \(robot, in its action \d+\)", failure)
    assert found, failure
    return int(found.group(1))


def test_a_blocked_arm_stops_where_a_truncated_candidate_would_end_and_is_replanned_from(arm_and_box):
    scene, first, heavy = arm_and_box
    common = {"replan": True, "tolerance": 0.5, "max_replans": 1, "planner": _planner(first)}
    blind = execute(scene, OPTIONS, heavy, stop_blocked=False, **common)
    stopping = execute(scene, OPTIONS, heavy, **common)  # stopping a blocked robot is the default
    blocked_at = _blocked_step(blind.failure)  # without the stop, the push fails there
    assert blind.replans == [] and blind.stops == []
    assert stopping.stops[0] == {"edge": 0, "step": blocked_at - 1 - BACKOFF, "cause": "blocked"}
    replan = stopping.replans[0]
    assert replan["before_edge"] == 1 and replan["reason"].startswith("edge 0 stopped, the robot blocked; ")
    assert replan["stop"] == stopping.stops[0]
    # the executed first edge is the plan's, cut just after the stop step
    actions = stopping.document["actions"]
    first_edge = [a for a in actions if a["edge"] == 0]
    dt = physics_for(scene).timestep
    assert first_edge[-1]["start_time"] + first_edge[-1]["duration"] == pytest.approx((blocked_at - BACKOFF) * dt)


def test_without_replans_left_a_blocked_arm_fails_as_before(arm_and_box):
    scene, first, heavy = arm_and_box
    common = {"replan": True, "tolerance": 0.5, "max_replans": 0, "planner": _planner(first)}
    blind = execute(scene, OPTIONS, heavy, stop_blocked=False, **common)
    stopping = execute(scene, OPTIONS, heavy, **common)
    assert stopping.stops == [] and stopping.failure == blind.failure


def test_a_run_stopped_by_a_check_ends_as_its_actions_cut_there_do(arm_and_box):
    scene, first, heavy = arm_and_box
    robot = make_robot(scene, physics_for(scene).timestep)
    config = start_configuration(scene, robot)
    actions = list(first.result.edges[0].actions)
    with Ensemble(scene, robot, [heavy], physics_for(scene)) as truth:
        failing = truth.run(np.array([0]), config[None], actions)
        stopped = truth.run(np.array([0]), config[None], actions, record=True, stop_invalid=("robot",))
        at = int(stopped.stopped[0])
        cut = truth.run(np.array([0]), config[None], list(truncate(actions, at + 1)), record=True)
    assert not failing.ok[0] and truth.reason_names[int(failing.reason[0])] == "robot"
    assert stopped.ok[0] and truth.reason_names[int(stopped.reason[0])] == "robot"
    assert at == int(failing.step[0]) - 1 - BACKOFF
    assert cut.ok[0] and int(cut.stopped[0]) == -1
    np.testing.assert_array_equal(stopped.end[0], cut.end[0])  # it settles from where it stopped
    assert stopped.qpos is not None and cut.qpos is not None
    np.testing.assert_array_equal(stopped.qpos[0], cut.qpos[0])


def test_the_viewer_marks_a_replan_after_a_blocked_stop_as_a_stop_naming_the_robot(arm_and_box):
    from rearrange.view_results import execution_data

    scene, first, heavy = arm_and_box
    run = execute(
        scene, OPTIONS, heavy, replan=True, tolerance=0.5, max_replans=1, planner=_planner(first), stop_blocked=True
    )
    data, _ = execution_data(scene, run.document)
    replan = data["replans"][0]
    assert replan["kind"] == "stopped" and replan["beforeEdge"] == 1
    assert "edge 0 stopped, the robot blocked" in replan["text"]
