"""HERB's arm: kinematics, the MJCF model, in-plane controls, primitives, validity and a planned path."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from importlib import resources

import mujoco
import numpy as np
import pytest

from rearrange.loader import load_scene, parse_scene
from rearrange.path import replay
from rearrange.pipeline import solve
from rearrange.planner import planner_options
from rearrange.robots import Action, herb, make_robot, wam_kinematics
from rearrange.scene import SceneError
from rearrange.world import PhysicsOptions, World

DT = 0.005
PHYSICS = PhysicsOptions(timestep=DT)


def easy_doc() -> dict:
    text = (resources.files("rearrange") / "scenes" / "herb-easy-1.toml").read_text()
    return tomllib.loads(text)


def scene_from(doc: dict, **robot_edits):
    doc = copy.deepcopy(doc)
    doc["robot"].update(robot_edits)
    return parse_scene(doc, source="herb-test.toml")


def rollout(scene, candidates):
    """Roll the action sequences out from the scene's start; returns (start, controls, Rollouts)."""
    robot = make_robot(scene, DT)
    with World(scene, robot, PHYSICS) as world:
        start = world.start_config()
        controls = [robot.controls(c, start[:7]) for c in candidates]
        return start, controls, world.simulate(start[None], controls)


# -- kinematics --------------------------------------------------------------------------------------


def test_fk_of_the_zero_configuration_sums_the_joint_table():
    # all joints zero: the arm points straight up; the elbow offsets (+0.045, -0.045) cancel
    origins, axes, tool, R = herb.forward_kinematics(np.zeros(7), base=(0.0, 0.0, 0.0), table_height=0.74)
    base_z = 0.74 + herb.SHOULDER_HEIGHT - 0.346
    assert base_z == pytest.approx(0.754)
    assert tool == pytest.approx([0.22, 0.14, base_z + 0.346 + 0.55 + 0.3 + 0.06])
    assert origins[3] == pytest.approx([0.22 + 0.045, 0.14, base_z + 0.346 + 0.55])  # elbow (j4)
    assert origins[5] == pytest.approx([0.22, 0.14, base_z + 0.346 + 0.55 + 0.3])  # wrist (j6)
    assert pytest.approx(np.eye(3)) == R
    assert axes[1] == pytest.approx([0.0, 1.0, 0.0])  # j2 turns about the base's +y


def test_fk_with_the_shoulder_pitched_forward_and_a_turned_base():
    # j2 = +pi/2 lays the straight arm along the base's +x at shoulder height, tool z forward, tool x down:
    # exactly the level EE, 0.91 m in front of the shoulder. The base at (1, 2) turned by +90 degrees.
    q = np.array([0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.0, 0.0])
    base = (1.0, 2.0, math.pi / 2)
    x, y, z, yaw = herb.ee_pose(q, base, 0.74)
    assert (x, y, z) == pytest.approx((1.0 - 0.14, 2.0 + 0.22 + 0.91, 0.74 + herb.SHOULDER_HEIGHT))
    assert yaw == pytest.approx(math.pi / 2)
    origins, _, _, R = herb.forward_kinematics(q, base, 0.74)
    assert origins[3] == pytest.approx([1.0 - 0.14, 2.0 + 0.22 + 0.55, 0.74 + herb.SHOULDER_HEIGHT - 0.045])
    assert R[:, 0] == pytest.approx([0.0, 0.0, -1.0])
    height, tilt = herb.plane_errors(q, base, 0.74, plane_height=herb.SHOULDER_HEIGHT)
    assert abs(height) < 1e-12 and tilt < 1e-6


