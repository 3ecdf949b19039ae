"""The arm's compiled kinematics (`rearrange.robots.wam_ik`) against answers worked out by hand from the WAM's
published joint frames: forward kinematics of known joint vectors (and of any joints against a URDF chain
written out here), the Jacobian against finite differences of the forward kinematics, the level-pose error,
the control-node loops of random actions and straight EE lines (reaching a reachable line, refusing one out of
reach or off the plane) and the Hermite interpolation between nodes."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from rearrange.robots import wam_ik

# The WAM's joint frames (origin in the previous link frame, roll about x) and its tool offset, as published.
OFFSETS = [(0.22, 0.14, 0.346), (0, 0, 0), (0, 0, 0), (0.045, 0, 0.55), (-0.045, 0, 0), (0, 0, 0.3), (0, 0, 0)]
ROLLS = [0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2]
TOOL = 0.06
SHOULDER_Z = 0.346  # j1's origin above the arm base
LO, HI = np.full(7, -6.0), np.full(7, 6.0)
VLIM = np.array([0.75, 0.75, 2.0, 2.0, 2.5, 2.5, 2.5])
LAID_OUT = np.array([0.0, math.pi / 2, 0, 0, 0, 0, 0])  # upper arm and forearm along +x at shoulder height
# j2, j4 and j6 turn about the world y axis here: turns adding up to pi/2 leave the EE level, heading along j1
BENT = np.array([0.3, 0.5, 0.0, 2.0, 0.0, math.pi / 2 - 2.5, 0.0])


def rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rx(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def ry(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def arm(R0=None, p0=(0.0, 0.0, 0.0), plane_z: float = SHOULDER_Z) -> wam_ik.Arm:
    return wam_ik.Arm(np.eye(3) if R0 is None else R0, np.array(p0, float), OFFSETS, ROLLS, TOOL, plane_z)


def urdf_chain(q, R0, p0):
    """The URDF way: each joint's origin and fixed roll in its parent's frame, then its turn about z."""
    rot, p = np.array(R0, float), np.array(p0, float)
    origins, axes = [], []
    for offset, roll, angle in zip(OFFSETS, ROLLS, q):
        p = p + rot @ np.array(offset, float)
        rot = rot @ rx(roll)
        origins.append(p)
        axes.append(rot[:, 2])
        rot = rot @ rz(angle)
    return np.array(origins), np.array(axes), p + TOOL * rot[:, 2], rot


def level(yaw: float) -> np.ndarray:
    """The level EE at heading yaw: tool x straight down, tool z along the heading."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[0.0, -s, c], [0.0, c, s], [-1.0, 0.0, 0.0]])


# -- forward kinematics ------------------------------------------------------------------------------------


def test_the_arm_straight_up_has_every_joint_above_the_shoulder_and_the_tool_frame_unturned():
    origins, axes, tool, rot = wam_ik.frames(np.zeros(7), *arm().chain[:5])
    shoulder = (0.22, 0.14, 0.346)
    elbow = (0.265, 0.14, 0.896)  # 0.045 m forward of the upper arm, 0.55 m up
    wrist = (0.22, 0.14, 1.196)
    assert origins == pytest.approx(np.array([shoulder, shoulder, shoulder, elbow, (0.22, 0.14, 0.896), wrist, wrist]))
    z, y = (0, 0, 1), (0, 1, 0)  # a -90 degree roll puts the joint axis along the parent's y
    assert axes == pytest.approx(np.array([z, y, z, y, z, y, z]))
    assert tool == pytest.approx([0.22, 0.14, 1.256]) and rot == pytest.approx(np.eye(3))


