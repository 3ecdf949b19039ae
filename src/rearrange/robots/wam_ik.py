"""Compiled inner loops of HERB's arm plans: forward kinematics, the Jacobian and the control-node loops of
random actions and straight EE lines (see `rearrange.robots.herb` for what they compute and why).

These loops run once per control node of every candidate, so in Python they cost more than the physics
they feed; numba compiles them (cached on disk after the first run). They take every constant as an
argument, so `herb.py` stays the one home of the arm's numbers. A plan made here is deterministic: the
same action from the same joints gives the same controls bit for bit, which a replay relies on.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba import njit

from rearrange.compiling import compiling_notice

__all__ = [
    "Arm",
    "compile_loops",
    "frames",
    "frames_many",
    "hermite",
    "jacobian",
    "line_nodes",
    "pose_error",
    "random_nodes",
]


class Arm:
    """The arm's constants in the form the compiled loops take (arrays and floats)."""

    def __init__(self, R0: np.ndarray, p0: np.ndarray, offsets, rolls, tool_offset: float, plane_z: float):
        self.R0 = np.ascontiguousarray(R0, float)
        self.p0 = np.ascontiguousarray(p0, float)
        self.offsets = np.ascontiguousarray(offsets, float)  # (7, 3) joint origins in the previous frame
        rolls = np.asarray(rolls, float)
        if not np.all((rolls == 0.0) | (np.abs(np.abs(rolls) - math.pi / 2) < 1e-12)):
            raise ValueError("the compiled chain supports fixed joint rolls of 0 or +-90 degrees only")
        self.rolls = np.sign(rolls)  # (7,) -1, 0 or +1: a fixed -90, 0 or +90 degree roll
        self.tool_offset = float(tool_offset)
        self.plane_z = float(plane_z)

    def jacobian(self, q: np.ndarray):
        """Tool position (3,), rotation (3, 3) and world-frame Jacobian (6, 7) for joints `q`."""
        return jacobian(np.ascontiguousarray(q, float), self.R0, self.p0, self.offsets, self.rolls, self.tool_offset)

    def frames(self, qs: np.ndarray):
        """Joint origins (n, 7, 3), z axes (n, 7, 3), tool positions (n, 3) and rotations (n, 3, 3) of joints
        qs (n, 7)."""
        return frames_many(
            np.ascontiguousarray(qs, float), self.R0, self.p0, self.offsets, self.rolls, self.tool_offset
        )

    def pose_error(self, p: np.ndarray, R: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Desired minus current (x, y, z, rotation vector) toward the level EE at planar pose `target`."""
        return pose_error(p, R, np.ascontiguousarray(target, float), self.plane_z)

    def tool_pose(self, q: np.ndarray) -> np.ndarray:
        """The EE's (x, y, z, yaw) for joints `q` (7,)."""
        return tool_pose(np.ascontiguousarray(q, float), self.R0, self.p0, self.offsets, self.rolls, self.tool_offset)

    @property
    def chain(self) -> tuple:
        """The arguments every compiled loop ends with."""
        return self.R0, self.p0, self.offsets, self.rolls, self.tool_offset, self.plane_z


def _frames(q, R0, p0, offsets, rolls, tool_offset):
    """Joint origins (7, 3), joint z axes (7, 3), tool position (3,) and rotation (3, 3) of joints q."""
    a = R0[:, 0].copy()
    b = R0[:, 1].copy()
    c = R0[:, 2].copy()
    p = p0.copy()
    origins = np.empty((7, 3))
    axes = np.empty((7, 3))
    for i in range(7):
        for r in range(3):
            p[r] = p[r] + a[r] * offsets[i, 0] + b[r] * offsets[i, 1] + c[r] * offsets[i, 2]
        if rolls[i] < 0:  # Rx(-pi/2): (a, b, c) -> (a, -c, b)
            for r in range(3):
                b[r], c[r] = -c[r], b[r]
        elif rolls[i] > 0:  # Rx(+pi/2): (a, b, c) -> (a, c, -b)
            for r in range(3):
                b[r], c[r] = c[r], -b[r]
        origins[i] = p
        axes[i] = c
        co, si = math.cos(q[i]), math.sin(q[i])
        for r in range(3):
            a[r], b[r] = co * a[r] + si * b[r], -si * a[r] + co * b[r]
    R = np.empty((3, 3))
    R[:, 0], R[:, 1], R[:, 2] = a, b, c
    return origins, axes, p + tool_offset * c, R


def _jacobian(q, R0, p0, offsets, rolls, tool_offset):
    """Tool position, rotation (columns x, y, z) and the Jacobian (rows v, then omega) of joints q."""
    origins, axes, tool, R = frames(q, R0, p0, offsets, rolls, tool_offset)
    J = np.empty((6, 7))
    for i in range(7):
        z = axes[i]
        d = tool - origins[i]
        J[0, i] = z[1] * d[2] - z[2] * d[1]
        J[1, i] = z[2] * d[0] - z[0] * d[2]
        J[2, i] = z[0] * d[1] - z[1] * d[0]
        J[3, i], J[4, i], J[5, i] = z[0], z[1], z[2]
    return tool, R, J


def _frames_many(qs, R0, p0, offsets, rolls, tool_offset):
    """`frames` of every row of qs (n, 7): origins (n, 7, 3), axes (n, 7, 3), tools (n, 3), rotations (n, 3, 3)."""
    n = qs.shape[0]
    origins, axes = np.empty((n, 7, 3)), np.empty((n, 7, 3))
    tools, Rs = np.empty((n, 3)), np.empty((n, 3, 3))
    for j in range(n):
        origins[j], axes[j], tools[j], Rs[j] = frames(qs[j], R0, p0, offsets, rolls, tool_offset)
    return origins, axes, tools, Rs


def _level_rotation_error_loop(R, yaw):
    """Rotation vector (small-angle form) turning R toward the level EE at heading yaw:
    D = [[0, -s, c], [0, c, s], [-1, 0, 0]], E = D R^T, w = vee(E - E^T) / 2."""
    c, s = math.cos(yaw), math.sin(yaw)
    e21, e12 = -R[1, 0], c * R[2, 1] + s * R[2, 2]
    e02, e20 = -s * R[2, 1] + c * R[2, 2], -R[0, 0]
    e10, e01 = c * R[0, 1] + s * R[0, 2], -s * R[1, 1] + c * R[1, 2]
    return 0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01)