def test_jacobian_matches_finite_differences_of_the_kinematics():
    rng = np.random.default_rng(3)
    base = (-0.4, -0.14, 0.3)
    kin = wam_kinematics.arm_kinematics(base, 0.74, 0.07)
    for q in rng.uniform(herb.JOINT_LIMITS[:, 0], herb.JOINT_LIMITS[:, 1], (5, 7)):
        _, _, tool, R = herb.forward_kinematics(q, base, 0.74)
        p, R2, J = kin.jacobian(q)
        assert p == pytest.approx(tool, abs=1e-12) and pytest.approx(R, abs=1e-12) == R2
        eps = 1e-7
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = eps
            p1, R1, _ = kin.jacobian(q + dq)
            assert (p1 - p) / eps == pytest.approx(J[:3, i], abs=1e-5)
            E = R1 @ R.T  # the small rotation from R to R1, as a rotation vector
            assert 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]]) / eps == pytest.approx(
                J[3:, i], abs=1e-5
            )


def test_mjcf_model_matches_the_kinematics():
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, DT)
    with World(scene, robot, PHYSICS) as world:
        model = world.model
        assert (world.nq, world.nu, model.opt.timestep) == (10, 14, DT)
        data = mujoco.MjData(model)
        for q in np.random.default_rng(0).uniform(herb.JOINT_LIMITS[:, 0], herb.JOINT_LIMITS[:, 1], (5, 7)):
            data.qpos[:7] = q
            mujoco.mj_forward(model, data)
            origins, axes, tool, R = herb.forward_kinematics(q, robot.base, robot.table_height)
            for i in range(7):
                assert data.body(f"link{i + 1}").xpos == pytest.approx(origins[i], abs=1e-12)
                assert data.body(f"link{i + 1}").xmat.reshape(3, 3)[:, 2] == pytest.approx(axes[i], abs=1e-12)
            paddle = data.geom("paddle")
            assert paddle.xpos == pytest.approx(tool + herb.PADDLE_HALF[2] * R[:, 2], abs=1e-12)
        assert model.body("link1").mass[0] == pytest.approx(herb.LINK_MASSES[1])
        # the table collides with the arm (contype 2) but not with objects (contype / conaffinity 1)
        table, box, paddle = model.geom("table"), model.geom("object_0"), model.geom("paddle")
        assert not (table.contype & box.conaffinity or box.contype & table.conaffinity)
        assert paddle.contype & table.conaffinity
        assert paddle.contype & box.conaffinity or box.contype & paddle.conaffinity


def test_level_joints_solves_the_start_pose_of_the_bundled_scene():
    scene = load_scene("herb-easy-1")
    spec = scene.robot
    q = herb.level_joints((0.25, -0.15, math.pi / 2), spec.base, spec.table_height, spec.plane_height, seed=spec.joints)
    assert q is not None
    x, y, z, yaw = herb.ee_pose(q, spec.base, spec.table_height)
    assert (x, y, z, yaw) == pytest.approx((0.25, -0.15, 0.74 + 0.07, math.pi / 2))
    assert np.abs(q - np.array(spec.joints)).max() < 1e-3  # the scene's joints are these, rounded


# -- controls ----------------------------------------------------------------------------------------


def test_random_actions_keep_the_ee_in_its_plane_in_the_simulation():
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, DT)
    rng = np.random.default_rng(1)
    candidates = [robot.random_actions(rng, 1) for _ in range(16)]
    start, controls, out = rollout(scene, candidates)
    assert sum(len(c) for c in controls) > 2000  # joint limits end many (the plans stop just inside them)
    worst = []
    for c, qpos, steps in zip(controls, out.qpos, out.valid_steps):
        assert np.all(np.abs(c[:, 7:]) <= herb.VELOCITY_LIMITS + 1e-12)  # commanded joint velocities
        commanded, _ = herb.plane_errors(c[:, :7], robot.base, robot.table_height, robot.plane_height)
        assert np.abs(commanded).max() < 2e-4  # the plan itself is on the plane to a fraction of a mm
        if steps:
            height, tilt = herb.plane_errors(qpos[:steps, :7], robot.base, robot.table_height, robot.plane_height)
            worst.append(np.abs(height).max())
            assert tilt.max() < 0.01
            # tracking: row j + 1 targets the pose at the end of step j
            assert np.abs(qpos[: steps - 1, :7] - c[1:steps, :7]).max() < 0.02
    assert len(worst) >= 8
    assert max(worst) < 4e-3  # simulated EE within a few mm of its plane (typically < 1 mm)


