"""Goal conditions beyond one box: several object goals, rectangles, headings and keep-clear regions."""

from __future__ import annotations

import copy
import json
import math
import tomllib

import numpy as np
import pytest

from conftest import krex_scene, run_cli, scene_toml
from rearrange.goals import GoalTest, footprint_in_region
from rearrange.loader import parse_scene
from rearrange.planner import sample_configuration
from rearrange.robots import make_robot
from rearrange.scene import Disk, MovableObject, Rectangle, SceneError
from rearrange.state import StateLayout

OBJECTS = (
    MovableObject("box", "box", (0.5, 0.5), (6.0, 3.0, 0.0)),
    MovableObject("crate", "box", (0.5, 0.5), (6.0, 7.0, 0.0)),
    MovableObject("can", "cylinder", (0.2,), (9.0, 5.0, 0.0)),
)
BASE = tomllib.loads(scene_toml(krex_scene(objects=OBJECTS, name="goals-test")))
del BASE["goal"]
BASE |= tomllib.loads("""
[[goals]]
object = "box"
center = [12.0, 2.5]
radius = 0.5
[[goals]]
object = "crate"
region = { x = [11.0, 13.0], y = [7.0, 8.0] }
yaw = 0.0
yaw_tolerance = 0.3
[[keep_clear]]
center = [9.0, 5.0]
radius = 1.0
objects = ["can"]
""")


def scene_with(**changes):
    doc = copy.deepcopy(BASE)
    for key, value in changes.items():
        if value is None:
            doc.pop(key, None)
        else:
            doc[key] = value
    return parse_scene(doc, source="goals.toml")


def config(scene, poses):
    """The car at its start and the objects at `poses` (name -> (x, y, yaw))."""
    layout = StateLayout(3, len(scene.objects))
    objects = np.array([poses.get(o.name, o.pose) for o in scene.objects], float)
    return layout.join(np.array(scene.robot.pose), objects)


def test_the_schema_reads_disks_rectangles_headings_and_keep_clear_regions():
    scene = scene_with()
    box, crate = scene.goals
    assert box.region == Disk((12.0, 2.5), 0.5) and box.yaw is None
    assert crate.region == Rectangle((11.0, 13.0), (7.0, 8.0)) and (crate.yaw, crate.yaw_tolerance) == (0.0, 0.3)
    assert scene.keep_clear[0].objects == ("can",) and scene.keep_clear[0].region == Disk((9.0, 5.0), 1.0)
    only_clear = scene_with(goals=None)
    assert only_clear.goals == () and len(only_clear.keep_clear) == 1  # "clear the doorway" alone is a scene


@pytest.mark.parametrize(
    "changes, field, fragment",
    [
        ({"goal": {"object": "box", "center": [12.0, 2.5], "radius": 0.5}}, "goals", "not both"),
        ({"goals": [{"object": "ghost", "center": [12.0, 2.5], "radius": 0.5}]}, "goals[0].object", "no movable"),
        (
            {"goals": [{"object": "box", "center": [12.0, 2.5], "radius": 0.5}] * 2},
            "goals[1].object",
            "already has a goal",
        ),
        ({"goals": [{"object": "box", "center": [14.8, 2.5], "radius": 0.5}]}, "goals[0].center", "not fully inside"),
        (
            {"goals": [{"object": "box", "region": {"x": [14.0, 16.0], "y": [1.0, 2.0]}}]},
            "goals[0].region",
            "not fully inside",
        ),
        ({"goals": [{"object": "box", "center": [12.0, 2.5], "radius": 0.5, "yaw": 0.0}]}, "goals[0].yaw_tolerance", "required"),
        (
            {"goals": [{"object": "can", "center": [9.2, 5.0], "radius": 0.3}]},
            "goals[0]",
            "inside keep_clear[0]",
        ),
        ({"goals": None, "keep_clear": None}, "goal", "missing required key"),
        ({"keep_clear": [{"center": [9.0, 5.0], "radius": 1.0, "objects": ["wall"]}]}, "keep_clear[0].objects[0]", "no movable"),
    ],
)  # fmt: skip
def test_every_condition_mistake_is_a_one_line_error_naming_the_field(changes, field, fragment):
    with pytest.raises(SceneError) as err:
        scene_with(**changes)
    message = str(err.value)
    assert message.startswith(f"goals.toml: {field}: ") and fragment in message and "\n" not in message


