"""The holonomic pusher's parts against answers worked out by hand: its scene table and its errors, limits,
outline and model, its random actions, transits and pushes, and the control rows of each action."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rearrange.robots import Action, PrimitiveNoise, make_robot
from rearrange.scene import SceneError
from test_pusher import scene

# scene(): a disk pusher of radius 0.15 at (0.8, 1.5, 0) in 5 x 3 m, a 0.3 m box at (2, 1.5), goal (4, 1.5)


def square(**changes):
    return scene(shape="box", size=[0.4, 0.2], **changes)


def test_the_robot_table_and_each_of_its_mistakes_as_its_whole_error():
    spec = scene().robot
    assert spec.summary() == "cylinder [0.15] at [0.8, 1.5, 0.0], max speed 0.5 m/s"
    assert (spec.max_speed, spec.max_turn_rate) == (0.5, 1.0)
    fast = scene(max_speed=2, max_turn_rate=3)
    assert (fast.robot.max_speed, fast.robot.max_turn_rate) == (2.0, 3.0)
    assert scene(max_turn_rate=0.5).robot.max_speed == 0.5
    footprint = square(pose=[1.0, 1.5, 0.5]).robot.footprint()
    assert (footprint.shape, footprint.size, footprint.pose) == ("box", (0.4, 0.2), (1.0, 1.5, 0.5))
    for edit, error in (
        ({"shape": "sphere"}, "robot.shape: unknown shape 'sphere' (known: box, cylinder)"),
        ({"shape": 3}, "robot.shape: must be a string, got 3"),
        ({"max_speed": 0}, "robot.max_speed: must be positive, got 0"),
        ({"max_turn_rate": "fast"}, "robot.max_turn_rate: must be a number, got a string ('fast')"),
        ({"pose": [1.0, 1.5]}, "robot.pose: must be a list of 3 numbers [x, y, yaw], got a list of 2 ([1.0, 1.5])"),
        (
            {"wheelbase": 0.8},
            "robot.wheelbase: unknown key (known: type, shape, size, pose, max_speed, max_turn_rate)",
        ),
    ):
        with pytest.raises(SceneError) as caught:
            scene(**edit)
        assert str(caught.value) == f"pusher-test.toml: {error}"
    with pytest.raises(SceneError) as caught:
        scene(size=[0.3, 0.4])
    assert str(caught.value) == (
        "pusher-test.toml: robot.size: must be 1 positive number for a cylinder ([radius]), got a list of 2 ([0.3, 0.4])"
    )


def test_the_footprint_limits_the_bounds_check_and_the_joints_are_free():
    disk = make_robot(scene()).limits()
    assert disk.footprint == (0.15, 0.15) and disk.footprint_round is True
    assert np.all(disk.joint_low == -np.inf) and np.all(disk.joint_high == np.inf) and len(disk.joint_low) == 3
    box = make_robot(square()).limits()
    assert box.footprint == (0.2, 0.1) and box.footprint_round is False


def test_the_outline_is_the_footprint_and_a_tick_to_the_front():
    disk = make_robot(scene()).outline(np.array([1.0, 2.0, math.pi / 2]))
    (body,) = disk.polygons
    assert body.shape == (32, 2)
    assert body[0] == pytest.approx([1.15, 2.0]) and body[8] == pytest.approx([1.0, 2.15])  # 0 and 90 degrees
    np.testing.assert_allclose(np.hypot(body[:, 0] - 1.0, body[:, 1] - 2.0), 0.15)
    ((centre, front),) = disk.polylines
    assert centre == pytest.approx([1.0, 2.0]) and front == pytest.approx([1.0, 2.15])
    box = make_robot(square()).outline(np.array([1.0, 2.0, math.pi / 2]))
    (corners,) = box.polygons
    assert sorted(map(tuple, np.round(corners, 9))) == [(0.9, 1.8), (0.9, 2.2), (1.1, 1.8), (1.1, 2.2)]
    ((_, front),) = box.polylines
    assert front == pytest.approx([1.0, 2.2])  # half the length ahead


def test_the_model_holds_the_footprint_at_100_kg():
    body = make_robot(scene()).mjcf_body(scene())
    assert '<geom name="pusher" type="cylinder" size="0.15 0.1" mass="100.0"' in body
    assert '<body name="robot" pos="0 0 0.1">' in body
    box = make_robot(square()).mjcf_body(square())
    assert '<geom name="pusher" type="box" size="0.2 0.1 0.1" mass="100.0"' in box


def test_random_actions_fill_their_bounds_uniformly():
    robot = make_robot(scene(max_speed=0.4, max_turn_rate=2.0))
    bounds, durations = robot.random_action_bounds()
    assert bounds == {"vx": (-0.4, 0.4), "vy": (-0.4, 0.4), "omega": (-2.0, 2.0)} and durations == (0.5, 5.0)
    actions = robot.random_actions(np.random.default_rng(4), 2000)
    assert len(actions) == 2000 and {a.type for a in actions} == {"random"}
    for key, limit in (("vx", 0.4), ("vy", 0.4), ("omega", 2.0)):
        values = np.array([a.params[key] for a in actions])
        assert values.min() >= -limit and values.max() <= limit
        # uniform: a quarter of the values in each quarter of the range (binomial, 5 sigma = 0.048)
        share = np.mean(values > limit / 2)
        assert abs(share - 0.25) < 0.05 and abs(np.mean(values < 0) - 0.5) < 0.06
    steps = np.array([a.steps for a in actions])
    assert steps.min() >= 50 and steps.max() <= 500 and abs(np.mean(steps < 275) - 0.5) < 0.06
    assert robot.random_actions(np.random.default_rng(0), 0) == []


def test_a_transit_is_timed_by_the_slower_of_its_line_and_its_turn():
    robot = make_robot(scene())
    start = np.array([0.8, 1.5, 0.0])
    # 0.85 m at 0.5 m/s: 1.7 s, 170 steps; the heading wrapped from 3 pi / 2 to -pi / 2
    (move,) = robot.transit(None, start, np.array([1.65, 1.5, 1.5 * math.pi]), None)
    assert (move.type, move.steps) == ("transit", 170)
    assert move.params["target"] == pytest.approx([1.65, 1.5, -math.pi / 2])
    # a turn of 3 rad at 1 rad/s outlasts 0.1 m at 0.5 m/s: 3 s
    (turn,) = robot.transit(None, start, np.array([0.9, 1.5, 3.0]), None)
    assert turn.steps == 300
    assert robot.transit(None, start, start.copy(), None) == []
    assert robot.steer(start, np.array([1.65, 1.5, 0.0])) == [
        robot.transit(None, start, np.array([1.65, 1.5, 0.0]), None)
    ]
    # a noisy transit: the target jittered by N(0, 0.1 m) in position and N(0, 0.15 rad) in heading
    rng = np.random.default_rng(9)
    targets = np.array(
        [robot.transit(rng, start, np.array([2.0, 1.0, 0.5]), PrimitiveNoise())[0].params["target"] for _ in range(800)]
    )
    assert targets.mean(axis=0) == pytest.approx([2.0, 1.0, 0.5], abs=0.02)
    assert targets.std(axis=0) == pytest.approx([0.1, 0.1, 0.15], rel=0.1)


def test_a_push_starts_behind_the_object_on_the_ray_and_drives_through():
    robot = make_robot(scene())
    start = np.array([0.8, 1.5, 0.0])
    # the box's back face at 1.85, 5 cm of standoff, the disk's radius 0.15: behind at x = 1.65; then 2 m to
    # the target and the 5 cm standoff at 0.5 m/s, 410 steps
    transit, push = robot.push(None, start, 0, np.array([2.0, 1.5, 0.0]), np.array([4.0, 1.5]), None)
    assert transit.type == "transit" and transit.params["target"] == pytest.approx([1.65, 1.5, 0.0])
    assert (push.type, push.object, push.steps) == ("push", "box", 410)
    assert push.params["start"] == pytest.approx([1.65, 1.5, 0.0]) and push.params["distance"] == pytest.approx(2.05)
    # a 0.4 x 0.2 box pusher reaches 0.2 ahead, and a turning push (turn 0.5) moves it 0.5 * 0.15 + 0.1
    # to the right of the ray
    box_robot = make_robot(square())
    _, push = box_robot.push(None, start, 0, np.array([2.0, 1.5, 0.0]), np.array([4.0, 1.5]), None, turn=0.5)
    assert push.params["start"] == pytest.approx([1.6, 1.325, 0.0])
    assert robot.push(None, start, 0, np.array([4.0, 1.5, 0.0]), np.array([4.0, 1.5]), None) == []


def test_which_parameters_each_action_needs():
    robot = make_robot(scene())
    assert robot.params_valid("random", {"vx": 0.1, "vy": 0.0, "omega": -1})
    assert not robot.params_valid("random", {"vx": 0.1, "vy": 0.0})
    assert robot.params_valid("transit", {"target": [1, 2, 3]})
    assert not robot.params_valid("transit", {"target": [1, 2]})
    assert robot.params_valid("push", {"start": [1, 2, 3], "distance": 0.5})
    assert not robot.params_valid("push", {"start": [1, 2, 3]})
    assert not robot.params_valid("fly", {})


def test_a_random_action_is_capped_at_the_speed_and_turn_limits():
    robot = make_robot(scene())
    start = np.array([1.0, 1.0, 0.25])
    # (0.6, 0.8) is 1 m/s: scaled to 0.5 m/s, (0.3, 0.4); a turn rate of 2 rad/s capped at 1
    rows = robot.controls([Action("random", {"vx": 0.6, "vy": 0.8, "omega": 2.0}, 10)], start)
    t = 0.01 * np.arange(1, 11)
    np.testing.assert_allclose(rows[:, 0], 1.0 + 0.3 * t)
    np.testing.assert_allclose(rows[:, 1], 1.0 + 0.4 * t)
    np.testing.assert_allclose(rows[:, 2], 0.25 + t)
    np.testing.assert_allclose(rows[:, 3:], np.tile([0.3, 0.4, 1.0], (10, 1)))
    slow = robot.controls([Action("random", {"vx": 0.1, "vy": -0.2, "omega": -3.0}, 4)], start)
    np.testing.assert_allclose(slow[:, 3:], np.tile([0.1, -0.2, -1.0], (4, 1)))
    np.testing.assert_allclose(slow[-1, :3], [1.004, 0.992, 0.21])


def test_a_transit_moves_at_a_constant_rate_then_stands_at_its_target():
    robot = make_robot(scene())
    start = np.array([1.0, 1.0, 3.0])
    # to (1.1, 1.0, -3.0): 0.1 m, and a turn of 2 pi - 6 = 0.2832 rad the short way (through pi), 0.2832 s
    # at 1 rad/s against 0.2 s for the line; 29 steps, the last standing
    turn = 2 * math.pi - 6.0
    rows = robot.controls([Action("transit", {"target": [1.1, 1.0, -3.0]}, 29)], start)
    rate = np.array([0.1, 0.0, turn]) / turn
    np.testing.assert_allclose(rows[:5, 3:], np.tile(rate, (5, 1)))
    np.testing.assert_allclose(rows[9, :3], start + 0.1 * rate)
    np.testing.assert_allclose(rows[-1, :3], [1.1, 1.0, 3.0 + turn])  # the yaw continuous through pi
    np.testing.assert_allclose(rows[-1, 3:], 0.0)
    np.testing.assert_allclose(rows[27, 3:], rate)  # 0.28 s, still turning


def test_a_push_drives_straight_along_its_heading_from_its_start():
    robot = make_robot(scene())
    # the planned pose's yaw is 2 pi (unwrapped): the push's start heading 0 is taken as 2 pi
    rows = robot.controls(
        [Action("push", {"start": [1.0, 1.0, 0.0], "distance": 0.1}, 25)], np.array([1.0, 1.0, 2 * math.pi])
    )
    t = np.minimum(0.01 * np.arange(1, 26), 0.2)  # 0.1 m at 0.5 m/s
    np.testing.assert_allclose(rows[:, 0], 1.0 + 0.5 * t, atol=1e-12)
    np.testing.assert_allclose(rows[:, 1], 1.0, atol=1e-12)
    np.testing.assert_allclose(rows[:, 2], 2 * math.pi)
    np.testing.assert_allclose(rows[:20, 3:], np.tile([0.5, 0.0, 0.0], (20, 1)), atol=1e-12)
    np.testing.assert_allclose(rows[20:, 3:], 0.0)
    with pytest.raises(ValueError, match=r"^unknown action type 'fly'$"):
        robot.controls([Action("fly", {}, 3)], np.zeros(3))


def test_a_transit_is_timed_by_its_whole_line_and_the_turn_rate_it_is_given():
    robot = make_robot(scene())
    start = np.array([0.8, 1.5, 0.0])
    # straight across: 0.5 m at 0.5 m/s, 1 s
    (across,) = robot.transit(None, start, np.array([0.8, 2.0, 0.0]), None)
    assert across.steps == 100
    # a turn of 3 rad at 2 rad/s: 1.5 s, outlasting 0.1 m at 0.5 m/s
    (turn,) = make_robot(scene(max_turn_rate=2.0)).transit(None, start, np.array([0.9, 1.5, 3.0]), None)
    assert turn.steps == 150
    # a target of whole numbers: the heading 4 rad wrapped to 4 - 2 pi, kept as a fraction
    (whole,) = robot.transit(None, start, [2, 1, 4], None)
    assert whole.params["target"] == pytest.approx([2.0, 1.0, 4.0 - 2 * math.pi])


def test_a_noisy_transit_jitters_its_x_and_y_independently():
    robot = make_robot(scene())
    rng = np.random.default_rng(3)
    start = np.array([0.8, 1.5, 0.0])
    targets = np.array([robot.transit(rng, start, [2, 1, 0], PrimitiveNoise())[0].params["target"] for _ in range(800)])
    # independent draws: a correlation near 0 (its standard deviation is 1 / sqrt(800) = 0.035)
    assert abs(np.corrcoef(targets[:, 0], targets[:, 1])[0, 1]) < 0.15


def test_a_random_action_lasts_at_least_one_step():
    # at 1 s a step, durations of 0.5 to 5 s round to 1 to 5 steps (0.5 s to none, raised to one); below
    # 1.5 s, 1 step: 1 / 4.5 of them
    actions = make_robot(scene(), timestep=1.0).random_actions(np.random.default_rng(5), 900)
    steps = np.array([a.steps for a in actions])
    assert set(steps) == {1, 2, 3, 4, 5}
    assert abs(np.mean(steps == 1) - 1 / 4.5) < 0.07


def test_sampled_poses_fill_the_bounds_and_the_circle():
    poses = make_robot(scene()).sample_config(np.random.default_rng(2), 500)
    assert poses.shape == (500, 3)
    for column, (low, high) in enumerate(((0.0, 5.0), (0.0, 3.0), (-math.pi, math.pi))):
        assert poses[:, column].min() >= low and poses[:, column].max() <= high
        assert abs(np.mean(poses[:, column] < (low + high) / 2) - 0.5) < 0.1


def test_a_turned_box_is_limited_by_its_own_half_extents_and_the_joints_by_three_bounds():
    limits = make_robot(square(pose=[1.0, 1.5, math.pi / 2])).limits()
    assert limits.footprint == (0.2, 0.1)  # half the length along x, half the width along y, as at yaw 0
    assert len(limits.joint_high) == 3 and np.all(limits.joint_high == np.inf)


def test_the_outline_tick_points_along_the_heading_of_a_whole_configuration():
    # a whole configuration (the robot's pose, then an object's): the pose is its first three numbers
    disk = make_robot(scene()).outline(np.array([1.0, 2.0, 0.0, 3.0, 1.0, 0.5]))
    ((centre, front),) = disk.polylines
    assert centre == pytest.approx([1.0, 2.0]) and front == pytest.approx([1.15, 2.0])
    box = make_robot(square()).outline(np.array([1.0, 2.0, math.pi / 3]))
    ((_, front),) = box.polylines
    assert front == pytest.approx([1.1, 2.0 + 0.1 * math.sqrt(3)])


def test_a_turning_push_of_a_disk_moves_it_only_the_objects_share_aside():
    robot = make_robot(scene())
    start = np.array([0.8, 1.5, 0.0])
    # a point contact: 0.5 * 0.15 to the right of the ray, nothing for a front's width
    _, push = robot.push(None, start, 0, np.array([2.0, 1.5, 0.0]), np.array([4.0, 1.5]), None, turn=0.5)
    assert push.params["start"] == pytest.approx([1.65, 1.425, 0.0])


def test_a_noisy_push_aims_at_a_jittered_target():
    robot = make_robot(scene())
    rng = np.random.default_rng(6)
    start = np.array([0.8, 1.5, 0.0])
    headings = np.array(
        [
            robot.push(rng, start, 0, np.array([2.0, 1.5, 0.0]), np.array([4.0, 1.5]), PrimitiveNoise())[1].params[
                "start"
            ][2]
            for _ in range(400)
        ]
    )
    # the target 2 m ahead moved sideways by N(0, 0.1 m): headings of spread about atan(0.1 / 2) = 0.05
    assert abs(headings.mean()) < 0.01 and headings.std() == pytest.approx(0.05, rel=0.15)


def test_a_random_action_far_beyond_the_speed_limit_is_scaled_down_to_it():
    robot = make_robot(scene())
    start = np.array([1.0, 1.0, 0.0])
    # (1.2, 1.6) is 2 m/s: a quarter of it, (0.3, 0.4); whole numbers (3, 4), 5 m/s: a tenth
    for vx, vy in ((1.2, 1.6), (3, 4)):
        rows = robot.controls([Action("random", {"vx": vx, "vy": vy, "omega": 0}, 2)], start)
        np.testing.assert_allclose(rows[:, 3:], np.tile([0.3, 0.4, 0.0], (2, 1)))
        np.testing.assert_allclose(rows[-1, :3], [1.006, 1.008, 0.0])


def test_a_transit_from_off_the_diagonal_and_one_already_there():
    robot = make_robot(scene())
    start = np.array([1.0, 2.0, 0.0])
    # to (1.3, 2.4): 0.5 m at 0.5 m/s, 1 s, so the rate is the difference per second
    rows = robot.controls([Action("transit", {"target": [1.3, 2.4, 0.0]}, 100)], start)
    np.testing.assert_allclose(rows[0, 3:], [0.3, 0.4, 0.0])
    np.testing.assert_allclose(rows[-1, :3], [1.3, 2.4, 0.0])
    # a transit to where the pusher already is stands still
    still = robot.controls([Action("transit", {"target": [1.0, 2.0, 0.0]}, 3)], start)
    np.testing.assert_array_equal(still, np.tile([1.0, 2.0, 0.0, 0.0, 0.0, 0.0], (3, 1)))


def test_a_transit_read_in_pieces_is_the_same_rows():
    robot = make_robot(scene())
    start = np.array([1.0, 2.0, 0.0])
    lazy = robot.lazy_controls([Action("transit", {"target": [1.3, 2.4, 0.0]}, 10)], start)
    lazy.segment(0, 4)
    rest = lazy.segment(4, 10)
    t = 0.01 * np.arange(5, 11)  # the ends of steps 4 to 9
    np.testing.assert_allclose(rest[:, 0], 1.0 + 0.3 * t)
    np.testing.assert_allclose(rest[:, 1], 2.0 + 0.4 * t)


def test_a_push_starts_at_its_heading_nearest_the_planned_yaw():
    robot = make_robot(scene())
    # the planned yaw -2 pi + 0.3 (unwrapped), the push's heading 0.5: taken as -2 pi + 0.5, 0.2 further on
    pose = np.array([1.0, 1.0, -2 * math.pi + 0.3])
    rows = robot.controls([Action("push", {"start": [1.0, 1.0, 0.5], "distance": 0.1}, 5)], pose)
    np.testing.assert_allclose(rows[:, 2], -2 * math.pi + 0.5)
    np.testing.assert_allclose(rows[0, 3:], [0.5 * math.cos(0.5), 0.5 * math.sin(0.5), 0.0])
    np.testing.assert_allclose(rows[-1, :2], [1.0 + 0.025 * math.cos(0.5), 1.0 + 0.025 * math.sin(0.5)])
    # whole numbers throughout: the planned yaw 2 pi, the heading 0 taken as 2 pi, not truncated to 6
    rows = robot.controls([Action("push", {"start": [1, 1, 0], "distance": 0.1}, 5)], np.array([1.0, 1.0, 2 * math.pi]))
    np.testing.assert_allclose(rows[:, 2], 2 * math.pi)


def test_each_action_of_a_sequence_starts_where_the_last_one_ends():
    robot = make_robot(scene())
    actions = [
        Action("random", {"vx": 0.1, "vy": 0.0, "omega": 0.0}, 10),  # 1 cm along x
        Action("transit", {"target": [1.31, 2.4, 0.0]}, 100),  # 0.5 m from (1.01, 2.0), 1 s
        Action("push", {"start": [1.31, 2.4, 0.0], "distance": 0.1}, 5),  # 2.5 cm along x
        Action("random", {"vx": 0.0, "vy": 0.1, "omega": 0.0}, 2),
    ]
    rows = robot.controls(actions, np.array([1.0, 2.0, 0.0]))
    assert rows.shape == (117, 6)
    np.testing.assert_allclose(rows[9, :3], [1.01, 2.0, 0.0])
    np.testing.assert_allclose(rows[10], [1.013, 2.004, 0.0, 0.3, 0.4, 0.0])
    np.testing.assert_allclose(rows[114, :3], [1.335, 2.4, 0.0])
    np.testing.assert_allclose(rows[116], [1.335, 2.402, 0.0, 0.0, 0.1, 0.0])