def test_controls_regenerate_exactly_from_json_params_and_truncate_as_prefixes():
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, DT)
    start = robot.start_config(scene)
    rng = np.random.default_rng(2)
    box = np.array(scene.objects[0].pose)
    sequences = [
        robot.random_actions(rng, 1),
        robot.transit(rng, start, robot.sample_config(rng, 1)[0], None),
        robot.push(rng, start, 0, box, np.array(scene.goal.center), planner_options().noise),
    ]
    for actions in sequences:
        controls = robot.controls(actions, start)
        assert len(controls) > 0
        for a in actions:
            assert robot.params_valid(a.type, json.loads(json.dumps(a.params)))
        loaded = [Action(a.type, json.loads(json.dumps(a.params)), a.steps, a.object) for a in actions]
        assert np.array_equal(robot.controls(loaded, start), controls)
        cut = len(controls) // 2 + 3
        shortened = [a.truncated(min(a.steps, cut)) for a in actions][:1]
        assert np.array_equal(robot.controls(shortened, start), controls[: len(robot.controls(shortened, start))])
    assert not robot.params_valid("random", {"qdot": [0.1] * 6})
    assert not robot.params_valid("push", {"start": [0.0, 0.0, 0.0], "distance": math.nan})
    assert not robot.params_valid("transit", {"target": [0.0, "0", 0.0]})


def test_a_plan_stops_where_it_would_leave_the_joint_or_velocity_limits_and_fails_at_once_at_a_limit():
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, DT)
    start = robot.start_config(scene)
    # a transit far out of reach: the EE moves along the line as far as the arm can, then the plan stops
    far = robot.transit(None, start, np.array([1.5, 0.0, 0.0]), None)
    controls = robot.controls(far, start)
    assert 0 < len(controls) < far[0].steps
    assert np.all(np.abs(controls[:, 7:]) <= herb.VELOCITY_LIMITS)
    assert np.all((controls[:, :7] >= herb.JOINT_LIMITS[:, 0]) & (controls[:, :7] <= herb.JOINT_LIMITS[:, 1]))
    x_end = herb.ee_pose(controls[-1, :7], robot.base, robot.table_height)[0]
    assert x_end > 0.6  # it got well on its way
    # a start on a joint limit: no step at all
    at_limit = start.copy()
    at_limit[5] = herb.JOINT_LIMITS[5, 0]
    assert len(robot.controls([Action("random", {"qdot": [0.0] * 7}, 100)], at_limit)) == 0


def test_lazy_arm_controls_roll_out_as_the_whole_controls_do():
    # The planner hands the world lazy controls: each action is planned when the roll-out reaches it, and a
    # plan that fails part-way ends the candidate where the whole controls would end.
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, DT)
    rng = np.random.default_rng(4)
    with World(scene, robot, PHYSICS) as world:
        start = world.start_config()
        q, box = start[:7], start[7:10]
        far = robot.transit(None, q, np.array([1.5, 0.0, 0.0]), None)  # its plan stops part-way
        sequences = [
            robot.random_actions(rng, 1),
            robot.random_actions(rng, 1),
            robot.push(rng, q, 0, box, np.array(scene.goal.center), planner_options().noise),
            far + robot.push(rng, q, 0, box, np.array(scene.goal.center), None),
        ]
        whole = [robot.controls(c, q) for c in sequences]
        assert len(whole[3]) < far[0].steps  # the push after the failed transit adds no rows
        for rows, actions in zip(whole, sequences):
            lazy = robot.lazy_controls(actions, q)
            cuts = [0, 7, 30, 31, 250, lazy.steps]
            parts = [lazy.segment(a, b) for a, b in zip(cuts, cuts[1:])]
            assert np.array_equal(np.concatenate(parts), rows)
        eager = world.simulate(start[None], whole)
        out = world.simulate(start[None], [robot.lazy_controls(c, q) for c in sequences])
    assert out.valid_steps.tolist() == eager.valid_steps.tolist() and out.reason.tolist() == eager.reason.tolist()
    assert out.valid_steps[3] <= len(whole[3])
    assert np.array_equal(out.end, eager.end) and all(np.array_equal(a, b) for a, b in zip(out.qpos, eager.qpos))