def test_a_bad_condition_through_the_cli_exits_2_and_writes_nothing(tmp_path, capsys):
    scene = tmp_path / "bad.toml"
    scene.write_text(
        'name = "bad"\n[world]\nbounds = { x = [0.0, 15.0], y = [0.0, 10.0] }\n[robot]\ntype = "krex"\n'
        'pose = [2.0, 5.0, 0.0]\n[[objects]]\nname = "box"\nshape = "box"\nsize = [0.5, 0.5]\npose = [6.0, 5.0, 0.0]\n'
        '[[goals]]\nobject = "box"\ncenter = [12.0, 5.0]\nradius = 0.5\nyaw = 1.0\n'
    )
    code, _, err = run_cli(capsys, "plan", str(scene), "--out", str(tmp_path / "p.json"))
    assert code == 2 and "goals[0].yaw_tolerance" in err and err.count("\n") == 1
    assert not (tmp_path / "p.json").exists()


def test_conditions_against_hand_placed_poses():
    scene = scene_with()
    test = GoalTest(scene, StateLayout(3, 3))
    at_goal = {"box": (12.0, 2.5 + 0.49, 0.0), "crate": (12.0, 7.5, 0.25), "can": (9.0, 6.3, 0.0)}
    assert test.per_condition(config(scene, at_goal)).tolist() == [True, True, True]
    # the box's centre 0.51 m from its disk's centre: out
    assert test.per_condition(config(scene, {**at_goal, "box": (12.0, 3.01, 0.0)})).tolist() == [False, True, True]
    # the crate's heading 0.35 rad, beyond its 0.3 rad tolerance; then its centre past the rectangle's top
    assert not test.per_condition(config(scene, {**at_goal, "crate": (12.0, 7.5, 0.35)}))[1]
    assert not test.per_condition(config(scene, {**at_goal, "crate": (12.0, 8.01, 0.0)}))[1]
    # the can (r 0.2) 1.19 m from the keep-clear disk's centre (r 1.0) still overlaps it; at 1.21 m it is clear
    assert not test.per_condition(config(scene, {**at_goal, "can": (9.0, 6.19, 0.0)}))[2]
    assert test.per_condition(config(scene, {**at_goal, "can": (9.0, 6.21, 0.0)}))[2]
    assert test.holds(config(scene, at_goal)) and test.gap(config(scene, at_goal)) == 0.0
    assert test.gap(config(scene, {**at_goal, "box": (13.0, 2.5, 0.0)})) == pytest.approx(0.5)


def test_the_goal_test_reads_a_track_of_only_the_condition_objects_poses():
    # A planner's roll-outs record only the columns the conditions read. Here every object is in a condition
    # (box and crate goals, the can's keep-clear region); with the keep-clear region gone the can is in none.
    scene = scene_with()
    test = GoalTest(scene, StateLayout(3, 3))
    assert test.track_columns.tolist() == [3, 4, 5, 6, 7, 8, 9, 10, 11]
    two_goals = GoalTest(scene_with(keep_clear=None), StateLayout(3, 3))
    assert two_goals.track_columns.tolist() == [3, 4, 5, 6, 7, 8]
    at_goal = {"box": (12.0, 2.5 + 0.49, 0.0), "crate": (12.0, 7.5, 0.25), "can": (9.0, 6.3, 0.0)}
    rows = np.array(
        [
            config(scene, at_goal),  # every condition holds
            config(scene, {**at_goal, "crate": (12.0, 7.5, 0.35)}),  # the crate's heading is out
            config(scene, {**at_goal, "can": (9.0, 6.19, 0.0)}),  # the can is in the keep-clear disk
            config(scene, {**at_goal, "box": (12.0, 3.01, 0.0)}),  # the box is out of its disk
        ]
    )
    assert test.holds_along(rows[:, test.track_columns]).tolist() == [True, False, False, False]
    assert two_goals.holds_along(rows[:, two_goals.track_columns]).tolist() == [True, False, True, False]
    one = GoalTest(scene_with(keep_clear=None, goals=[BASE["goals"][0]]), StateLayout(3, 3))
    assert one.track_columns.tolist() == [3, 4, 5]  # the box alone
    assert one.holds_along(rows[:, [3, 4, 5]]).tolist() == [True, True, True, False]


