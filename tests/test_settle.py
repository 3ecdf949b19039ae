"""How the robot comes to rest after its actions while the world settles (`PhysicsOptions.stop_time`,
`robots.settle_controls`): held at once where it stands, or brought to rest along its last command."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from rearrange.ensemble import Draw, Ensemble
from rearrange.loader import load_scene
from rearrange.robots import Action, make_robot, settle_controls
from rearrange.world import World, physics_for

DATA = Path(__file__).parent / "data"


def test_the_velocity_targets_fall_to_zero_and_the_position_targets_follow_them():
    scene = load_scene("herb-easy-1")
    robot = make_robot(scene, 0.005)
    position, velocity = np.linspace(-1.0, 1.0, 7), np.linspace(0.2, -0.4, 7)
    last = np.concatenate([position, velocity])
    rows = settle_controls(robot, position - 0.01, last, 30, 10)
    assert rows.shape == (30, 14)
    np.testing.assert_allclose(rows[:, 7:][:9], np.outer(1 - np.arange(1, 10) / 10, velocity))
    assert not rows[9:, 7:].any()  # at rest from the tenth row on
    # the ramp's rows add up to (10 - 1) / 2 of the velocity: the robot travels on 0.0225 s at its last speed
    np.testing.assert_allclose(rows[-1, :7], position + 0.005 * 4.5 * velocity)
    np.testing.assert_array_equal(rows[9:, :7], np.repeat(rows[-1:, :7], 21, axis=0))
    # without a stop time (or a last row) it is held at once where it stands
    held = settle_controls(robot, position - 0.01, last, 30, 0)
    np.testing.assert_array_equal(held, np.repeat(robot.hold_control(position - 0.01)[None], 30, axis=0))


@pytest.mark.parametrize("scene_name", ["herb-easy-1", "krex-easy-1"])
def test_a_robot_moving_in_free_space_rolls_on_half_its_last_speed_times_the_stop_time(scene_name):
    scene = load_scene(scene_name)
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    if robot.type == "herb":  # a slow swing of the elbow and wrist, clear of the table
        action = Action("random", {"qdot": [0.0, 0.0, 0.0, -0.2, 0.0, 0.1, 0.0]}, 60)
    else:  # the car backing away from the box, straight
        action = Action("random", {"v": -0.5, "steer": 0.0}, 60)
    ends = {}
    for stop_time in (0.0, 0.1):
        with World(scene, robot, replace(physics, stop_time=stop_time)) as world:
            start = world.start_config()
            controls = np.asarray(robot.controls([action], start[: robot.dof]))
            out = world.simulate(start[None], [controls])
            assert out.ok[0] and out.valid_steps[0] == 60
            ends[stop_time] = out.end[0][: robot.dof]
    last_speed = controls[-1, robot.dof : 2 * robot.dof]
    assert np.abs(last_speed).max() > 0.05  # still moving when its actions end
    expected = last_speed * 0.1 / 2
    np.testing.assert_allclose(ends[0.1] - ends[0.0], expected, atol=0.2 * np.abs(expected).max())


def test_an_arm_stopped_against_a_jammed_box_comes_to_rest_along_its_path_instead_of_swinging_into_it():
    case = json.loads((DATA / "arm-stopped-in-contact.json").read_text())
    scene = load_scene(case["scene"])
    d = case["draw"]
    draw = Draw(
        d["seed"],
        d["index"],
        np.array(d["offsets"]),
        np.array(d["mass_scale"]),
        np.array(d["resistance_scale"]),
        d["actuation"],
    )
    a = case["action"]
    actions = [Action(a["type"], a["params"], a["steps"], a["object"])]
    outcome = {}
    for stop_time in (0.0, 0.05):
        physics = replace(physics_for(scene), stop_time=stop_time)
        robot = make_robot(scene, physics.timestep)
        with Ensemble(scene, robot, [draw], physics.physical()) as truth:
            out = truth.run(
                np.array([0]),
                np.array(case["config"])[None],
                actions,
                case["first_action"],
                planned=np.array(case["planned"]),
            )
            outcome[stop_time] = (bool(out.ok[0]), truth.reason_names[int(out.reason[0])], int(out.step[0]))
            run_steps = sum(x.steps for x in out.actions[0])
    ok, reason, step = outcome[0.0]
    assert not ok and reason == "robot" and step > run_steps  # it ran its transit, then failed in the settle
    assert outcome[0.05][0]


def test_a_path_planned_with_a_stop_time_records_it_and_replays_with_it(tmp_path, capsys):
    out = tmp_path / "p.json"
    flags = ("--stop-time", "0.05", "--seed", "1", "--shortcut", "0", "--quiet", "--out", str(out))
    code, _, err = run_cli(capsys, "plan", "herb-easy-1", *flags)
    assert code == 0, err
    assert json.loads(out.read_text())["planner"]["physics"]["stop_time"] == 0.05
    code, stdout, _ = run_cli(capsys, "replay", str(out))
    assert code == 0 and "reaches the goal" in stdout
    code, _, err = run_cli(capsys, "plan", "herb-easy-1", "--stop-time", "-1", "--out", str(tmp_path / "q.json"))
    assert code == 2 and "--stop-time" in err and not (tmp_path / "q.json").exists()


def test_an_arm_whose_motion_ends_at_a_joint_limit_comes_to_rest_inside_its_limits():
    scene = load_scene("herb-easy-1")
    physics = replace(physics_for(scene), stop_time=0.05)
    robot = make_robot(scene, physics.timestep)
    limits = robot.limits()
    with World(scene, robot, physics) as world:
        start = world.start_config()
        # the fifth joint turned toward its lower limit: the action ends where its plan would leave the limits
        action = Action("random", {"qdot": [0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0]}, 2000)
        controls = np.asarray(robot.controls([action], start[:7]))
        assert 0 < len(controls) < 2000
        assert controls[-1, 7 + 4] < -0.5  # still turning there
        out = world.simulate(start[None], [controls])
        assert out.ok[0] and out.valid_steps[0] == len(controls)
        joints = out.end[0][:7]
        assert np.all(limits.joint_low <= joints) and np.all(joints <= limits.joint_high)


def test_by_default_the_arm_comes_to_rest_over_a_twentieth_of_a_second_and_the_planar_robots_at_once():
    # README, "How the planner works"
    assert physics_for(load_scene("herb-easy-1")).stop_time == 0.05
    assert physics_for(load_scene("krex-easy-1")).stop_time == 0.0
    assert physics_for(load_scene("pusher-easy-1")).stop_time == 0.0
    assert physics_for(load_scene("herb-easy-1"), stop_time=0.0).stop_time == 0.0
