"""The holonomic pusher: its scene keys, its physical motion, and every planner, bench and drawing on it."""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pytest

from conftest import krex_scene, run_cli, scene_toml
from rearrange.loader import load_scene, parse_scene
from rearrange.robots import Action, make_robot
from rearrange.robots.pusher import PusherSpec
from rearrange.scene import MovableObject, Obstacle, SceneError
from rearrange.world import World

SCENE = scene_toml(
    krex_scene(
        robot=PusherSpec(shape="cylinder", size=(0.15,), pose=(0.8, 1.5, 0.0)),
        objects=(MovableObject("box", "box", (0.3, 0.3), (2.0, 1.5, 0.0), 5.0),),
        obstacles=(Obstacle("post", "box", (0.2, 0.2), (0.8, 2.5, 0.0)),),
        goal=("box", (4.0, 1.5), 0.25),
        name="pusher-test",
        bounds=((0.0, 5.0), (0.0, 3.0)),
    )
)


def scene(**robot):
    import tomllib

    doc = tomllib.loads(SCENE)
    doc["robot"].update(robot)
    return parse_scene(doc, source="pusher-test.toml")


def roll(sc, actions):
    robot = make_robot(sc)
    with World(sc, robot) as world:
        start = world.start_config()
        out = world.simulate(start[None], [robot.controls(actions, start[:3])])
    return start, out


def test_scene_keys_and_their_errors():
    sc = scene()
    assert sc.robot.type == "pusher" and sc.robot.shape == "cylinder" and sc.robot.size == (0.15,)
    assert (sc.robot.max_speed, sc.robot.max_turn_rate) == (0.5, 1.0)  # the defaults
    assert scene(shape="box", size=[0.3, 0.4], max_speed=0.3).robot.max_speed == 0.3
    for edit, field in (
        ({"wheelbase": 0.8}, "robot.wheelbase"),  # the car's key, unknown to the pusher
        ({"shape": "sphere"}, "robot.shape"),
        ({"size": [0.3, 0.4]}, "robot.size"),  # two numbers for a cylinder
        ({"max_speed": -1.0}, "robot.max_speed"),
        ({"pose": [0.8, 2.5, 0.0]}, "robot.pose"),  # on the post
        ({"pose": [0.1, 1.5, 0.0]}, "robot.pose"),  # the disk reaches past x = 0
    ):
        with pytest.raises(SceneError) as err:
            scene(**edit)
        assert str(err.value).startswith(f"pusher-test.toml: {field}: ") and "\n" not in str(err.value)


def test_random_actions_stay_in_the_speed_and_duration_limits_in_the_simulation():
    sc = scene()
    robot = make_robot(sc)
    actions = robot.random_actions(np.random.default_rng(0), 400)
    durations = np.array([a.steps for a in actions]) * 0.01
    assert durations.min() >= 0.5 - 0.005 and durations.max() <= 5.0 + 0.005
    assert durations.min() < 0.6 and durations.max() > 4.9  # the whole range is used
    for a in actions[:40]:
        rows = robot.controls([a], np.array(sc.robot.pose))
        speed = np.hypot(rows[:, 3], rows[:, 4])
        assert speed.max() <= 0.5 + 1e-12 and np.abs(rows[:, 5]).max() <= 1.0 + 1e-12
        step = np.hypot(*np.diff(rows[:, :2], axis=0).T)
        assert step.max() <= 0.5 * 0.01 + 1e-12  # the targets never move faster than 0.5 m/s


def test_a_straight_push_moves_the_box_toward_the_goal():
    sc = scene()
    # 1.5 m east at 0.5 m/s: the disk (front at 0.95 m) meets the box (back face at 1.85 m) after 0.9 m
    start, out = roll(sc, [Action("random", {"vx": 0.5, "vy": 0.0, "omega": 0.0}, 300)])
    assert out.ok[0] and out.valid_steps[0] == 300
    end = out.end[0]
    assert end[0] == pytest.approx(2.3, abs=0.01) and end[1] == pytest.approx(1.5, abs=0.01)
    box = end[3:6]
    assert box[0] == pytest.approx(2.0 + 0.6, abs=0.03)  # pushed the last 0.6 m, face to face
    assert abs(box[1] - 1.5) < 0.02


def test_a_transit_reaches_its_target_pose():
    sc = scene()
    robot = make_robot(sc)
    actions = robot.transit(None, np.array(sc.robot.pose), np.array([1.2, 0.5, math.pi / 2]), None)
    # 1.08 m at 0.5 m/s (2.16 s) against a quarter turn at 1 rad/s (1.57 s): the straight part sets the time
    assert actions[0].steps == 216
    _, out = roll(sc, actions)
    assert out.ok[0]
    assert out.end[0][:3] == pytest.approx([1.2, 0.5, math.pi / 2], abs=0.005)


def test_touching_the_post_is_invalid():
    sc = scene()
    _, out = roll(sc, [Action("random", {"vx": 0.0, "vy": 0.5, "omega": 0.0}, 300)])  # north into the post
    assert World.reason_names[out.reason[0]] == "obstacle"
    # the post's south face is at y = 2.4 and the disk's north edge starts at 1.65: 0.75 m, 1.5 s
    assert out.valid_steps[0] < 150


@pytest.mark.parametrize("planner", ["hybrid", "object-centric", "robot-centric", "ompl-rrt", "ompl-kpiece"])
def test_every_planner_solves_the_easy_pusher_scene_and_the_path_replays(tmp_path, capsys, planner):
    path = tmp_path / "p.json"
    code, out, err = run_cli(
        capsys, "plan", "pusher-easy-1", "--planner", planner, "--seed", "0", "--time-limit", "60",
        "--out", str(path), "--render", str(tmp_path / "p.png"), "--quiet",
    )  # fmt: skip
    assert code == 0, out + err
    doc = json.loads(path.read_text())
    box = doc["trajectory"][-1]["objects"]["box"]
    assert math.dist(box[:2], (4.0, 2.0)) <= 0.25  # pusher-easy-1's goal disk, by hand
    assert run_cli(capsys, "replay", str(path))[0] == 0
    assert (tmp_path / "p.png").stat().st_size > 1000


def test_the_difficult_pusher_scene_solves_and_benches(tmp_path, capsys):
    sc = load_scene("pusher-difficult-1")
    assert sc.robot.shape == "box" and len(sc.obstacles) == 1
    db = tmp_path / "b.db"
    code, out, err = run_cli(
        capsys, "bench", "--scenes", "pusher-easy-1,pusher-difficult-1", "--planners", "hybrid",
        "--trials", "1", "--time-limit", "60", "--seed", "0", "--workers", "1", "--db", str(db), "--quiet",
    )  # fmt: skip
    assert code == 0, out + err
    with sqlite3.connect(db) as conn:
        rows = conn.execute("SELECT solved FROM runs").fetchall()
    assert len(rows) == 2
    code, _, err = run_cli(capsys, "report", str(db), "--out", str(tmp_path / "report"))
    assert code == 0, err
    assert (tmp_path / "report" / "report.md").exists()
