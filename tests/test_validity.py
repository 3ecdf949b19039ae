"""The compiled per-step validity check on hand-made roll-outs: which step fails first, and why."""

import math

import numpy as np
import pytest

from rearrange.validity import INVALID_REASONS, StepChecks, first_invalid_steps

DT = 0.01
# a 2-joint robot with limits [-1, 1], one 1 x 0.5 box object at qpos columns 2..4, bounds [0, 10] x [0, 5]
CHECKS = StepChecks(
    timestep=DT,
    dof=2,
    nq=5,
    obstacle_sensor=0,
    distance_sensor=1,
    max_penetration=0.02,
    bounds=np.array([0.0, 10.0, 0.0, 5.0]),
    footprint_columns=np.array([2]),
    footprint_sizes=np.array([[0.5, 0.25, 0.0]]),
    joint_low=np.full(2, -1.0),
    joint_high=np.full(2, 1.0),
    tracking_tolerance=0.05,
    band_sensor=2,
    band_center=0.7,
    band_tolerance=0.01,
)


def rollout(steps=6):
    """A valid roll-out of one candidate: time advancing, the box in the middle, the robot on its command."""
    states = np.zeros((1, steps, 1 + 5))
    states[0, :, 0] = DT * (np.arange(steps) + 1)
    states[0, :, 3:6] = (5.0, 2.5, 0.0)
    sensors = np.zeros((1, steps, 3))
    sensors[0, :, 1] = 0.1  # nearest contact distance
    sensors[0, :, 2] = 0.7  # the banded sensor at its centre
    controls = np.zeros((1, steps, 2))
    return states, sensors, controls


def check(states, sensors, controls, ends=None):
    ends = np.array([states.shape[1]] if ends is None else ends)
    first, why = first_invalid_steps(CHECKS, np.zeros(1), states, sensors, controls, ends)
    return int(first[0]), INVALID_REASONS[int(why[0])]


def test_a_valid_rollout_has_no_invalid_step():
    assert check(*rollout()) == (-1, "ok")


@pytest.mark.parametrize(
    "spoil, reason",
    [
        (lambda st, se, c: st.__setitem__((0, 3, 0), st[0, 2, 0]), "unstable"),  # time stalled
        (lambda st, se, c: st.__setitem__((0, 3, 4), math.nan), "unstable"),
        (lambda st, se, c: se.__setitem__((0, 3, 0), 1.0), "obstacle"),
        (lambda st, se, c: st.__setitem__((0, 3, 3), 9.8), "bounds"),  # the box's end crosses x = 10
        (lambda st, se, c: se.__setitem__((0, 3, 1), -0.03), "penetration"),
        (lambda st, se, c: st.__setitem__((0, 3, 1), 1.2), "robot"),  # a joint past its limit
        (lambda st, se, c: c.__setitem__((0, 3, 1), 0.06), "robot"),  # the robot lags its command
        (lambda st, se, c: se.__setitem__((0, 3, 2), 0.72), "robot"),  # the banded sensor off its band
    ],
)
def test_each_reason_is_found_at_its_step(spoil, reason):
    states, sensors, controls = rollout()
    spoil(states, sensors, controls)
    assert check(states, sensors, controls) == (3, reason)


def test_the_most_fundamental_reason_wins_at_one_step():
    states, sensors, controls = rollout()
    states[0, 2, 1] = 1.2  # robot
    sensors[0, 2, 1] = -0.03  # penetration
    assert check(states, sensors, controls) == (2, "penetration")
    states[0, 2, 3] = 9.8  # bounds
    assert check(states, sensors, controls) == (2, "bounds")
    sensors[0, 2, 0] = 1.0  # obstacle
    assert check(states, sensors, controls) == (2, "obstacle")
    states[0, 2, 2] = math.inf  # unstable
    assert check(states, sensors, controls) == (2, "unstable")


def test_only_the_first_invalid_step_within_the_candidates_end_counts():
    states, sensors, controls = rollout()
    sensors[0, 4, 0] = 1.0
    sensors[0, 2, 1] = -0.03
    assert check(states, sensors, controls) == (2, "penetration")
    assert check(states, sensors, controls, ends=[2]) == (-1, "ok")


def test_a_rotated_box_is_tested_by_its_footprint_not_its_enclosing_circle():
    states, sensors, controls = rollout()
    states[0, :, 3:5] = (9.45, 2.5)  # 0.55 m from the edge: the circle (radius 0.56) is not inside
    assert check(states, sensors, controls) == (-1, "ok")  # along x the box reaches only 0.5 m
    states[0, 3, 5] = math.pi / 4  # turned 45 degrees, its corners reach 0.53 m
    assert check(states, sensors, controls) == (-1, "ok")
    states[0, 3, 3] = 9.5
    assert check(states, sensors, controls) == (3, "bounds")


def test_candidates_of_one_batch_are_checked_apart():
    states, sensors, controls = (np.repeat(a, 3, axis=0) for a in rollout())
    sensors[1, 1, 0] = 1.0
    states[2, 4, 1] = -1.5
    first, why = first_invalid_steps(CHECKS, np.zeros(3), states, sensors, controls, np.full(3, 6))
    assert first.tolist() == [-1, 1, 4]
    assert [INVALID_REASONS[w] for w in why] == ["ok", "obstacle", "robot"]