def test_the_arm_laid_out_and_turned_and_the_elbow_bent_forward():
    # j2 = pi/2: the upper arm turns from up to +x about the world y axis, tool z along +x, tool x down
    origins, axes, tool, rot = wam_ik.frames(LAID_OUT, *arm().chain[:5])
    elbow, wrist = (0.77, 0.14, 0.301), (1.07, 0.14, 0.346)  # the elbow's jog now points down
    assert origins[3:] == pytest.approx(np.array([elbow, (0.77, 0.14, 0.346), wrist, wrist]))
    assert tool == pytest.approx([1.13, 0.14, 0.346]) and rot == pytest.approx(level(0.0))
    # and j1 = pi/2 turns it all about the shoulder's vertical axis to +y
    q = LAID_OUT + [math.pi / 2, 0, 0, 0, 0, 0, 0]
    origins, _, tool, rot = wam_ik.frames(q, *arm().chain[:5])
    assert origins[3] == pytest.approx([0.22, 0.69, 0.301]) and tool == pytest.approx([0.22, 1.05, 0.346])
    assert rot == pytest.approx(level(math.pi / 2))
    # j4 = pi/2 from straight up: the elbow's 0.045 m jog now points up, the forearm forward along +x
    origins, axes, tool, rot = wam_ik.frames(np.array([0, 0, 0, math.pi / 2, 0, 0, 0]), *arm().chain[:5])
    assert origins[4:] == pytest.approx(np.array([(0.265, 0.14, 0.941), (0.565, 0.14, 0.941), (0.565, 0.14, 0.941)]))
    assert tool == pytest.approx([0.625, 0.14, 0.941]) and rot == pytest.approx(level(0.0))
    # j7 turns only the tool frame about its own axis
    _, _, tool, rot = wam_ik.frames(np.array([0, 0, 0, 0, 0, 0, math.pi / 2]), *arm().chain[:5])
    assert tool == pytest.approx([0.22, 0.14, 1.256]) and rot == pytest.approx(rz(math.pi / 2))


def test_a_moved_and_turned_base_moves_and_turns_every_frame():
    base_R, base_p = rz(math.pi / 2), (1.0, 2.0, 3.0)
    origins, axes, tool, rot = wam_ik.frames(np.zeros(7), *arm(base_R, base_p).chain[:5])
    assert tool == pytest.approx([1.0 - 0.14, 2.0 + 0.22, 3.0 + 1.256])  # (x, y) -> (-y, x)
    assert origins[3] == pytest.approx([1.0 - 0.14, 2.0 + 0.265, 3.0 + 0.896])
    assert axes[1] == pytest.approx([-1.0, 0.0, 0.0]) and rot == pytest.approx(base_R)


def test_a_base_given_as_whole_numbers_is_taken_as_floats():
    quarter = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]  # rz(pi/2) and a position in whole numbers
    kin = wam_ik.Arm(quarter, [1, 2, 3], OFFSETS, ROLLS, TOOL, SHOULDER_Z)
    q = np.array([0.3, 0.5, -0.2, 2.0, 0.1, -0.6, 0.4])
    for got, want in zip(kin.frames(q[None]), urdf_chain(q, rz(math.pi / 2), (1.0, 2.0, 3.0))):
        assert got[0] == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("roll", [1.0, math.pi / 2 + 1e-6, math.pi])
def test_a_joint_roll_other_than_0_or_a_quarter_turn_is_refused(roll):
    rolls = list(ROLLS)
    rolls[3] = roll
    with pytest.raises(ValueError) as error:
        wam_ik.Arm(np.eye(3), np.zeros(3), OFFSETS, rolls, TOOL, SHOULDER_Z)
    assert str(error.value) == "the compiled chain supports fixed joint rolls of 0 or +-90 degrees only"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frames_of_any_joints_match_the_urdf_chain_one_by_one_and_batched(seed):
    rng = np.random.default_rng(seed)
    qs = rng.uniform(-3.0, 3.0, (4, 7))
    base_R, base_p = rz(rng.uniform(-3, 3)), rng.uniform(-1, 1, 3)
    chain = arm(base_R, base_p).chain[:5]
    many = wam_ik.frames_many(qs, *chain)
    for j, q in enumerate(qs):
        expected = urdf_chain(q, base_R, base_p)
        for got, batched, want in zip(wam_ik.frames(q, *chain), many, expected):
            assert got == pytest.approx(want, abs=1e-12) and batched[j] == pytest.approx(want, abs=1e-12)


