"""HERB's arm in parts, against answers worked out by hand: its spec and limits, forward kinematics of known
poses, the model it writes, its outline, the timing and targets of its primitives, and its control rows."""

from __future__ import annotations

import copy
import math
import re
import tomllib
from importlib import resources

import numpy as np
import pytest

from rearrange.loader import parse_scene
from rearrange.robots import Action, PrimitiveNoise, herb, make_robot
from rearrange.scene import Checker, SceneError
from rearrange.world import PhysicsOptions, World

DT = 0.005
BASE = (-0.4, -0.14, 0.0)  # herb-easy-1's arm base: j1 (the shoulder) at (-0.18, 0.0), 0.36 m above the table
# the WAM's limits and velocity limits (the reference table of the arm)
LOW = [-2.6, -2.0, -2.8, -0.9, -4.76, -1.6, -3.0]
HIGH = [2.6, 2.0, 2.8, 3.1, 1.24, 1.6, 3.0]
SPEED = [0.75, 0.75, 2.0, 2.0, 2.5, 2.5, 2.5]


def easy_doc(**robot_edits) -> dict:
    doc = tomllib.loads((resources.files("rearrange") / "scenes" / "herb-easy-1.toml").read_text())
    doc = copy.deepcopy(doc)
    doc["robot"].update(robot_edits)
    return doc


def easy(**robot_edits):
    scene = parse_scene(easy_doc(**robot_edits), source="herb-test.toml")
    return scene, make_robot(scene, DT)


def level_at(x, y, yaw):
    """Joints that put the EE level at (x, y, yaw) on herb-easy-1's plane, exact to 1e-9."""
    q = herb.level_joints((x, y, yaw), BASE, 0.74, 0.07, seed=easy_doc()["robot"]["joints"])
    assert q is not None
    return q


def reaching(j1: float) -> np.ndarray:
    """The straight arm laid horizontally at shoulder height (j2 = pi/2), turned by j1 about the base's z:
    the EE 0.91 m from the shoulder, level, heading j1."""
    return np.array([j1, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0])


def reach_xy(j1: float) -> tuple[float, float]:
    return -0.18 + 0.91 * math.cos(j1), 0.91 * math.sin(j1)


# -- spec, limits, sampled configurations and actions ----------------------------------------------------


def test_the_spec_summary_rounds_the_joints_to_four_places():
    spec = herb.HerbSpec(joints=(0.123456, -1.0, 0.5, 1.25, 0.0, -0.33333, 2.0), base=(-0.4, -0.14, 0.0))
    assert spec.summary() == "joints [0.1235, -1.0, 0.5, 1.25, 0.0, -0.3333, 2.0], base at [-0.4, -0.14, 0.0]"


def test_the_bounds_hooks_are_the_wam_joint_and_velocity_limits():
    _, robot = easy()
    low, high = robot.config_bounds()
    assert low.tolist() == LOW and high.tolist() == HIGH
    box, durations = robot.random_action_bounds()
    assert list(box) == ["qdot"] and box["qdot"][0].tolist() == [-v for v in SPEED]
    assert box["qdot"][1].tolist() == SPEED and durations == (0.5, 5.0)


def test_random_actions_and_sampled_joints_fill_their_bounds():
    _, robot = easy()
    rng = np.random.default_rng(5)
    n = 400
    actions = robot.random_actions(rng, n)
    qdot = np.array([a.params["qdot"] for a in actions])
    assert np.all(np.abs(qdot) <= SPEED)
    below = (qdot < 0).mean(axis=0)  # half of each joint's draws are negative: 4 standard deviations
    assert np.all(np.abs(below - 0.5) < 0.1)
    assert np.all(np.abs(qdot).max(axis=0) > 0.95 * np.array(SPEED))
    for a in actions:
        assert a.type == "random" and 100 <= a.steps <= 1000  # 0.5-5 s at 200 Hz
        assert a.params["duration"] == pytest.approx(a.steps * DT, abs=1e-12)
    q = robot.sample_config(rng, n)
    mid = (np.array(LOW) + np.array(HIGH)) / 2
    assert np.all((q >= LOW) & (q <= HIGH)) and np.all(np.abs((q < mid).mean(axis=0) - 0.5) < 0.1)


