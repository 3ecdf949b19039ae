"""Per-step validity of roll-outs: each candidate's first invalid physics step, and why.

`rearrange.world` rolls candidates out in MuJoCo and hands the recorded states and sensor values here. The
check runs on every physics step of every candidate, so it is compiled (BENCHMARKS.md, "Validity checks
and lazy controls", says what that saves). The loop stops at each candidate's first invalid step, which is
all the world needs.

A step is invalid, in this order of precedence (`INVALID_REASONS` names the codes):
- "unstable": simulated time did not advance (MuJoCo froze the state after a warning) or a position is not
  finite;
- "obstacle": the robot touches a static obstacle (a contact sensor);
- "bounds": a footprint (an object's, or the robot's own if it has one) leaves the world bounds;
- "penetration": some contact is deeper than the limit (a min-distance sensor);
- "robot": a joint leaves its limits, a robot sensor leaves its band, or the robot lags its commanded
  position by more than its tracking tolerance (it is blocked, and the kinematic model no longer holds).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from rearrange.compiling import compiling_notice

__all__ = ["INVALID_REASONS", "StepChecks", "first_invalid_steps"]

# Why a candidate stopped early; index 0 means it ran to its end.
INVALID_REASONS = ("ok", "obstacle", "bounds", "penetration", "unstable", "robot")
_OBSTACLE, _BOUNDS, _PENETRATION, _UNSTABLE, _ROBOT = 1, 2, 3, 4, 5


@dataclass(frozen=True)
class StepChecks:
    """Everything the check needs about one model, as arrays (built once per world).

    Rows of a roll-out's state hold time, then qpos; qpos starts with the robot's `dof` joints. Footprints
    are planar shapes whose (x, y, yaw) sit at qpos columns `footprint_columns`, with `footprint_sizes` rows
    (half length, half width, 1 if a cylinder of radius half length else 0).
    """

    timestep: float
    dof: int
    nq: int
    obstacle_sensor: int  # sensordata address of the robot-obstacle contact sensor
    distance_sensor: int  # sensordata address of the minimum contact distance
    max_penetration: float
    bounds: np.ndarray  # (4,) x low, x high, y low, y high
    footprint_columns: np.ndarray  # (m,) int
    footprint_sizes: np.ndarray  # (m, 3)
    joint_low: np.ndarray  # (dof,) -inf where unlimited
    joint_high: np.ndarray
    tracking_tolerance: float
    # sensordata address of a value that must stay within `band_tolerance` of `band_center` (-1: none)
    band_sensor: int
    band_center: float
    band_tolerance: float
    _arguments: tuple = field(init=False, repr=False, compare=False, default=())  # the kernel's, made once

    def __post_init__(self):
        sizes = self.footprint_sizes
        # enclosing-circle radius per footprint, a hair larger so the quick test never accepts what the exact
        # one would reject
        radius = np.hypot(sizes[:, 0], np.where(sizes[:, 2] > 0, 0.0, sizes[:, 1])) * (1 + 1e-9) + 1e-12
        # the constants the compiled loop takes after the per-batch arrays, made once
        arguments = (
            self.timestep,
            self.dof,
            self.nq,
            self.obstacle_sensor,
            self.distance_sensor,
            self.max_penetration,
            np.ascontiguousarray(self.bounds, float),
            np.ascontiguousarray(self.footprint_columns, np.int64),
            np.ascontiguousarray(self.footprint_sizes, float),
            np.ascontiguousarray(radius, float),
            np.ascontiguousarray(self.joint_low, float),
            np.ascontiguousarray(self.joint_high, float),
            self.tracking_tolerance,
            self.band_sensor,
            self.band_center,
            self.band_tolerance,
        )
        object.__setattr__(self, "_arguments", arguments)


def first_invalid_steps(
    checks: StepChecks,
    initial_time: np.ndarray,
    states: np.ndarray,
    sensors: np.ndarray,
    controls: np.ndarray,
    ends: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """For each candidate b of a roll-out chunk, the index of its first invalid step among its first
    `ends[b]` steps (-1 if none) and the reason code there (0 if none).

    `initial_time` (batch,) is the simulated time before the chunk; `states` (batch, steps, nstate) the
    full-physics states after every step; `sensors` (batch, steps, nsensordata) the sensor values MuJoCo
    recorded during each step; `controls` (batch, steps, nu) the controls, which begin with the robot's
    position targets.
    """
    return _first_invalid(
        np.ascontiguousarray(initial_time, float),
        np.ascontiguousarray(states),
        np.ascontiguousarray(sensors),
        np.ascontiguousarray(controls),
        np.ascontiguousarray(ends, np.int64),
        *checks._arguments,
    )


def _first_invalid_steps_loop(
    initial_time,
    states,
    sensors,
    controls,
    ends,
    dt,
    dof,
    nq,
    obstacle_sensor,
    distance_sensor,
    max_penetration,
    bounds,
    footprint_columns,
    footprint_sizes,
    radius,
    joint_low,
    joint_high,
    tracking_tolerance,
    band_sensor,
    band_center,
    band_tolerance,
):
    # One flat loop: a helper taking row views cost 4x as much per step.
    batch = states.shape[0]
    first = np.full(batch, -1, np.int64)
    reason = np.zeros(batch, np.int64)
    for b in range(batch):
        previous_time = initial_time[b]
        for t in range(ends[b]):
            code = 0
            # MuJoCo's roll-out freezes the state once it raises a warning (e.g. unstable accelerations), so
            # time stops advancing. A NaN or inf anywhere makes the positions' sum non-finite.
            total = 0.0
            for k in range(1, 1 + nq):
                total += states[b, t, k]
            if states[b, t, 0] - previous_time < 0.5 * dt or not math.isfinite(total):
                code = _UNSTABLE
            elif sensors[b, t, obstacle_sensor] > 0:
                code = _OBSTACLE
            else:
                for f in range(len(footprint_columns)):
                    c = 1 + footprint_columns[f]
                    x, y, r = states[b, t, c], states[b, t, c + 1], radius[f]
                    if x - r >= bounds[0] and x + r <= bounds[1] and y - r >= bounds[2] and y + r <= bounds[3]:
                        continue  # the enclosing circle is inside: no trigonometry needed
                    hx = hy = footprint_sizes[f, 0]  # a cylinder's radius
                    if footprint_sizes[f, 2] == 0:
                        cos, sin = abs(math.cos(states[b, t, c + 2])), abs(math.sin(states[b, t, c + 2]))
                        hx = cos * footprint_sizes[f, 0] + sin * footprint_sizes[f, 1]
                        hy = sin * footprint_sizes[f, 0] + cos * footprint_sizes[f, 1]
                    inside = x - hx >= bounds[0] and x + hx <= bounds[1] and y - hy >= bounds[2] and y + hy <= bounds[3]
                    if not inside:
                        code = _BOUNDS
                        break
            if code == 0 and sensors[b, t, distance_sensor] < -max_penetration:
                code = _PENETRATION
            if code == 0:
                for j in range(dof):
                    q = states[b, t, 1 + j]
                    lags = abs(q - controls[b, t, j]) > tracking_tolerance
                    if not (q >= joint_low[j] and q <= joint_high[j]) or lags:
                        code = _ROBOT
                        break
            if code == 0 and band_sensor >= 0 and not abs(sensors[b, t, band_sensor] - band_center) <= band_tolerance:
                code = _ROBOT
            if code:
                first[b], reason[b] = t, code
                break
            previous_time = states[b, t, 0]
    return first, reason


# Compiled by a call rather than a decorator, so mutation testing (which leaves decorated functions alone)
# mutates the loop too, running it as Python with NUMBA_DISABLE_JIT=1 (TESTING.md).
_first_invalid = njit(cache=True, nogil=True)(_first_invalid_steps_loop)


@functools.cache
def compile_checks() -> None:
    """Compile (or load from numba's disk cache) the check once per process, before any plan's clock starts:
    seconds on a first run (a line on a terminal says so), a fraction of a second from the cache."""
    checks = StepChecks(
        0.01,
        1,
        1,
        0,
        1,
        0.02,
        np.array([-1.0, 1.0, -1.0, 1.0]),
        np.zeros(0, np.int64),
        np.zeros((0, 3)),
        np.zeros(1) - np.inf,
        np.zeros(1) + np.inf,
        0.05,
        -1,
        0.0,
        0.0,
    )
    with compiling_notice("the validity check"):
        first_invalid_steps(
            checks, np.zeros(1), np.zeros((1, 1, 3)), np.zeros((1, 1, 2)), np.zeros((1, 1, 1)), np.ones(1, np.int64)
        )
