"""The car's per-step control rows (x, y, yaw, vx, vy, w), compiled with numba.

A candidate's first chunk is often its last (it meets a wall), so making its rows costs mostly a call's
fixed cost, which a dozen numpy array calls per transit (unwrap, three interps, the heading rate, the
stacking) would multiply. Each kernel here is one call. They compute what numpy's `unwrap`, `interp` and `gradient` compute, in the same order
of floating-point operations, so the rows are the same bit for bit (tests/test_krex_rows.py).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from rearrange.compiling import compiling_notice

__all__ = ["arc_rows", "compile_rows", "straight_rows", "transit_rows"]


def _unwrapped_yaw_loop(raw, start_yaw):
    """numpy.unwrap of the samples' yaw column (period 2 pi), offset so the first equals `start_yaw`."""
    m = raw.shape[0]
    yaw = np.empty(m)
    yaw[0] = raw[0, 2]
    pi, period = np.pi, 2.0 * np.pi
    correction = 0.0
    for i in range(1, m):
        dd = raw[i, 2] - raw[i - 1, 2]
        # numpy's float mod: fmod, then moved into the (positive) divisor's sign
        mod = np.fmod(dd + pi, period)
        if mod < 0.0:
            mod += period
        ddmod = mod - pi
        if ddmod == -pi and dd > 0.0:
            ddmod = pi
        ph_correct = ddmod - dd
        if abs(dd) < pi:
            ph_correct = 0.0
        correction += ph_correct
        yaw[i] = raw[i, 2] + correction
    offset = start_yaw - yaw[0]
    for i in range(m):
        yaw[i] += offset
    return yaw


# The kernels are compiled by a call rather than a decorator, so mutation testing (which leaves decorated
# functions alone) mutates them too, running them as Python with NUMBA_DISABLE_JIT=1 (TESTING.md).
_unwrapped_yaw = njit(cache=True, inline="always", error_model="numpy")(_unwrapped_yaw_loop)


def _transit_rows(arc, raw, start_yaw, length, speed, dt, planned, begin, end):
    """Rows [begin, end) of a transit timed at constant `speed` along a curve of `length` whose samples
    `raw` (x, y, yaw) lie at arc lengths `arc` and cover every row asked for and its neighbours; the yaw is
    made continuous from `start_yaw`, the heading rate is numpy's `gradient` over all `planned` rows, and
    the car stands once at the end."""
    m = raw.shape[0]
    xp = arc[:m]
    samples = raw.copy()
    samples[:, 2] = _unwrapped_yaw(raw, start_yaw)
    lo, hi = max(begin - 1, 0), min(end + 1, planned)
    n = hi - lo
    poses = np.empty((n, 3))
    s = np.empty(n)
    slopes = np.zeros(3)
    j = -1
    for i in range(n):
        x = min((lo + i + 1) * dt * speed, length)
        s[i] = x
        # numpy.interp of each column at x: the bracket xp[j] <= x < xp[j + 1] only moves on (x increases)
        bracket = max(j, 0)
        while bracket + 1 < m and xp[bracket + 1] <= x:
            bracket += 1
        if bracket != j:
            j = bracket
            if j + 1 < m:  # a division per bracket: one per row and column made this loop 10x slower
                for k in range(3):
                    slopes[k] = (samples[j + 1, k] - samples[j, k]) / (xp[j + 1] - xp[j])
        for k in range(3):
            if j == m - 1 or xp[j] == x:
                poses[i, k] = samples[j, k]
                continue
            value = slopes[k] * (x - xp[j]) + samples[j, k]
            if math.isnan(value):
                value = slopes[k] * (x - xp[j + 1]) + samples[j + 1, k]
                if math.isnan(value) and samples[j, k] == samples[j + 1, k]:
                    value = samples[j, k]
            poses[i, k] = value
    rows = np.empty((end - begin, 6))
    first = begin - lo
    for r in range(end - begin):
        i, t = first + r, begin + r
        if planned <= 1:
            rate = 0.0
        elif t == 0:
            rate = (poses[i + 1, 2] - poses[i, 2]) / dt
        elif t == planned - 1:
            rate = (poses[i, 2] - poses[i - 1, 2]) / dt
        else:
            rate = (poses[i + 1, 2] - poses[i - 1, 2]) / (2.0 * dt)
        moving = s[i] < length
        v = speed if moving else 0.0
        rows[r, 0], rows[r, 1], rows[r, 2] = poses[i, 0], poses[i, 1], poses[i, 2]
        rows[r, 3] = v * math.cos(poses[i, 2])
        rows[r, 4] = v * math.sin(poses[i, 2])
        rows[r, 5] = rate * (1.0 if moving else 0.0)  # numpy's rate * moving, signed zeros and all
    return rows


def _arc_rows(x0, y0, yaw0, v, omega, dt, begin, end):
    """Rows [begin, end) of the exact bicycle-model arc at speed `v` and heading rate `omega` from a pose."""
    rows = np.empty((end - begin, 6))
    for r in range(end - begin):
        t = (begin + r + 1) * dt
        yaw = yaw0 + omega * t
        if abs(omega) > 1e-9:
            x = x0 + v / omega * (math.sin(yaw) - math.sin(yaw0))
            y = y0 - v / omega * (math.cos(yaw) - math.cos(yaw0))
        else:
            x = x0 + v * t * math.cos(yaw0)
            y = y0 + v * t * math.sin(yaw0)
        rows[r, 0], rows[r, 1], rows[r, 2] = x, y, yaw
        rows[r, 3], rows[r, 4], rows[r, 5] = v * math.cos(yaw), v * math.sin(yaw), omega
    return rows


def _straight_rows(x0, y0, yaw0, distance, speed, dt, begin, end):
    """Rows [begin, end) of driving `distance` straight ahead from a pose at `speed`, then standing."""
    rows = np.empty((end - begin, 6))
    c, sn = math.cos(yaw0), math.sin(yaw0)
    for r in range(end - begin):
        s = min((begin + r + 1) * dt * speed, distance)
        rows[r, 0], rows[r, 1], rows[r, 2] = x0 + s * c, y0 + s * sn, yaw0
        rows[r, 3], rows[r, 4], rows[r, 5] = speed * c, speed * sn, 0.0
    return rows


_kernel = njit(cache=True, nogil=True, error_model="numpy")
transit_rows = _kernel(_transit_rows)
arc_rows = _kernel(_arc_rows)
straight_rows = _kernel(_straight_rows)


@functools.cache
def compile_rows() -> None:
    """Compile (or load from numba's disk cache) the kernels once per process, before a plan's clock starts."""
    with compiling_notice("the car's control rows"):
        raw = np.zeros((2, 3))
        transit_rows(np.array([0.0, 1.0]), raw, 0.0, 1.0, 0.5, 0.01, 3, 0, 2)
        arc_rows(0.0, 0.0, 0.0, 0.5, 0.1, 0.01, 0, 2)
        straight_rows(0.0, 0.0, 0.0, 1.0, 0.5, 0.01, 0, 2)