def test_herb_specs_read_every_key_and_take_joints_at_their_limits():
    check = Checker("t.toml")
    for joints in (LOW, HIGH):
        assert herb.Herb.parse_spec(check, {"type": "herb", "joints": joints}).joints == tuple(joints)
    spec = herb.Herb.parse_spec(check, {"type": "herb", "joints": LOW})
    assert (spec.base, spec.table_height, spec.plane_height) == ((0.0, 0.0, 0.0), 0.74, 0.07)
    doc = easy_doc(table_height=0.8)
    del doc["robot"]["base"]
    spec = parse_scene(doc).robot
    assert (spec.base, spec.table_height, spec.plane_height) == ((0.0, 0.0, 0.0), 0.8, 0.07)


@pytest.mark.parametrize(
    "edit, message",
    [
        ({"joints": [0.0] * 6}, "robot.joints: must be a list of 7 numbers [j1, ..., j7] (rad), got "),
        ({"joints": [0.0, 0.0, 0.0, 3.2, 0.0, 0.0, 0.0]}, "robot.joints[3]: j4 = 3.2 is outside its limits"),
        ({"joints": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -3.1]}, "robot.joints[6]: j7 = -3.1 is outside its limits"),
        ({"plane_height": 0.0}, "robot.plane_height: must be positive, got 0.0"),
        ({"plane_height": -0.01}, "robot.plane_height: must be positive, got -0.01"),
        ({"plane_height": 0.17}, "robot.joints: the end-effector is -100.0 mm off its plane (0.17 m above"),
    ],
)
def test_herb_spec_errors_name_the_joint_and_the_whole_problem(edit, message):
    with pytest.raises(SceneError) as err:
        parse_scene(easy_doc(**edit), source="herb-test.toml")
    assert str(err.value).startswith(f"herb-test.toml: {message}"), str(err.value)


def test_a_start_in_the_joint_margin_has_no_rows_and_just_inside_it_moves():
    # plans keep 1 mrad inside the limits; j1 turns the arm about the vertical, so the EE stays level
    scene, robot = easy()
    start = robot.start_config(scene)
    for j1, towards_inside in ((-2.6 + 5e-4, 0.3), (2.6 - 5e-4, -0.3), (-2.6 + 1.5e-3, 0.3), (2.6 - 1.5e-3, -0.3)):
        q = start.copy()
        q[0] = j1
        rows = robot.controls([Action("random", {"qdot": [towards_inside] + [0.0] * 6}, 100)], q)
        assert len(rows) == (0 if abs(abs(j1) - 2.6) < 1e-3 else 100), j1


# -- kinematics --------------------------------------------------------------------------------------


def test_fk_helpers_on_a_turned_base_and_a_lower_table():
    # all joints zero: the arm stands straight up, tool z up, so the heading is that of -tool x (= base -x)
    base, table = (0.3, -0.2, 0.5), 0.5
    c, s = math.cos(0.5), math.sin(0.5)
    shoulder = (0.3 + 0.22 * c - 0.14 * s, -0.2 + 0.22 * s + 0.14 * c)
    z0 = table + herb.SHOULDER_HEIGHT - 0.346
    x, y, z, yaw = herb.ee_pose(np.zeros(7), base, table)
    assert (x, y, z) == pytest.approx((*shoulder, z0 + 0.346 + 0.55 + 0.3 + 0.06))
    assert yaw == pytest.approx(0.5 - math.pi)
    height, tilt = herb.plane_errors(np.zeros(7), base, table, 0.07)
    assert height == pytest.approx(z0 + 1.256 - (table + 0.07)) and tilt == pytest.approx(math.pi)
    points = herb.arm_points(np.zeros(7), base, table)
    elbow = (shoulder[0] + 0.045 * c, shoulder[1] + 0.045 * s)  # j4 sits 0.045 m forward of the upper arm
    expected = [
        (0.3, -0.2, z0),
        (*shoulder, z0 + 0.346),
        (*elbow, z0 + 0.896),
        (*shoulder, z0 + 0.896),
        (*shoulder, z0 + 1.196),
        (*shoulder, z0 + 1.256),
    ]
    assert points == pytest.approx(np.array(expected))
    both = herb.arm_points(np.stack([np.zeros(7), reaching(0.0)]), base, table)
    assert both.shape == (2, 6, 3) and both[0] == pytest.approx(points)


