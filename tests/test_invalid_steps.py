"""More hand-made roll-outs for the per-step check: a non-finite value in any position column, time that
advances too little, the box's footprint against every side of the bounds."""

from __future__ import annotations

import math

import pytest

from test_validity import DT, check, rollout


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
