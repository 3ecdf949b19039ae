"""Kinematics of the Barrett WAM as HERB mounts it beside a table: the joint table, forward kinematics, the
end-effector's planar pose and its distance from its plane, and level joints for a planar pose by IK.

The numeric work is compiled in `wam_ik`; these functions take configurations with any leading dimensions.
`rearrange.robots.herb` builds the robot (its MJCF, controls and primitives) on them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from rearrange.robots import wam_ik

__all__ = [
    "DEFAULT_PLANE_HEIGHT",
    "DEFAULT_TABLE_HEIGHT",
    "JOINTS",
    "JOINT_LIMITS",
    "SHOULDER_HEIGHT",
    "TOOL_OFFSET",
    "arm_kinematics",
    "arm_points",
    "base_frame",
    "ee_pose",
    "forward_kinematics",
    "heading",
    "level_joints",
    "plane_errors",
    "rpy_matrix",
    "wrap",
]

# Joint frames of the WAM (origin xyz and rpy relative to the previous link frame), as in the HERB URDF.
JOINTS = (
    ((0.22, 0.14, 0.346), (0.0, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (-math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
    ((0.045, 0.0, 0.55), (-math.pi / 2, 0.0, 0.0)),
    ((-0.045, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.0, 0.3), (-math.pi / 2, 0.0, 0.0)),
    ((0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0)),
)
JOINT_LIMITS = np.array([[-2.6, 2.6], [-2.0, 2.0], [-2.8, 2.8], [-0.9, 3.1], [-4.76, 1.24], [-1.6, 1.6], [-3.0, 3.0]])
TOOL_OFFSET = 0.06  # m, tool frame beyond j7 along its z
SHOULDER_HEIGHT = 0.36  # m, j1's origin (the shoulder) above the table top
DEFAULT_TABLE_HEIGHT = 0.74
DEFAULT_PLANE_HEIGHT = 0.07  # m, EE above the table top: the 6 cm paddle spans 4-10 cm, objects are 10 cm tall


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def base_frame(base: Sequence[float], table_height: float) -> tuple[np.ndarray, np.ndarray]:
    """World pose (R, p) of the arm base frame: at (x, y), turned by yaw, the shoulder SHOULDER_HEIGHT above
    the table top."""
    x, y, yaw = base
    z = table_height + SHOULDER_HEIGHT - JOINTS[0][0][2]
    return rpy_matrix(0.0, 0.0, yaw), np.array([x, y, z])


def forward_kinematics(q: ArrayLike, base=(0.0, 0.0, 0.0), table_height: float = DEFAULT_TABLE_HEIGHT):
    """Joint frames of configurations `q` (..., 7) in the world.

    Returns (origins, axes, tool_p, tool_R): joint origins (..., 7, 3), joint z axes (..., 7, 3), the tool
    frame's position (..., 3) and rotation (..., 3, 3).
    """
    q = np.asarray(q, float)
    lead = q.shape[:-1]
    origins, axes, tool, R = arm_kinematics(base, table_height, 0.0).frames(q.reshape(-1, 7))
    return (
        origins.reshape(lead + (7, 3)),
        axes.reshape(lead + (7, 3)),
        tool.reshape(lead + (3,)),
        R.reshape(lead + (3, 3)),
    )


def heading(R: np.ndarray) -> np.ndarray:
    """Heading of tool z projected on the table (tool x's if tool z is vertical)."""
    zx, zy = R[..., 0, 2], R[..., 1, 2]
    flat = np.hypot(zx, zy) < 1e-9
    return np.where(flat, np.arctan2(-R[..., 1, 0], -R[..., 0, 0]), np.arctan2(zy, zx))


def ee_pose(q: ArrayLike, base=(0.0, 0.0, 0.0), table_height: float = DEFAULT_TABLE_HEIGHT) -> np.ndarray:
    """The EE's (x, y, z, yaw) for configurations `q` (..., 7): the tool frame's position and heading."""
    _, _, p, R = forward_kinematics(q, base, table_height)
    return np.concatenate([p, heading(R)[..., None]], axis=-1)


def plane_errors(
    q: ArrayLike,
    base=(0.0, 0.0, 0.0),
    table_height: float = DEFAULT_TABLE_HEIGHT,
    plane_height: float = DEFAULT_PLANE_HEIGHT,
) -> tuple[np.ndarray, np.ndarray]:
    """How far configurations `q` (..., 7) put the EE off its plane: (height error in m, tilt in rad)."""
    _, _, p, R = forward_kinematics(q, base, table_height)
    height = p[..., 2] - (table_height + plane_height)
    # tilt: the angle between the EE's orientation and the level one at the same heading
    yaw = heading(R)
    c, s = np.cos(yaw), np.sin(yaw)
    level = np.stack(
        [
            np.stack([np.zeros_like(c), -s, c], -1),
            np.stack([np.zeros_like(c), c, s], -1),
            np.stack([-np.ones_like(c), np.zeros_like(c), np.zeros_like(c)], -1),
        ],
        axis=-2,
    )
    cos_angle = (np.einsum("...ij,...ij->...", level, R) - 1.0) / 2.0
    return height, np.arccos(np.clip(cos_angle, -1.0, 1.0))


def arm_points(q: ArrayLike, base=(0.0, 0.0, 0.0), table_height: float = DEFAULT_TABLE_HEIGHT) -> np.ndarray:
    """The arm as a polyline (..., 6, 3) of its distinct joint origins: the base frame, j1 (shoulder), j4
    (elbow), j5, j6 (wrist), then the tool point (EE)."""
    origins, _, tool_p, _ = forward_kinematics(q, base, table_height)
    _, p0 = base_frame(base, table_height)
    base_p = np.broadcast_to(p0, tool_p.shape)
    return np.stack(
        [base_p, origins[..., 0, :], origins[..., 3, :], origins[..., 4, :], origins[..., 5, :], tool_p], axis=-2
    )


def level_joints(
    ee: tuple[float, float, float],
    base=(0.0, 0.0, 0.0),
    table_height: float = DEFAULT_TABLE_HEIGHT,
    plane_height: float = DEFAULT_PLANE_HEIGHT,
    seed=None,
    tries: int = 40,
) -> np.ndarray | None:
    """Joints within the limits that put the EE level at planar pose `ee` (x, y, yaw) on its plane, or None.

    Damped least squares from `seed` (default: a forward-reaching elbow-up posture), then random restarts.
    """
    kin = arm_kinematics(base, table_height, plane_height)
    rng = np.random.default_rng(0)
    seeds = [np.array(seed, float)] if seed is not None else []
    seeds += [np.array([0.0, 0.9, 0.0, 1.6, 0.0, -0.9, 0.0])]
    seeds += [rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1]) for _ in range(tries)]
    target = np.asarray(ee, float)
    for q in seeds:
        q = q.copy()
        for _ in range(300):
            p, R, J = kin.jacobian(q)
            err = kin.pose_error(p, R, target)
            if np.abs(err).max() < 1e-9:
                break
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), err)
            dq *= min(1.0, 0.3 / max(np.abs(dq).max(), 1e-12))
            q += dq
        p, R, _ = kin.jacobian(q)
        height, tilt = plane_errors(q, base, table_height, plane_height)
        yaw_err = abs(wrap(float(heading(R)) - target[2]))
        if (
            abs(height) < 1e-6
            and tilt < 1e-6
            and yaw_err < 1e-6
            and np.hypot(*(p[:2] - target[:2])) < 1e-6
            and np.all(q >= JOINT_LIMITS[:, 0])
            and np.all(q <= JOINT_LIMITS[:, 1])
        ):
            return q
    return None


def arm_kinematics(base, table_height: float, plane_height: float) -> wam_ik.Arm:
    """The compiled kinematics' constants for an arm base pose and plane (the joint table's fixed rotations
    are rolls about x only)."""
    assert all(pitch == yaw == 0.0 for _, (_, pitch, yaw) in JOINTS)
    R0, p0 = base_frame(base, table_height)
    return wam_ik.Arm(
        R0, p0, [xyz for xyz, _ in JOINTS], [rpy[0] for _, rpy in JOINTS], TOOL_OFFSET, table_height + plane_height
    )


def wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