def _pose_error(p, R, target, plane_z):
    """Desired minus current (6,): x, y, z and the rotation vector toward the level EE at planar pose
    `target` (x, y, yaw) on the plane at height `plane_z`."""
    wx, wy, wz = _level_rotation_error(R, target[2])
    return np.array([target[0] - p[0], target[1] - p[1], plane_z - p[2], wx, wy, wz])


def _within_loop(q, qdot, lo, hi, vlim):
    for j in range(7):
        if q[j] < lo[j] or q[j] > hi[j] or abs(qdot[j]) > vlim[j]:
            return False
    return True


def _interval_within_loop(previous, q, h, vlim):
    for j in range(7):
        if abs(q[j] - previous[j]) > h * vlim[j]:
            return False
    return True


def _random_nodes(
    q0,
    u,
    n_nodes,
    duration,
    h,
    ramp_time,
    speed_share,
    plane_tol,
    tilt_tol,
    lo,
    hi,
    vlim,
    R0,
    p0,
    offsets,
    rolls,
    tool_offset,
    plane_z,
):
    """Nodes and rates (n_nodes, 7) of a random action and how many are valid (duration NaN: no ramp down)."""
    nodes = np.zeros((n_nodes, 7))
    rates = np.zeros((n_nodes, 7))
    q = q0.copy()
    p, R, J = jacobian(q, R0, p0, offsets, rolls, tool_offset)
    count = 0
    for k in range(n_nodes):
        A = J[2:5].copy()  # v_z, omega_x, omega_y
        A_pinv = A.T @ np.linalg.inv(A @ A.T + 1e-10 * np.eye(3))
        if k > 0:
            yaw = math.atan2(R[1, 2], R[0, 2])
            wx, wy, _ = _level_rotation_error(R, yaw)
            err = np.array([plane_z - p[2], wx, wy])
            if abs(err[0]) > plane_tol or math.hypot(err[1], err[2]) > tilt_tol:
                break  # the plan cannot keep the EE on its plane
            q = q + A_pinv @ err
            if not _interval_within(nodes[k - 1], q, h, vlim):
                break
        move = u - A_pinv @ (A @ u)
        over = 0.0
        for j in range(7):
            over = max(over, abs(move[j]) / vlim[j])
        over /= speed_share
        if over > 1.0:
            move = move / over
        if not _within(q, move, lo, hi, vlim):
            break
        nodes[k] = q
        rates[k] = _ramp(k * h, duration, ramp_time) * move
        count = k + 1
        if k + 1 < n_nodes:
            q = q + h * _ramp((k + 0.5) * h, duration, ramp_time) * move  # the midpoint's speed: the ramp's mean
            p, R, J = jacobian(q, R0, p0, offsets, rolls, tool_offset)
    return nodes, rates, count