def test_the_tool_pose_is_its_position_and_the_heading_of_tool_z_or_of_minus_tool_x_when_vertical():
    q = LAID_OUT + [0.4, 0, 0, 0, 0, 0, 0]
    x, y, z, yaw = wam_ik.tool_pose(q, *arm().chain[:5])
    assert (x, y, z, yaw) == pytest.approx((0.22 + 0.91 * math.cos(0.4), 0.14 + 0.91 * math.sin(0.4), 0.346, 0.4))
    # straight up, tool z is vertical: the heading is that of -tool x, here the base's -x turned by 0.5
    pose = arm(rz(0.5)).tool_pose(np.zeros(7))
    c, s = math.cos(0.5), math.sin(0.5)
    assert pose == pytest.approx([0.22 * c - 0.14 * s, 0.22 * s + 0.14 * c, 1.256, 0.5 - math.pi])
    # j2 leans the arm forward by 0.4 rad: tool z in the xz plane (no y part), heading 0 (tool x would give pi)
    pose = arm().tool_pose(np.array([0, 0.4, 0, 0, 0, 0, 0]))
    assert pose == pytest.approx([0.22 + 0.91 * math.sin(0.4), 0.14, 0.346 + 0.91 * math.cos(0.4), 0.0])


# -- Jacobian and pose error ---------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_jacobian_is_the_derivative_of_the_tool_position_and_rotation(seed):
    rng = np.random.default_rng(seed)
    kin = arm(rz(rng.uniform(-3, 3)), rng.uniform(-1, 1, 3))
    q = rng.uniform(-2.5, 2.5, 7)
    tool, rot, J = kin.jacobian(q)
    _, _, want_tool, want_R = urdf_chain(q, kin.R0, kin.p0)
    assert tool == pytest.approx(want_tool, abs=1e-12) and rot == pytest.approx(want_R, abs=1e-12)
    eps = 1e-6
    for i in range(7):
        step = np.zeros(7)
        step[i] = eps
        _, _, p_plus, R_plus = urdf_chain(q + step, kin.R0, kin.p0)
        _, _, p_minus, R_minus = urdf_chain(q - step, kin.R0, kin.p0)
        v = (p_plus - p_minus) / (2 * eps)
        W = (R_plus - R_minus) / (2 * eps) @ rot.T  # the skew matrix of the angular velocity
        assert J[:3, i] == pytest.approx(v, abs=1e-8), i
        assert J[3:, i] == pytest.approx([W[2, 1], W[0, 2], W[1, 0]], abs=1e-8), i


@pytest.mark.parametrize("axis", [rx, ry, rz])
def test_the_pose_error_is_the_offset_to_the_target_and_the_rotation_back_to_level(axis):
    yaw, angle = 0.7, 0.1
    kin = arm(plane_z=0.8)
    p = np.array([0.3, -0.2, 0.75])
    err = kin.pose_error(p, level(yaw), np.array([0.5, 0.1, yaw]))
    assert err == pytest.approx([0.2, 0.3, 0.05, 0.0, 0.0, 0.0], abs=1e-15)
    # the EE turned by angle about a world axis: the error turns it back (small-angle form: the sine)
    err = kin.pose_error(p, axis(angle) @ level(yaw), np.array([0.3, -0.2, yaw]))
    expected = np.zeros(6)
    expected[2] = 0.05
    expected[3 + [rx, ry, rz].index(axis)] = -math.sin(angle)
    assert err == pytest.approx(expected, abs=1e-15)
    # the level EE at another heading: a turn about the vertical by the difference
    err = kin.pose_error(p, level(yaw - angle), np.array([0.3, -0.2, yaw]))
    assert err[3:] == pytest.approx([0.0, 0.0, math.sin(angle)], abs=1e-15)


# -- random actions --------------------------------------------------------------------------------------------


def random(q0, u, n, duration=math.nan, h=0.1, lo=LO, hi=HI, plane_z=SHOULDER_Z):
    return wam_ik.random_nodes(
        np.array(q0, float), np.array(u, float), n, duration, h, 0.2, 0.9, 0.01, 0.05, lo, hi, VLIM,
        *arm(plane_z=plane_z).chain,
    )  # fmt: skip


def test_a_random_turn_of_the_shoulder_ramps_up_and_down_and_keeps_the_ee_level():
    # turning j1 moves the EE about the vertical only, so the whole velocity is kept (0.5 < 0.9 * 0.75)
    nodes, rates, count = random(LAID_OUT, [0.5, 0, 0, 0, 0, 0, 0], 8, duration=0.6)
    assert count == 8
    # the speed share at t = 0, 0.1, ..: up over 0.2 s, down to 0 at 0.6 s; each node moves at the mean of its
    # interval (the share at the interval's middle)
    assert rates[:, 0] == pytest.approx(0.5 * np.array([0, 0.5, 1, 1, 1, 0.5, 0, 0]), abs=1e-12)
    assert nodes[:, 0] == pytest.approx([0, 0.0125, 0.05, 0.1, 0.15, 0.1875, 0.2, 0.2], abs=1e-12)
    assert nodes[:, 1:] == pytest.approx(np.tile(LAID_OUT[1:], (8, 1)), abs=1e-9)
    assert np.all(rates[:, 1:] == pytest.approx(0.0, abs=1e-9))
    # without a duration it never ramps down
    nodes, rates, count = random(LAID_OUT, [0.5, 0, 0, 0, 0, 0, 0], 6)
    assert count == 6 and rates[:, 0] == pytest.approx([0, 0.25, 0.5, 0.5, 0.5, 0.5])