# -- primitives and validity in the physics ----------------------------------------------------------


def test_push_primitive_moves_the_box_along_the_table():
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, DT)
    start = robot.start_config(scene)
    actions = robot.push(None, start, 0, np.array(scene.objects[0].pose), np.array([0.3, 0.4]), None)
    assert [a.type for a in actions] == ["transit", "push"]
    _, (controls,), out = rollout(scene, [actions])
    assert out.ok[0] and out.valid_steps[0] == len(controls) == sum(a.steps for a in actions)
    box = out.end[0][7:10]
    assert box[1] - 0.15 > 0.2  # pushed 0.25 m (+ standoff) along +y
    assert abs(box[0] - 0.3) < 0.03
    assert math.dist(box[:2], scene.goal.center) < scene.goal.radius
    ee = herb.ee_pose(out.qpos[0][:, :7], robot.base, robot.table_height)
    assert np.abs(ee[:, 2] - robot.kin.plane_z).max() < 3e-3  # on the plane while pushing


def test_pushed_boxes_stop_with_the_arm():
    # quasistatic objects: after a (noisy) push ends, the box slides at most a few mm while the arm is held
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, DT)
    start = robot.start_config(scene)
    rng = np.random.default_rng(3)
    box = np.array(scene.objects[0].pose)
    pushes = [
        robot.push(rng, start, 0, box, np.array(scene.goal.center) + rng.normal(0.0, 0.1, 2), planner_options().noise)
        for _ in range(12)
    ]
    _, controls, out = rollout(scene, pushes)
    slides = []
    for c, qpos, steps, ok in zip(controls, out.qpos, out.valid_steps, out.ok):
        if ok and np.hypot(*(qpos[steps - 1, 7:9] - box[:2])) > 0.05:  # this push moved the box
            slides.append(np.hypot(*(qpos[-1, 7:9] - qpos[steps - 1, 7:9])))
    assert len(slides) >= 6
    assert max(slides) < 5e-3


def test_pushing_the_box_off_the_table_truncates_the_candidate():
    doc = easy_doc()
    doc["world"]["bounds"]["y"] = [-0.6, 0.4]  # a narrower table: its edge 0.1 m beyond the box
    doc["objects"][0]["pose"] = [0.3, 0.25, 0.0]
    doc["goal"]["center"] = [0.3, 0.2]
    scene = parse_scene(doc, source="herb-test.toml")
    robot = make_robot(scene, DT)
    start = robot.start_config(scene)
    actions = robot.push(None, start, 0, np.array([0.3, 0.25, 0.0]), np.array([0.3, 0.55]), None)
    _, (controls,), out = rollout(scene, [actions])
    assert len(controls) == sum(a.steps for a in actions)  # the arm can make the whole push
    assert 0 < out.valid_steps[0] < len(controls)
    assert World.reason_names[out.reason[0]] == "bounds"
    assert out.ok[0] and out.end[0][8] + 0.05 <= 0.4  # the kept part ends with the box still on the table