def _ramp_loop(t, duration, ramp_time):
    share = min(1.0, t / ramp_time)
    if not math.isnan(duration):
        share = min(share, max(0.0, (duration - t) / ramp_time))
    return share


def _progress_loop(t, cruise, ramp, end):
    """Share of a line done at time t (trapezoidal speed: ramps of `ramp` s, `cruise` s at full speed)."""
    if t >= end or cruise <= 0:
        return 1.0
    if t < ramp:
        return t * t / (2 * ramp * cruise)
    if t > cruise:
        return 1.0 - (end - t) ** 2 / (2 * ramp * cruise)
    return (t - ramp / 2) / cruise


def _line_nodes(
    q0,
    begin,
    delta,
    cruise,
    n_nodes,
    h,
    ramp_time,
    damping,
    centering_gain,
    mid,
    half_range,
    plane_tol,
    tilt_tol,
    line_tol,
    lo,
    hi,
    vlim,
    R0,
    p0,
    offsets,
    rolls,
    tool_offset,
    plane_z,
):
    """Nodes and rates (n_nodes, 7) of a straight EE line from planar pose `begin` by `delta` (x, y, yaw)
    and how many are valid."""
    nodes = np.zeros((n_nodes, 7))
    rates = np.zeros((n_nodes, 7))
    ramp = min(ramp_time, cruise)
    end = cruise + ramp
    q = q0.copy()
    p, R, J = jacobian(q, R0, p0, offsets, rolls, tool_offset)
    damp = damping * damping * np.eye(6)
    count = 0
    for k in range(n_nodes):
        t = k * h
        pinv = J.T @ np.linalg.inv(J @ J.T + damp)
        if k > 0:
            err = pose_error(p, R, begin + _progress(t, cruise, ramp, end) * delta, plane_z)
            if abs(err[2]) > plane_tol or math.hypot(err[3], err[4]) > tilt_tol:
                break  # the plan cannot keep the EE on its plane
            if math.hypot(err[0], err[1]) > line_tol or abs(err[5]) > 5 * line_tol:
                break  # ... or on its line
            q = q + pinv @ err
            if not _interval_within(nodes[k - 1], q, h, vlim):
                break
        rate = (_progress(t + h, cruise, ramp, end) - _progress(t, cruise, ramp, end)) / h
        v = np.zeros(6)  # the reference's mean planar twist over the next interval (0 once it is done)
        v[0], v[1], v[5] = rate * delta[0], rate * delta[1], rate * delta[2]
        center = centering_gain * (mid - q) / half_range
        qdot = pinv @ v + center - pinv @ (J @ center)
        if not _within(q, qdot, lo, hi, vlim):
            break
        nodes[k] = q
        rates[k] = qdot
        count = k + 1
        if k + 1 < n_nodes:
            q = q + h * qdot
            p, R, J = jacobian(q, R0, p0, offsets, rolls, tool_offset)
    return nodes, rates, count