def test_a_random_velocity_is_projected_onto_the_plane_and_scaled_into_the_speed_share():
    q0 = BENT
    kin = arm()
    plane_z = kin.tool_pose(q0)[2]
    u = np.array([2.0, 30.0, -5.0, 10.0, 4.0, -20.0, 7.0])
    nodes, rates, count = random(q0, u, 4, plane_z=plane_z)
    assert count == 4 and nodes[0] == pytest.approx(q0)
    for node, rate in zip(nodes, rates):
        _, rot, J = kin.jacobian(node)
        assert J[2:5] @ rate == pytest.approx(np.zeros(3), abs=1e-2)  # no height, roll or pitch rate (of ~1)
        assert kin.tool_pose(node)[2] == pytest.approx(plane_z, abs=1e-4)
    # at full speed (from the second node) the fastest joint is at 0.9 of its limit
    assert max(abs(rates[3]) / VLIM) == pytest.approx(0.9)
    assert max(abs(rates[1]) / VLIM) == pytest.approx(0.45)
    # a velocity within the share keeps its size: half (the ramp at 0.1 s) of u less its part that the
    # out-of-plane rows of the Jacobian see
    _, slow, _ = random(q0, 1e-3 * u, 2, plane_z=plane_z)
    A = kin.jacobian(q0)[2][2:5]
    kept = 1e-3 * u - np.linalg.pinv(A) @ (A @ (1e-3 * u))
    assert slow[1] == pytest.approx(0.5 * kept, rel=1e-3)


def test_a_random_action_stops_at_a_joint_limit_and_off_its_plane():
    u = [0.5, 0, 0, 0, 0, 0, 0]
    hi = HI.copy()
    hi[0] = 0.12  # j1 passes 0.12 on its way from 0.1 to 0.15
    _, _, count = random(LAID_OUT, u, 8, duration=0.6, hi=hi)
    assert count == 4
    lo = LO.copy()
    lo[0] = 0.01  # the start itself is below it
    assert random(LAID_OUT, u, 8, lo=lo)[2] == 0
    # the EE starts 2 cm above its plane: more than 1 cm off, the plan stops after the first node
    assert random(LAID_OUT, u, 8, plane_z=SHOULDER_Z - 0.02)[2] == 1
    # 5 mm off: the next node is corrected onto the plane
    nodes, _, count = random(LAID_OUT, u, 3, plane_z=SHOULDER_Z - 0.005)
    assert count == 3 and arm().tool_pose(nodes[1])[2] == pytest.approx(SHOULDER_Z - 0.005, abs=1e-4)
    # ... unless the correction moves a joint faster than its limit allows over the interval (1 ms here)
    assert random(LAID_OUT, u, 3, h=0.001, plane_z=SHOULDER_Z - 0.005)[2] == 1
    # tilted by 0.08 rad about tool z (j7 turns the paddle): more than 0.05 rad off level
    tilted = LAID_OUT + [0, 0, 0, 0, 0, 0, 0.08]
    assert random(tilted, u, 8)[2] == 1
    # ... or by 0.08 rad about the world y axis (j6, 5 mm below the plane)
    assert random(LAID_OUT + [0, 0, 0, 0, 0, 0.08, 0], u, 8)[2] == 1
    nodes, _, count = random(LAID_OUT + [0, 0, 0, 0, 0, 0, 0.03], u, 3)
    p, rot, _ = arm().jacobian(nodes[1])
    roll, pitch = arm().pose_error(p, rot, np.array([0.0, 0.0, math.atan2(rot[1, 2], rot[0, 2])]))[3:5]
    assert count == 3 and math.hypot(roll, pitch) < 1e-3