def test_the_hand_leaving_its_plane_is_invalid():
    # the shoulder lifts (j2 back by 0.15 rad in 1 s): nothing is touched, but the EE rises off its plane
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, DT)
    with World(scene, robot, PHYSICS) as world:
        start = world.start_config()
        n = 200
        pos = np.repeat(start[None, :7], n, axis=0)
        pos[:, 1] -= np.linspace(0.0, 0.15, n)
        vel = np.zeros((n, 7))
        vel[:, 1] = -0.15 / (n * DT)
        out = world.simulate(start[None], [np.hstack([pos, vel])])
        assert 0 < out.valid_steps[0] < n
        assert world.reason_names[out.reason[0]] == "robot"
        height, _ = herb.plane_errors(out.qpos[0][:, :7], robot.base, robot.table_height, robot.plane_height)
        assert height.max() < herb.JAM_TOLERANCE  # the kept part stays near the plane


def test_the_arm_touching_the_table_is_invalid():
    # an in-plane random action (the EE stays on its plane) that unfolds the elbow and swings the forearm
    # down onto the table; herb-easy-1 has no obstacles, so the only thing the arm can hit is the table
    scene = load_scene("herb-easy-1")
    assert not scene.obstacles
    robot = make_robot(scene, DT)
    action = Action("random", {"qdot": [0.09, -0.01, 0.39, 0.92, 0.12, 0.32, -0.04]}, 600)
    with World(scene, robot, PHYSICS) as world:
        start = world.start_config()
        controls = robot.controls([action], start[:7])
        out = world.simulate(start[None], [controls])
        assert 0 < out.valid_steps[0] < len(controls)
        assert world.reason_names[out.reason[0]] == "obstacle"
        height, _ = herb.plane_errors(out.qpos[0][:, :7], robot.base, robot.table_height, robot.plane_height)
        assert np.abs(height).max() < 3e-3  # not the hand: it stayed on its plane
        # what touches: the forearm (link4), found by stepping the same controls in a plain loop
        model, data = world.model, mujoco.MjData(world.model)
        data.qpos[:] = start
        mujoco.mj_forward(model, data)
        for row in controls:
            data.ctrl[:] = row
            mujoco.mj_step(model, data)
            if data.sensordata[model.sensor("robot_obstacle").adr[0]] > 0:
                break
        touching = {
            model.body(model.geom_bodyid[c.geom1]).name
            for c in data.contact[: data.ncon]
            if model.geom(c.geom2).name == "table"
        }
        assert touching == {"link4"}


def test_the_arm_touching_an_obstacle_is_invalid():
    doc = easy_doc()
    doc["obstacles"] = [{"name": "block", "shape": "box", "size": [0.1, 0.1], "pose": [0.25, 0.05, 0.0]}]
    doc["objects"][0]["pose"] = [0.5, 0.3, 0.0]
    scene = parse_scene(doc, source="herb-test.toml")
    robot = make_robot(scene, DT)
    start = robot.start_config(scene)
    transit = robot.transit(None, start, np.array([0.25, 0.3, math.pi / 2]), None)  # straight through the block
    _, (controls,), out = rollout(scene, [transit])
    assert len(controls) == transit[0].steps
    assert 0 < out.valid_steps[0] < len(controls)
    assert World.reason_names[out.reason[0]] == "obstacle"


# -- scenes ------------------------------------------------------------------------------------------


def test_herb_scene_keys_are_read_with_defaults():
    scene = load_scene("herb-easy-1")
    assert scene.robot.type == "herb"
    assert len(scene.robot.joints) == 7
    assert (scene.robot.base, scene.robot.table_height, scene.robot.plane_height) == ((-0.4, -0.14, 0.0), 0.74, 0.07)
    doc = easy_doc()
    del doc["robot"]["table_height"], doc["robot"]["plane_height"]
    spec = parse_scene(doc).robot
    assert (spec.table_height, spec.plane_height) == (0.74, 0.07)