def _hermite(nodes, rates, steps, every, h, vlim):
    """Cubic Hermite interpolation of nodes (positions and rates, one node every `every` rows of duration
    h / every) for rows 0..steps-1; stops before the first row whose velocity exceeds a limit."""
    n = nodes.shape[0]
    usable = min(steps, (n - 1) * every) if n > 1 else 0
    pos = np.empty((max(usable, 0), 7))
    vel = np.empty((max(usable, 0), 7))
    for j in range(usable):
        k = j // every
        tau = (j - k * every) / every
        t2, t3 = tau * tau, tau * tau * tau
        for i in range(7):
            q0, q1, v0, v1 = nodes[k, i], nodes[k + 1, i], rates[k, i], rates[k + 1, i]
            pos[j, i] = (
                (2 * t3 - 3 * t2 + 1) * q0 + (t3 - 2 * t2 + tau) * h * v0 + (-2 * t3 + 3 * t2) * q1 + (t3 - t2) * h * v1
            )
            vel[j, i] = (
                (6 * t2 - 6 * tau) * q0
                + (3 * t2 - 4 * tau + 1) * h * v0
                + (-6 * t2 + 6 * tau) * q1
                + (3 * t2 - 2 * tau) * h * v1
            ) / h
            if abs(vel[j, i]) > vlim[i]:  # the spline between two nodes would exceed a velocity limit
                return pos[:j], vel[:j]
    return pos, vel


def _tool_pose(q, R0, p0, offsets, rolls, tool_offset):
    """(x, y, z, heading of tool z) of joints q (tool x's heading if tool z is vertical)."""
    tool, R, _ = jacobian(q, R0, p0, offsets, rolls, tool_offset)
    zx, zy = R[0, 2], R[1, 2]
    yaw = math.atan2(-R[1, 0], -R[0, 0]) if math.hypot(zx, zy) < 1e-9 else math.atan2(zy, zx)
    return np.array([tool[0], tool[1], tool[2], yaw])


# The kernels are compiled by a call rather than a decorator, so mutation testing (which leaves decorated
# functions alone) mutates them too, running them as Python with NUMBA_DISABLE_JIT=1 (TESTING.md). Each
# kernel calls the others by their compiled names, which numba resolves when it first compiles a caller.
_kernel = njit(cache=True, nogil=True)
_level_rotation_error = _kernel(_level_rotation_error_loop)
_within = _kernel(_within_loop)
_interval_within = _kernel(_interval_within_loop)
_ramp = _kernel(_ramp_loop)
_progress = _kernel(_progress_loop)
frames = _kernel(_frames)
jacobian = _kernel(_jacobian)
frames_many = _kernel(_frames_many)
pose_error = _kernel(_pose_error)
random_nodes = _kernel(_random_nodes)
line_nodes = _kernel(_line_nodes)
hermite = _kernel(_hermite)
tool_pose = _kernel(_tool_pose)


@functools.cache
def compile_loops() -> None:
    """Compile (or load from numba's disk cache) every loop once per process, so the first plan's clock does
    not include it: tens of seconds on a first run (a line on a terminal says so), under a second from the
    cache. The calls only choose the argument types numba compiles for; their values do not matter."""
    with compiling_notice("the arm's IK loops"):
        R0, p0, offsets, rolls, limits = np.eye(3), np.zeros(3), np.zeros((7, 3)), np.zeros(7), np.ones(7)
        q = np.zeros(7)
        random_nodes(
            q, q, 2, math.nan, 0.1, 0.2, 0.9, 0.01, 0.05, -limits, limits, limits, R0, p0, offsets, rolls, 0.06, 0.0
        )
        line_nodes(
            q,
            np.zeros(3),
            np.zeros(3),
            1.0,
            2,
            0.1,
            0.2,
            0.01,
            0.3,
            q,
            limits,
            0.01,
            0.05,
            0.01,
            -limits,
            limits,
            limits,
            R0,
            p0,
            offsets,
            rolls,
            0.06,
            0.0,
        )
        pose_error(p0, R0, np.zeros(3), 0.0)
        frames_many(np.zeros((1, 7)), R0, p0, offsets, rolls, 0.06)
        hermite(np.zeros((2, 7)), np.zeros((2, 7)), 1, 20, 0.1, limits)
        tool_pose(q, R0, p0, offsets, rolls, 0.06)
