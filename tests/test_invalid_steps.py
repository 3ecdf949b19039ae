"""More hand-made roll-outs for the per-step check: a non-finite value in any position column, time that
advances too little, the box's footprint against every side of the bounds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rearrange.validity import INVALID_REASONS, first_invalid_steps
from test_validity import CHECKS, DT, check, rollout


@pytest.mark.parametrize("column", [1, 2, 3, 4, 5])  # the robot's two joints, then the box's x, y, yaw
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_non_finite_position_in_any_column_is_unstable(column, value):
    states, sensors, controls = rollout()
    states[0, 2, column] = value
    assert check(states, sensors, controls) == (2, "unstable")


def test_time_must_advance_by_more_than_half_a_step():
    states, sensors, controls = rollout()
    states[0, 3, 0] = states[0, 2, 0] + 0.6 * DT  # a short step is fine
    states[0, 4, 0] = states[0, 3, 0] + DT
    states[0, 5, 0] = states[0, 4, 0] + 0.4 * DT  # too short: MuJoCo froze the state
    assert check(states, sensors, controls) == (5, "unstable")


@pytest.mark.parametrize(
    "x, y, inside",
    [
        (0.5, 2.5, True),  # the box (1 x 0.5 m) touches x = 0
        (0.49, 2.5, False),
        (9.5, 2.5, True),  # touches x = 10
        (9.51, 2.5, False),
        (5.0, 0.25, True),  # touches y = 0
        (5.0, 0.24, False),
        (5.0, 4.75, True),  # touches y = 5
        (5.0, 4.76, False),
    ],
)
def test_the_box_footprint_against_each_side_of_the_bounds(x, y, inside):
    states, sensors, controls = rollout()
    states[0, 3:, 3:5] = (x, y)
    assert check(states, sensors, controls) == ((-1, "ok") if inside else (3, "bounds"))


def checks_with(**changes):
    """The test model's checks with some fields changed."""
    return dataclasses.replace(CHECKS, **changes)


def check_with(checks, states, sensors, controls):
    first, why = first_invalid_steps(checks, np.zeros(1), states, sensors, controls, np.array([states.shape[1]]))
    return int(first[0]), INVALID_REASONS[int(why[0])]


@pytest.mark.parametrize("x, inside", [(0.3, True), (0.29, False), (9.7, True), (9.71, False)])
def test_a_cylinder_footprint_reaches_its_radius_every_way(x, inside):
    cylinder = checks_with(footprint_sizes=np.array([[0.3, 0.0, 1.0]]))  # radius 0.3 m
    states, sensors, controls = rollout()
    states[0, 3:, 3:5] = (x, 2.5)
    states[0, 3:, 5] = 1.0  # a cylinder's yaw does not matter
    assert check_with(cylinder, states, sensors, controls) == ((-1, "ok") if inside else (3, "bounds"))


@pytest.mark.parametrize("y, inside", [(0.5, True), (0.49, False), (4.5, True), (4.51, False)])
def test_a_box_turned_a_quarter_reaches_its_half_length_across(y, inside):
    # the 1 x 0.5 m box turned 90 degrees reaches 0.5 m along y
    states, sensors, controls = rollout()
    states[0, 3:, 3:6] = (5.0, y, math.pi / 2)
    assert check(states, sensors, controls) == ((-1, "ok") if inside else (3, "bounds"))


@pytest.mark.parametrize("q, valid", [(1.0, True), (1.001, False), (-1.0, True), (-1.001, False)])
def test_a_joint_at_its_limit_is_valid_and_past_it_invalid_even_on_command(q, valid):
    # the robot follows its command exactly, so only the joint limit [-1, 1] can make the step invalid
    states, sensors, controls = rollout()
    states[0, 3:, 2] = q
    controls[0, 3:, 1] = q
    assert check(states, sensors, controls) == ((-1, "ok") if valid else (3, "robot"))


def test_a_banded_sensor_may_be_the_first_sensor():
    banded_first = checks_with(band_sensor=0, obstacle_sensor=2)
    states, sensors, controls = rollout()
    sensors[0, :, 0] = 0.7  # the band's centre
    sensors[0, :, 2] = 0.0  # no obstacle contact
    assert check_with(banded_first, states, sensors, controls) == (-1, "ok")
    sensors[0, 4, 0] = 0.75
    assert check_with(banded_first, states, sensors, controls) == (4, "robot")
    # no band at all: any value of that sensor is fine
    states, sensors, controls = rollout()
    sensors[0, :, 2] = 5.0
    assert check(states, sensors, controls) == (0, "robot")
    assert check_with(checks_with(band_sensor=-1), states, sensors, controls) == (-1, "ok")


@pytest.mark.parametrize("x, inside", [(9.5, True), (9.6, False), (0.4, False)])
def test_bounds_whose_y_range_lies_beyond_the_x_range(x, inside):
    # x in [0, 10], y in [20, 25]: each side is tested against its own bound
    far = checks_with(bounds=np.array([0.0, 10.0, 20.0, 25.0]))
    states, sensors, controls = rollout()
    states[0, 3:, 3:5] = (x, 22.5)
    states[0, :3, 3:5] = (5.0, 22.5)
    assert check_with(far, states, sensors, controls) == ((-1, "ok") if inside else (3, "bounds"))


def test_the_quick_enclosing_circle_test_never_accepts_a_corner_outside():
    # turned 45 degrees the 1 x 0.5 m box reaches (0.5 + 0.25) / sqrt(2) = 0.530 m each way: 0.51 m from
    # the edge is outside, though its half length (0.5 m) is not
    checks = checks_with()  # made here, so that the test sees how the checks are built
    states, sensors, controls = rollout()
    states[0, 3:, 3:6] = (9.49, 2.5, math.pi / 4)
    assert check_with(checks, states, sensors, controls) == (3, "bounds")
    states[0, 3:, 3] = 9.46
    assert check_with(checks, states, sensors, controls) == (-1, "ok")


def test_a_cylinder_a_tenth_of_a_nanometre_outside_is_outside():
    cylinder = checks_with(footprint_sizes=np.array([[0.3, 0.0, 1.0]]))
    states, sensors, controls = rollout()
    states[0, 3:, 3:5] = (0.3 - 1e-10, 2.5)
    assert check_with(cylinder, states, sensors, controls) == (3, "bounds")