@pytest.mark.parametrize(
    "edit, field, problem",
    [
        ({"colour": "red"}, "robot.colour", "unknown key (known: type, joints, base, table_height, plane_height)"),
        ({"pose": [0.0, 0.0, 0.0]}, "robot.pose", "unknown key"),
        ({"joints": [0.0] * 6}, "robot.joints", "must be a list of 7 numbers"),
        ({"joints": [0.0, 0.0, 0.0, "1", 0.0, 0.0, 0.0]}, "robot.joints[3]", "must be a number"),
        ({"joints": [0.0, 0.0, 0.0, 3.2, 0.0, 0.0, 0.0]}, "robot.joints[3]", "outside its limits [-0.9, 3.1]"),
        ({"base": [0.0, 0.0]}, "robot.base", "must be a list of 3 numbers [x, y, yaw]"),
        ({"base": [0.0, 0.0, True]}, "robot.base[2]", "boolean"),
        ({"table_height": 0.0}, "robot.table_height", "must be positive"),
        ({"plane_height": math.inf}, "robot.plane_height", "finite"),
        ({"plane_height": 0.09}, "robot.joints", "-20.0 mm off its plane (0.09 m above the table)"),
        ({"plane_height": 0.076}, "robot.joints", "-6.0 mm off its plane"),
        ({"joints": [-0.6766, 1.5176, 0.3238, 2.0532, -2.1148, -1.068, -0.3]}, "robot.joints", "tilted"),
    ],
)
def test_herb_scene_errors_are_one_line(edit, field, problem):
    with pytest.raises(SceneError) as err:
        scene_from(easy_doc(), **edit)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"herb-test.toml: {field}: "), message
    assert problem in message


def test_herb_scene_needs_joints_and_accepts_a_start_within_5_mm_of_the_plane():
    doc = easy_doc()
    del doc["robot"]["joints"]
    with pytest.raises(SceneError, match=r"robot\.joints: missing required key"):
        parse_scene(doc, source="herb-test.toml")
    assert scene_from(easy_doc(), plane_height=0.074).robot.plane_height == 0.074


def test_herb_objects_and_goal_are_still_checked():
    doc = easy_doc()
    doc["objects"][0]["pose"] = [0.88, 0.0, 0.0]
    with pytest.raises(SceneError, match=r"objects\[0\]\.pose: footprint extends outside the world bounds"):
        parse_scene(doc, source="herb-test.toml")
    doc = easy_doc()
    doc["goal"]["center"] = [0.85, 0.0]
    with pytest.raises(SceneError, match=r"goal\.center"):
        parse_scene(doc, source="herb-test.toml")


def test_difficult_scene_push_primitive_cannot_reach_behind_the_box_from_the_start():
    scene = load_scene("herb-difficult-1")
    robot = make_robot(scene, DT)
    start = robot.start_config(scene)
    rng = np.random.default_rng(0)
    box, goal = np.array(scene.objects[0].pose), np.array(scene.goal.center)
    for _ in range(10):
        actions = robot.push(rng, start, 0, box, goal, planner_options().noise)
        assert [a.type for a in actions] == ["transit", "push"]
        assert len(robot.controls(actions, start)) < actions[0].steps  # the transit behind the box fails


# -- planning ----------------------------------------------------------------------------------------


def test_plan_herb_easy_scene_and_replay_it_to_the_goal(tmp_path):
    """End to end (a few seconds): solve verifies by replay in a fresh world; replay again and draw it."""
    from rearrange.viz import render

    scene = load_scene("herb-easy-1")
    solution = solve(scene, planner_options("hybrid", seed=0, time_limit=60.0), PHYSICS)
    assert solution.solved and solution.replay.reached_goal
    doc = solution.document
    assert doc["planner"]["physics"]["timestep"] == DT
    assert len(doc["trajectory"][0]["robot"]) == 7
    start = make_robot(scene, DT).start_config(scene)
    again = replay(
        scene, np.concatenate([start, scene.objects[0].pose]), [list(e.actions) for e in solution.result.edges], PHYSICS
    )
    assert again.reached_goal
    render(scene, doc, tmp_path / "herb.png")
    assert (tmp_path / "herb.png").stat().st_size > 10_000