def test_a_box_footprint_in_a_region_counts_by_its_corners():
    rect = Rectangle((0.0, 1.0), (0.0, 1.0))
    # a 0.5 m box turned 45 degrees reaches 0.354 m from its centre along x
    assert footprint_in_region("box", (0.5, 0.5), np.array([1.34, 0.5, math.pi / 4]), rect)
    assert not footprint_in_region("box", (0.5, 0.5), np.array([1.36, 0.5, math.pi / 4]), rect)
    disk = Disk((0.0, 0.0), 1.0)
    assert footprint_in_region("box", (0.5, 0.5), np.array([1.24, 0.0, 0.0]), disk)
    assert not footprint_in_region("box", (0.5, 0.5), np.array([1.26, 0.0, 0.0]), disk)


def test_goal_samples_put_objects_in_their_regions_and_headings():
    scene = scene_with()
    robot = make_robot(scene)
    rng = np.random.default_rng(0)
    samples = np.stack([sample_configuration(rng, robot, scene, 1.0) for _ in range(300)])
    box, crate = samples[:, 3:5], samples[:, 6:9]
    assert (np.hypot(box[:, 0] - 12.0, box[:, 1] - 2.5) <= 0.5).all()
    assert ((crate[:, 0] >= 11.0) & (crate[:, 0] <= 13.0) & (crate[:, 1] >= 7.0) & (crate[:, 1] <= 8.0)).all()
    assert (np.abs(crate[:, 2]) <= 0.3).all()
    can = samples[:, 9:11]
    assert (np.hypot(can[:, 0] - 9.0, can[:, 1] - 5.0) >= 1.0 + 0.2).all()  # moved out of its keep-clear disk


def test_two_goals_plan_replay_and_the_path_file_records_each_condition(tmp_path, capsys):
    path = tmp_path / "p.json"
    code, out, err = run_cli(
        capsys, "plan", "krex-multi-2", "--seed", "0", "--time-limit", "120", "--out", str(path), "--quiet",
        "--render", str(tmp_path / "p.png"),
    )  # fmt: skip
    assert code == 0, out + err
    doc = json.loads(path.read_text())
    assert [c["holds"] for c in doc["goal"]] == [True, True] and len(doc["goal"]) == 2
    end = doc["trajectory"][-1]["objects"]
    assert math.dist(end["box"][:2], (12.0, 2.5)) <= 0.6
    assert 11.0 <= end["crate"][0] <= 13.0 and 6.8 <= end["crate"][1] <= 8.4 and abs(end["crate"][2]) <= 0.3
    assert run_cli(capsys, "replay", str(path))[0] == 0


def test_clearing_a_doorway_plans_and_replays(tmp_path, capsys):
    path = tmp_path / "p.json"
    code, out, err = run_cli(
        capsys, "plan", "krex-clear-1", "--seed", "1", "--time-limit", "120", "--out", str(path), "--quiet"
    )
    assert code == 0, out + err
    end = json.loads(path.read_text())["trajectory"][-1]["objects"]
    for name in ("box-1", "box-2"):  # each 0.5 m box's corners all on one side of the doorway x [7.4, 8.6], y [4, 6]
        x, y, yaw = end[name]
        c, s_ = math.cos(yaw), math.sin(yaw)
        xs = [x + c * dx - s_ * dy for dx in (-0.25, 0.25) for dy in (-0.25, 0.25)]
        ys = [y + s_ * dx + c * dy for dx in (-0.25, 0.25) for dy in (-0.25, 0.25)]
        assert max(xs) <= 7.4 or min(xs) >= 8.6 or max(ys) <= 4.0 or min(ys) >= 6.0, (name, end[name])
    assert run_cli(capsys, "replay", str(path))[0] == 0


def test_the_sequential_baseline_plans_one_goal_at_a_time_and_is_verified_on_all(tmp_path, capsys):
    from rearrange.bench.experiments import goal_count_scene_text

    scene_file = tmp_path / "gc1.toml"
    scene_file.write_text(goal_count_scene_text(1))
    path = tmp_path / "s.json"
    code, out, err = run_cli(
        capsys, "plan", str(scene_file), "--planner", "sequential", "--seed", "0", "--time-limit", "60",
        "--out", str(path), "--quiet",
    )  # fmt: skip
    assert code == 0, out + err
    doc = json.loads(path.read_text())
    assert doc["goal"] == [{"condition": "box-1 in disk (11.5, 5) r 0.6", "holds": True}]
    two = parse_scene(tomllib.loads(goal_count_scene_text(2)))
    assert [g.center for g in two.goals] == [(11.5, 10 / 3), (11.5, 20 / 3)]
    assert [o.pose[:2] for o in two.objects] == [(5.5, 10 / 3), (5.5, 20 / 3)]
