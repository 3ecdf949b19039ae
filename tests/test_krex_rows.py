"""The car's compiled control rows equal numpy's formulas (unwrap, interp, gradient) bit for bit."""

import math

import numpy as np
import pytest

from rearrange.robots.krex_rows import arc_rows, straight_rows, transit_rows


def reference_transit(arc, samples, start_yaw, length, speed, dt, planned):
    """Every planned row of a transit, with numpy: the samples' yaw unwrapped and continued from the start,
    the poses interpolated at constant speed, the heading rate by `np.gradient`, standing at the end."""
    yaw = np.unwrap(samples[:, 2])
    yaw += start_yaw - yaw[0]
    s = np.minimum((np.arange(planned) + 1) * dt * speed, length)
    poses = np.column_stack(
        [np.interp(s, arc, samples[:, 0]), np.interp(s, arc, samples[:, 1]), np.interp(s, arc, yaw)]
    )
    rate = np.gradient(poses[:, 2], dt) if planned > 1 else np.zeros(planned)
    moving = s < length
    v = np.where(moving, speed, 0.0)
    return np.column_stack([poses, v * np.cos(poses[:, 2]), v * np.sin(poses[:, 2]), rate * moving])


@pytest.mark.parametrize("seed", range(6))
def test_transit_rows_equal_numpys_unwrap_interp_and_gradient(seed):
    rng = np.random.default_rng(seed)
    length = rng.uniform(0.5, 6.0)
    count = int(math.ceil(length / 0.05)) + 1
    arc = np.linspace(0.0, length, count)
    heading = np.cumsum(rng.normal(0.0, 0.3, count))  # turns through +-pi, so the unwrap matters
    samples = np.column_stack(
        [
            np.cumsum(np.cos(heading)) * 0.05,
            np.cumsum(np.sin(heading)) * 0.05,
            (heading + math.pi) % (2 * math.pi) - math.pi,
        ]
    )
    speed, dt = 0.5, 0.01
    planned = int(math.ceil(length / speed / dt)) + int(rng.integers(0, 30))  # some rows standing at the end
    whole = reference_transit(arc, samples, 0.3, length, speed, dt, planned)
    assert np.array_equal(transit_rows(arc, samples, 0.3, length, speed, dt, planned, 0, planned), whole)
    for begin, end in ((0, 1), (0, 25), (25, 75), (planned - 5, planned), (planned // 2, planned // 2 + 1)):
        rows = transit_rows(arc, samples, 0.3, length, speed, dt, planned, begin, end)
        assert np.array_equal(rows, whole[begin:end]), (begin, end)


def test_a_transit_needs_only_the_samples_up_to_its_rows():
    length, speed, dt = 3.0, 0.5, 0.01
    arc = np.linspace(0.0, length, 61)
    samples = np.column_stack([arc, 0.1 * arc**2, np.linspace(0.0, 1.0, 61)])
    planned = 600
    whole = transit_rows(arc, samples, 0.0, length, speed, dt, planned, 0, planned)
    # rows [0, 40) reach 0.205 m (their neighbour's arc length): samples up to 0.25 m suffice
    assert np.array_equal(transit_rows(arc, samples[:7], 0.0, length, speed, dt, planned, 0, 40), whole[:40])


@pytest.mark.parametrize("omega", [0.0, 0.4, -1.1])
def test_arc_rows_follow_the_bicycle_models_closed_form(omega):
    x0, y0, yaw0, v, dt = 1.0, -2.0, 0.7, -0.4, 0.01
    t = (np.arange(3, 250) + 1) * dt
    yaw = yaw0 + omega * t
    if omega:
        x = x0 + v / omega * (np.sin(yaw) - math.sin(yaw0))
        y = y0 - v / omega * (np.cos(yaw) - math.cos(yaw0))
    else:
        x, y = x0 + v * t * math.cos(yaw0), y0 + v * t * math.sin(yaw0)
    expected = np.column_stack([x, y, yaw, v * np.cos(yaw), v * np.sin(yaw), np.full(len(t), omega)])
    assert np.array_equal(arc_rows(x0, y0, yaw0, v, omega, dt, 3, 250), expected)


def test_straight_rows_drive_the_distance_then_stand():
    rows = straight_rows(1.0, 2.0, math.pi / 2, 0.3, 0.5, 0.01, 0, 100)
    assert rows[-1, 1] == pytest.approx(2.3) and rows[-1, 0] == pytest.approx(1.0)
    assert np.all(np.diff(rows[:, 1]) >= 0) and rows[59, 1] == rows[99, 1]  # 0.3 m at 5 mm a step: 60 steps
    assert np.all(rows[:, 2] == math.pi / 2)


def test_transit_yaw_unwraps_steps_of_exactly_pi_and_beyond_as_numpy_does():
    # yaw steps between samples: -pi and +pi exactly (left as they are), -5.64 (+2 pi), +3.7 and -3.2 (more
    # than pi: -2 pi, +2 pi), +1.5; the last sample is more than pi from the first
    raw_yaw = [math.pi, 0.0, math.pi, -2.5, 1.2, -2.0, -0.5]
    unwrapped = [math.pi, 0.0, math.pi, 2 * math.pi - 2.5, 1.2, 2 * math.pi - 2.0, 2 * math.pi - 0.5]
    arc = np.arange(7.0)
    samples = np.column_stack([arc, np.zeros(7), raw_yaw])
    speed, dt, planned = 0.5, 0.01, 1300  # a sample every 200 rows, standing from row 1199
    rows = transit_rows(arc, samples, 0.3, 6.0, speed, dt, planned, 0, planned)
    # at a sample's arc length the yaw is the unwrapped sample's, continued from the start yaw 0.3
    at_samples = rows[np.arange(1, 7) * 200 - 1, 2]
    assert at_samples == pytest.approx(0.3 - math.pi + np.array(unwrapped[1:]), abs=1e-12)
    assert np.array_equal(rows, reference_transit(arc, samples, 0.3, 6.0, speed, dt, planned))


def test_transit_poses_at_a_samples_arc_length_and_past_the_last_sample_are_the_samples():
    # arc lengths 0, 0.5, 1 reached exactly by rows 99 and 199 (0.005 m a row); numpy's interp returns a
    # sample itself there, and holds the last sample for rows beyond the samples given
    arc = np.array([0.0, 0.5, 1.0])
    samples = np.array([[0.1, 0.2, 0.1], [0.3, 0.7, 0.2], [0.6, 0.9, 0.7]])
    rows = transit_rows(arc, samples, 0.1, 1.0, 0.5, 0.01, 250, 0, 250)
    assert rows[99, :3].tolist() == [0.3, 0.7, 0.2]
    assert rows[199:, :3].tolist() == [[0.6, 0.9, 0.7]] * 51  # at the end, then standing
    assert np.all(rows[199:, 3:] == 0.0)
    short = transit_rows(arc, samples[:2], 0.1, 1.0, 0.5, 0.01, 250, 90, 110)
    assert np.array_equal(short[:9], rows[90:99]) and short[9:, :3].tolist() == [[0.3, 0.7, 0.2]] * 11


def test_transit_poses_between_infinite_samples_are_numpys_interpolation():
    # x samples 0, inf, -inf, 3 (the y and yaw columns plain): between 0 and inf the pose is inf, between inf
    # and -inf NaN, between -inf and 3 -inf; at the samples themselves the sample
    arc = np.arange(4.0)
    samples = np.column_stack([[0.0, math.inf, -math.inf, 3.0], np.zeros(4), np.zeros(4)])
    with np.errstate(invalid="ignore"):  # inf - inf, when the kernel runs as Python (JIT off)
        rows = transit_rows(arc, samples, 0.0, 3.0, 0.5, 0.01, 601, 0, 601)
    x = rows[[99, 199, 299, 399, 499, 599], 0]  # arc lengths 0.5, 1, ..., 3
    assert np.array_equal(x, [math.inf, math.inf, math.nan, -math.inf, -math.inf, 3.0], equal_nan=True)
    reference = np.interp(np.minimum((np.arange(601) + 1) * 0.005, 3.0), arc, samples[:, 0])
    assert np.array_equal(rows[:, 0], reference, equal_nan=True)


@pytest.mark.parametrize("planned", [1, 2, 10])
def test_a_transit_that_ends_short_of_its_length_turns_at_the_samples_rate_to_its_last_row(planned):
    # yaw grows 1 rad per metre along the arc, at 0.5 m/s: 0.5 rad/s on every row, the first and last rows'
    # one-sided differences included; a single row has no difference (numpy's gradient needs two): rate 0
    arc = np.array([0.0, 1.0])
    samples = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0]])
    rows = transit_rows(arc, samples, 0.0, 1.0, 0.5, 0.01, planned, 0, planned)
    assert np.all(rows[:, 3] > 0.0)  # still moving on the last row
    expected = 0.0 if planned == 1 else 0.5
    assert rows[:, 5] == pytest.approx([expected] * planned, abs=1e-9)