def test_joints_and_speeds_exactly_at_their_limits_are_within_them():
    lo, hi, vlim = np.full(7, -1.5), np.full(7, 2.0), np.full(7, 0.5)
    assert wam_ik._within(lo, vlim, lo, hi, vlim) and wam_ik._within(hi, -vlim, lo, hi, vlim)
    for j in range(7):
        below, above, fast = lo.copy(), hi.copy(), vlim.copy()
        below[j], above[j], fast[j] = np.nextafter(lo[j], -9), np.nextafter(hi[j], 9), np.nextafter(0.5, 9)
        assert not wam_ik._within(below, vlim, lo, hi, vlim)
        assert not wam_ik._within(above, vlim, lo, hi, vlim)
        assert not wam_ik._within(hi, -fast, lo, hi, vlim)
    # over an interval of 0.25 s a joint may move by exactly 0.25 of its limit (0.125 rad here), not more
    previous = np.full(7, 0.5)
    assert wam_ik._interval_within(previous, previous + 0.125, 0.25, vlim)
    assert wam_ik._interval_within(previous, previous - 0.125, 0.25, vlim)
    for j in range(7):
        q = previous.copy()
        q[j] = np.nextafter(0.625, 9)
        assert not wam_ik._interval_within(previous, q, 0.25, vlim)


# -- straight EE lines ----------------------------------------------------------------------------------------


def line(q0, delta, cruise, n, line_tol=0.01, plane_z=None, lo=LO, off=(0.0, 0.0, 0.0), damping=0.01, gain=0.3):
    """A line from the EE's planar pose at q0 (moved by `off`) by `delta`, on the EE's plane at q0."""
    kin = arm(plane_z=arm().tool_pose(q0)[2] if plane_z is None else plane_z)
    x, y, z, yaw = kin.tool_pose(q0)
    begin = np.array([x, y, yaw]) + off
    mid, half = np.zeros(7), np.full(7, 3.0)
    nodes, rates, count = wam_ik.line_nodes(
        np.array(q0, float), begin, np.array(delta, float), cruise, n, 0.1, 0.2, damping, gain, mid, half,
        0.01, 0.05, line_tol, lo, HI, VLIM, *kin.chain,
    )  # fmt: skip
    return kin, begin, nodes, rates, count


def test_a_reachable_line_follows_its_trapezoidal_reference_to_its_end():
    delta = np.array([0.06, -0.08, 0.2])  # 0.1 m and 0.2 rad over 1 s at full speed, ramps of 0.2 s
    kin, begin, nodes, rates, count = line(BENT, delta, 1.0, 13)
    assert count == 13
    # the share of the line done at t = k 0.1 s: t^2 / 0.4 while ramping up, then (t - 0.1) / 1, then down
    share = [0, 0.025, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.975, 1.0]
    plane_z = kin.plane_z
    for k in range(1, 13):
        x, y, z, yaw = kin.tool_pose(nodes[k])
        assert (x, y, yaw) == pytest.approx(begin + share[k] * delta, abs=1e-5), k
        assert z == pytest.approx(plane_z, abs=1e-5)
    # each node's planar twist is the reference's mean over the next interval; the last one stands still
    for k in (0, 4, 11, 12):
        rate = (share[k + 1] - share[k]) / 0.1 if k < 12 else 0.0
        tool, rot, J = kin.jacobian(nodes[k])
        assert J @ rates[k] == pytest.approx([rate * delta[0], rate * delta[1], 0, 0, 0, rate * delta[2]], abs=1e-3), k


def test_a_line_out_of_reach_or_off_its_plane_stops_short():
    # 0.8 m further out is beyond the arm's 0.91 m reach from where it starts
    _, _, _, _, count = line(BENT, [0.8, 0.0, 0.0], 5.0, 52)
    assert 1 < count < 52
    # the EE starting 2 cm off its plane: no node after the first
    kin = arm()
    assert line(BENT, [0.05, 0.0, 0.0], 0.5, 8, plane_z=kin.tool_pose(BENT)[2] + 0.02)[4] == 1
    # a line tolerance tighter than the Euler prediction can follow at all
    assert line(BENT, [0.1, 0.0, 0.0], 0.5, 8, line_tol=1e-9)[4] == 1
    # a joint limit on the way: j1 turns from 0.3 down past 0.17 between the nodes at 0.5 s and 0.6 s
    nodes = line(BENT, [0.06, -0.08, 0.2], 1.0, 13)[2]
    assert nodes[5, 0] > 0.17 > nodes[6, 0]
    lo = LO.copy()
    lo[0] = 0.17
    assert line(BENT, [0.06, -0.08, 0.2], 1.0, 13, lo=lo)[4] == 6
    # ... and a start beyond a limit: no node at all
    lo[0] = 0.31
    assert line(BENT, [0.06, -0.08, 0.2], 1.0, 13, lo=lo)[4] == 0