def test_the_arms_own_ee_pose_and_traces_of_single_and_batched_configurations():
    scene, robot = easy(table_height=0.8)
    qs = np.stack([reaching(0.5), reaching(-0.3)])
    expected = [(*reach_xy(j1), 0.8 + herb.SHOULDER_HEIGHT, j1) for j1 in (0.5, -0.3)]
    assert robot.ee_pose(qs) == pytest.approx(np.array(expected))
    assert robot.ee_pose(qs[0]) == pytest.approx(np.array(expected[0]))
    full = np.concatenate([qs, [[0.3, 0.15, 0.0]] * 2], axis=1)  # whole configurations: joints, then the box
    assert robot.trace_point(full[0]) == pytest.approx(reach_xy(0.5))
    assert robot.trace_points(full) == pytest.approx(np.array([reach_xy(0.5), reach_xy(-0.3)]))
    assert robot.hold_control(full[0]).tolist() == qs[0].tolist() + [0.0] * 7


def test_the_outline_is_the_arm_from_above_and_the_paddle_across_the_ee():
    _, robot = easy()
    q = np.concatenate([reaching(0.5), [0.3, 0.15, 0.0]])
    outline = robot.outline(q)
    c, s = math.cos(0.5), math.sin(0.5)
    along = [(-0.18 + r * c, r * s) for r in (0.0, 0.55, 0.55, 0.85, 0.91)]  # shoulder, elbow, j5, wrist, EE
    assert outline.polygons == () and outline.joints is True
    (line,) = outline.polylines
    assert line == pytest.approx(np.array([(-0.4, -0.14)] + along))
    (bar,) = outline.bars
    x, y = along[-1]
    assert bar == pytest.approx(np.array([(x - 0.05 * s, y + 0.05 * c), (x + 0.05 * s, y - 0.05 * c)]))


def test_level_joints_find_a_level_pose_on_another_plane_repeatably_and_refuse_one_out_of_reach():
    q = herb.level_joints((0.25, -0.15, math.pi / 2), BASE, 0.74, 0.05)  # the default seed alone fails here
    assert q is not None and np.all((q >= LOW) & (q <= HIGH))
    assert herb.ee_pose(q, BASE, 0.74) == pytest.approx([0.25, -0.15, 0.79, math.pi / 2], abs=1e-6)
    again = herb.level_joints((0.3, 0.3, -math.pi / 2), BASE, 0.74, 0.07)  # found by a random restart
    assert again is not None and np.array_equal(again, herb.level_joints((0.3, 0.3, -math.pi / 2), BASE, 0.74, 0.07))
    assert herb.level_joints((1.5, 0.0, 0.0), BASE, 0.74, 0.07) is None  # 1.7 m from the shoulder


def test_level_poses_have_zero_tilt_where_rounding_puts_the_cosine_just_above_one():
    poses = [(0.2, -0.2, 0.5), (0.2, -0.1, 0.5), (0.25, -0.1, 2.0), (0.3, 0.0, 2.0), (0.3, 0.1, 0.5), (0.4, 0.2, 0.5)]
    for pose in poses:
        q = herb.level_joints(pose, BASE, 0.74, 0.07)
        assert q is not None, pose
        height, tilt = herb.plane_errors(q, BASE, 0.74, 0.07)
        assert abs(height) < 1e-6 and 0.0 <= tilt < 1e-6, pose


