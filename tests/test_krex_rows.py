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