def test_a_line_from_a_tilted_ee_or_from_beside_its_start_stops_after_the_first_node():
    level_ahead = BENT - [0.3, 0, 0, 0, 0, 0, 0]  # heading 0: tool z along +x
    assert line(level_ahead, [0.05, 0.0, 0.0], 0.5, 8)[4] == 8
    # tilted by 0.08 rad (more than 0.05) about the world x axis (j7), or about the world y axis (j6)
    assert line(level_ahead + [0, 0, 0, 0, 0, 0, 0.08], [0.05, 0.0, 0.0], 0.5, 8)[4] == 1
    assert line(level_ahead + [0, 0, 0, 0, 0, 0.08, 0], [0.05, 0.0, 0.0], 0.5, 8)[4] == 1
    # the line starting 2 cm (more than its 1 cm tolerance) beside the EE in x or in y, or 0.055 rad (more than
    # five times it) off the EE's heading
    for off in [(0.02, 0.0, 0.0), (0.0, 0.02, 0.0), (0.0, -0.02, 0.0), (0.0, 0.0, 0.055), (0.0, 0.0, -0.055)]:
        assert line(level_ahead, [0.05, 0.0, 0.0], 0.5, 8, off=off)[4] == 1, off
    # 5 mm beside it or 0.03 rad off its heading: corrected at the next node
    for off in [(0.005, 0.0, 0.0), (0.0, 0.005, 0.0), (0.0, 0.0, 0.03)]:
        assert line(level_ahead, [0.05, 0.0, 0.0], 0.5, 8, off=off)[4] == 8, off


@pytest.mark.parametrize("damping", [0.01, 0.1])
def test_a_lines_first_rate_is_the_damped_least_squares_answer_to_its_reference_twist(damping):
    # without centering: the joint rate x minimising |J x - v|^2 + damping^2 |x|^2, i.e. the least-squares
    # answer of J stacked on damping times the identity; v is the reference's mean twist over the first
    # 0.1 s: a quarter of the full speed (0.025 of the line done, t^2 / 0.4)
    delta = np.array([0.06, -0.08, 0.2])
    kin, _, nodes, rates, count = line(BENT, delta, 1.0, 2, damping=damping, gain=0.0)
    _, _, J = kin.jacobian(BENT)
    v = 0.25 * np.array([delta[0], delta[1], 0.0, 0.0, 0.0, delta[2]])
    want = np.linalg.lstsq(np.vstack([J, damping * np.eye(7)]), np.concatenate([v, np.zeros(7)]), rcond=None)[0]
    assert count == 2 and rates[0] == pytest.approx(want, rel=1e-9, abs=1e-12)


# -- Hermite interpolation between nodes -------------------------------------------------------------------