# -- the model ---------------------------------------------------------------------------------------


def test_the_model_has_the_wam_link_masses_the_paddle_and_a_table_under_the_bounds():
    doc = easy_doc()
    doc["world"]["bounds"] = {"x": [0.02, 0.9], "y": [-0.6, 0.5]}
    scene = parse_scene(doc)
    robot = make_robot(scene, DT)
    with World(scene, robot, PhysicsOptions(timestep=DT)) as world:
        model = world.model
        masses = [model.body(name).mass[0] for name in ["robot"] + [f"link{i}" for i in range(1, 8)]]
        assert masses == pytest.approx([9.971, 10.768, 3.875, 1.802, 2.4, 0.124, 0.418, 0.069 + 0.3])
        assert model.geom("paddle").size == pytest.approx([0.03, 0.05, 0.01])
        assert model.geom("table").size == pytest.approx([0.44, 0.55, 0.37])
        assert model.geom("table").pos == pytest.approx([0.46, -0.05, 0.37])


@pytest.mark.parametrize("yaw", [0.0, 0.5, -0.5, math.pi / 2, 2.5, -2.5, math.pi])
def test_the_models_body_frames_turn_the_base_by_its_yaw_and_each_link_by_its_roll(yaw):
    scene, robot = easy(base=[-0.4, -0.14, yaw])
    quats = {
        name: [float(v) for v in quat.split()]
        for name, quat in re.findall(r'<body name="(\w+)" pos="[^"]*" quat="([^"]*)"', robot.mjcf_body(scene))
    }
    h = math.sqrt(0.5)
    rolls = {"link1": (1.0, 0.0), "link2": (h, -h), "link3": (h, h), "link4": (h, -h), "link5": (h, h)}
    rolls |= {"link6": (h, -h), "link7": (h, h)}
    assert list(quats) == ["robot"] + list(rolls)

    def same_rotation(quat, expected):  # q and -q are the same rotation
        expected = np.array(expected)
        return quat == pytest.approx(expected, abs=1e-12) or quat == pytest.approx(-expected, abs=1e-12)

    assert same_rotation(quats["robot"], [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
    for name, (w, x) in rolls.items():
        assert same_rotation(quats[name], [w, x, 0.0, 0.0]), name


# -- primitives --------------------------------------------------------------------------------------


def test_transits_are_timed_by_the_slower_of_their_line_and_their_turn():
    _, robot = easy()
    q = level_at(0.25, -0.15, math.pi / 2)
    up = math.pi / 2
    # 0.1 m at 0.15 m/s and 0.2 s of ramps: 0.867 s, 174 steps
    assert robot.transit(None, q, np.array([0.35, -0.15, up]), None) == [
        Action("transit", {"target": [0.35, -0.15, up]}, 174)
    ]
    assert robot.steer(q, np.array([0.35, -0.15, up])) == [[Action("transit", {"target": [0.35, -0.15, up]}, 174)]]
    # a turn of 0.7 rad at 0.6 rad/s: 1.367 s, 274 steps
    (turn,) = robot.transit(None, q, np.array([0.25, -0.15, up + 0.7]), None)
    assert turn.steps == 274 and turn.params["target"] == pytest.approx([0.25, -0.15, up + 0.7])
    # a turn of 4 rad goes the short way, 2 pi - 4 rad: 4.005 s, 802 steps; the target heading is wrapped
    (back,) = robot.transit(None, q, np.array([0.25, -0.15, up + 4.0]), None)
    assert back.steps == 802 and back.params["target"] == pytest.approx([0.25, -0.15, up + 4.0 - 2 * math.pi])
    # 0.3 mm: 2 ms of cruise and 2 ms of ramp, one step; no distance at all: no action
    assert [a.steps for a in robot.transit(None, q, np.array([0.2503, -0.15, up]), None)] == [1]
    assert robot.transit(None, q, robot.ee_pose(q)[[0, 1, 3]], None) == []


def test_a_transit_to_joints_aims_at_their_ee_pose():
    _, robot = easy()
    q = level_at(0.25, -0.15, math.pi / 2)
    (action,) = robot.transit(None, q, reaching(0.5), None)
    assert action.params["target"] == pytest.approx([*reach_xy(0.5), 0.5])


def test_a_noisy_transit_jitters_its_target_independently_in_x_y_and_heading():
    _, robot = easy()
    q = level_at(0.25, -0.15, math.pi / 2)
    noise = PrimitiveNoise(target_position=0.02, target_yaw=0.1)
    rng = np.random.default_rng(7)
    n = 400
    targets = np.array(
        [robot.transit(rng, q, np.array([0.35, -0.1, 1.0]), noise)[0].params["target"] for _ in range(n)]
    )
    offsets = targets - [0.35, -0.1, 1.0]
    assert np.all(np.abs(offsets.mean(axis=0)) < 4 * np.array([0.02, 0.02, 0.1]) / math.sqrt(n))
    assert offsets.std(axis=0) == pytest.approx([0.02, 0.02, 0.1], rel=0.15)
    assert abs(np.corrcoef(offsets[:, 0], offsets[:, 1])[0, 1]) < 0.2


def test_a_push_starts_behind_the_box_beside_the_ray_when_turning_and_names_its_object():
    _, robot = easy()
    q = level_at(0.25, -0.15, math.pi / 2)
    box = np.array([0.3, 0.15, 0.0])
    # behind the 0.1 m box on the ray to (0.3, 0.4): its half-size 0.05, the 5 cm standoff, the paddle's 2 cm
    transit, push = robot.push(None, q, 0, box, np.array([0.3, 0.4]), None)
    assert transit.type == "transit" and transit.params["target"] == pytest.approx([0.3, 0.03, math.pi / 2])
    assert push.type == "push" and push.object == "box"
    assert push.params["start"] == pytest.approx([0.3, 0.03, math.pi / 2])
    assert push.params["distance"] == pytest.approx(0.3)  # 0.25 m to the target and the standoff
    # turning by 0.5: moved half the box's half-width plus the paddle's 5 cm half-width to the right of the ray
    _, turning = robot.push(None, q, 0, box, np.array([0.3, 0.4]), None, turn=0.5)
    assert turning.params["start"] == pytest.approx([0.3 + 0.025 + 0.05, 0.03, math.pi / 2])
    # a push of 0.15 m (0.1 m and the standoff): 1 s at 0.15 m/s and 0.2 s of ramps, 240 steps
    assert robot.push(None, q, 0, box, np.array([0.3, 0.25]), None)[1].steps == 240
    noisy = [
        robot.push(np.random.default_rng(i), q, 0, box, np.array([0.3, 0.4]), PrimitiveNoise())[1] for i in range(40)
    ]
    aims = np.array([p.params["target"] for p in noisy])
    assert aims.std(axis=0) == pytest.approx([0.1, 0.1], rel=0.4)  # the default target noise, 0.1 m


def test_a_push_moves_the_ee_along_its_heading():
    _, robot = easy()
    q = level_at(0.25, -0.15, 2.0)
    push = Action("push", {"start": [0.25, -0.15, 2.0], "distance": 0.1}, 174)
    rows = robot.controls([push], q)
    assert len(rows) == 174
    end = herb.ee_pose(rows[-1, :7], BASE, 0.74)
    assert end[[0, 1, 3]] == pytest.approx([0.25 + 0.1 * math.cos(2.0), -0.15 + 0.1 * math.sin(2.0), 2.0], abs=2e-3)


def test_an_unknown_action_type_is_refused():
    scene, robot = easy()
    with pytest.raises(ValueError, match=r"^unknown action type 'spin'$"):
        robot.plan(Action("spin", {}, 10), robot.start_config(scene))


def test_params_of_a_random_action_may_omit_its_duration_but_not_give_a_bad_one():
    _, robot = easy()
    qdot = [0.1] * 7
    assert robot.params_valid("random", {"qdot": qdot}) and robot.params_valid(
        "random", {"qdot": qdot, "duration": 1.0}
    )
    assert not robot.params_valid("random", {"qdot": qdot, "duration": math.inf})
    assert not robot.params_valid("random", {"qdot": qdot, "duration": "1"})
    assert robot.params_valid("transit", {"target": [0.0, 0.0, 0.0], "duration": math.nan})  # not a transit's


# -- control rows ------------------------------------------------------------------------------------


def test_a_random_action_with_a_duration_ramps_down_to_rest_at_its_end():
    scene, robot = easy()
    start = robot.start_config(scene)
    qdot = [0.2, -0.2, 0.4, 0.4, 0.5, -0.5, 0.3]
    ramped = robot.controls([Action("random", {"qdot": qdot, "duration": 1.0}, 200)], start)
    steady = robot.controls([Action("random", {"qdot": qdot}, 200)], start)
    assert len(ramped) == len(steady) == 200
    speed = np.linalg.norm(ramped[:, 7:], axis=1)
    # the last row targets 5 ms before the end, when the speed has ramped down to 5 / 200 of its cruise
    assert speed[-1] < 0.05 * speed[100]
    assert np.linalg.norm(steady[-1, 7:]) > 0.5 * np.linalg.norm(steady[100, 7:])


@pytest.mark.parametrize("steps", [1, 20, 21, 40, 41])
def test_an_action_of_any_length_has_a_row_per_step(steps):
    scene, robot = easy()
    action = Action("random", {"qdot": [0.1, 0.0, 0.2, 0.0, 0.2, 0.0, 0.1]}, steps)
    assert len(robot.controls([action], robot.start_config(scene))) == steps


def test_a_sequence_chains_each_actions_plan_from_where_the_last_one_ended_and_plans_lazily():
    scene, robot = easy()
    start = robot.start_config(scene)
    rng = np.random.default_rng(11)
    actions = [Action("random", {"qdot": list(rng.uniform(-0.3, 0.3, 7))}, 100) for _ in range(3)]
    expected, q = [], start
    for a in actions:
        pos, vel = robot.plan(a, q)
        assert len(pos) == 100
        expected.append(np.hstack([pos, vel]))
        q = pos[-1]
    expected = np.concatenate(expected)
    full = np.concatenate([start, [0.3, 0.15, 0.0]])  # a whole configuration: the box is ignored
    assert np.array_equal(robot.controls(actions, start), expected)
    assert np.array_equal(robot.controls(actions, full), expected)
    planned = []
    plan = robot.plan
    robot.plan = lambda action, q: planned.append(action) or plan(action, q)  # type: ignore[method-assign]
    lazy = robot.lazy_controls(actions, full)
    assert np.array_equal(lazy.segment(0, 100), expected[:100]) and planned == actions[:1]
    assert np.array_equal(lazy.segment(100, 101), expected[100:101]) and planned == actions[:2]
    assert np.array_equal(lazy.segment(150, 320), expected[150:]) and planned == actions


def test_nothing_follows_an_action_whose_plan_fails():
    scene, robot = easy()
    start = robot.start_config(scene)
    far = robot.transit(None, start, np.array([1.5, 0.0, 0.0]), None)  # out of reach: its plan stops part-way
    alone = robot.controls(far, start)
    after = [Action("random", {"qdot": [0.1] * 7}, 50)]
    assert 0 < len(alone) < far[0].steps
    assert np.array_equal(robot.controls(far + after, start), alone)
    assert np.array_equal(robot.lazy_controls(far + after, start).segment(0, far[0].steps + 50), alone)