def test_hermite_rows_between_two_nodes_are_the_cubic_of_their_positions_and_rates():
    nodes = np.zeros((2, 7))
    rates = np.zeros((2, 7))
    nodes[1, 0] = 1.0  # joint 1 from 0 to 1 at rest at both ends: 3 t^2 - 2 t^3 of tau
    rates[0, 1] = 1.0  # joint 2 leaves 0 at 1 rad/s and comes back to rest at 0: h (tau^3 - 2 tau^2 + tau)
    rates[1, 2] = 2.0  # joint 3 arrives at 0 at 2 rad/s: h (tau^3 - tau^2) v1
    fast = np.full(7, 100.0)
    pos, vel = wam_ik.hermite(nodes, rates, 10, 4, 0.1, fast)
    assert pos.shape == (4, 7)  # rows reach only as far as the nodes
    assert pos[:, 0] == pytest.approx([0, 0.15625, 0.5, 0.84375])
    assert vel[:, 0] == pytest.approx([0, 11.25, 15.0, 11.25])  # (6 tau - 6 tau^2) / h
    assert pos[:, 1] == pytest.approx([0, 0.1 * 0.140625, 0.1 * 0.125, 0.1 * 0.046875])
    assert vel[:, 1] == pytest.approx([1.0, 0.1875, -0.25, -0.3125])  # 3 tau^2 - 4 tau + 1
    assert pos[:, 2] == pytest.approx([0, 0.2 * -0.046875, 0.2 * -0.125, 0.2 * -0.140625])
    assert vel[:, 2] == pytest.approx([0, 2 * -0.3125, 2 * -0.25, 2 * 0.1875])  # (3 tau^2 - 2 tau) v1
    assert np.all(pos[:, 3:] == 0.0) and np.all(vel[:, 3:] == 0.0)
    # fewer rows than the nodes reach, and rows stop before the first one faster than a limit
    assert wam_ik.hermite(nodes, rates, 3, 4, 0.1, fast)[0].shape == (3, 7)
    slow = fast.copy()
    slow[0] = 12.0
    pos, vel = wam_ik.hermite(nodes, rates, 10, 4, 0.1, slow)
    assert pos.shape == vel.shape == (2, 7) and vel[1, 0] == pytest.approx(11.25)
    # one node: nothing to interpolate
    pos, vel = wam_ik.hermite(nodes[:1], rates[:1], 10, 4, 0.1, fast)
    assert pos.shape == vel.shape == (0, 7)
    # a row exactly at a limit is kept (h = 0.5 s: the middle row's 1.5 / h is exactly 3)
    at = fast.copy()
    at[0] = 3.0
    pos, vel = wam_ik.hermite(nodes, rates, 10, 4, 0.5, at)
    assert pos.shape == (4, 7) and vel[2, 0] == 3.0
    at[0] = np.nextafter(3.0, 0)
    assert wam_ik.hermite(nodes, rates, 10, 4, 0.5, at)[0].shape == (2, 7)


def test_hermite_rows_of_three_nodes_pass_through_the_middle_one():
    nodes = np.zeros((3, 7))
    nodes[:, 0] = [0.0, 1.0, 3.0]
    rates = np.zeros((3, 7))
    rates[:, 0] = [0.0, 15.0, 0.0]
    pos, vel = wam_ik.hermite(nodes, rates, 8, 4, 0.1, np.full(7, 100.0))
    assert pos.shape == (8, 7) and pos[4, 0] == pytest.approx(1.0) and vel[4, 0] == pytest.approx(15.0)
    # tau = 1/2 of the second interval: (q0 + q1) / 2 + h (v0 - v1) / 8
    assert pos[6, 0] == pytest.approx(2.0 + 0.1 * 15.0 / 8)


# -- compiling ---------------------------------------------------------------------------------------------

_SIGNATURES_AFTER_A_PLAN = """
import json
import numpy as np
from rearrange.loader import load_scene
from rearrange.robots import Action, make_robot, wam_ik

wam_ik.compile_loops()
# the kernels called from Python (the others are compiled into these, so a cached caller leaves them empty)
names = ["frames_many", "pose_error", "random_nodes", "line_nodes", "hermite", "tool_pose"]
before = {name: len(getattr(wam_ik, name).signatures) for name in names}
scene = load_scene("herb-easy-1")
robot = make_robot(scene, 0.005)
start = robot.start_config(scene)
actions = [Action("random", {"qdot": [0.2, -0.2, 0.4, 0.4, 0.5, -0.5, 0.3], "duration": 1.0}, 200)]
actions += robot.push(None, start, 0, np.array([0.3, 0.15, 0.0]), np.array([0.3, 0.4]), None)
robot.controls(actions, start)
robot.ee_pose(start)
after = {name: len(getattr(wam_ik, name).signatures) for name in names}
print(json.dumps([before, after]))
"""


@pytest.mark.skipif(bool(os.environ.get("NUMBA_DISABLE_JIT")), reason="nothing is compiled with the JIT off")
def test_compiling_the_loops_compiles_them_for_the_arguments_the_arm_passes():
    # in a fresh process, so that no other test compiled a kernel first
    out = subprocess.run([sys.executable, "-c", _SIGNATURES_AFTER_A_PLAN], capture_output=True, text=True, check=True)
    before, after = json.loads(out.stdout.strip().splitlines()[-1])
    assert all(count >= 1 for count in before.values()) and after == before
