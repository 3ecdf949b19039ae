"""The path JSON of a hand-made path: action timing, trajectory samples, wrapped headings, a lossless round
trip through the file, and one-line errors for broken files."""

from __future__ import annotations

import json
import math
import os
import stat

import numpy as np
import pytest

from conftest import krex_scene
from rearrange.path import PathFormatError, edges_from_document, path_document, read_path, replay, write_path
from rearrange.planner import Edge
from rearrange.robots import Action, make_robot, start_configuration
from rearrange.scene import MovableObject


def drive(v, seconds, steer=0.0):
    return Action("random", {"v": v, "steer": steer}, int(round(seconds / 0.01)))


# The car starts heading 3.0 rad and turns left at 0.5 tan(0.6) / 0.8 = 0.4276 rad/s: after 1 s its heading
# has passed pi (3.43 rad), which the file writes wrapped to 3.43 - 2 pi = -2.86.
EDGES = [[drive(0.5, 1.0, steer=0.6)], [drive(0.5, 0.5), drive(-0.2, 0.4)]]


@pytest.fixture
def document():
    # three objects out of the car's way, the goal's object in the middle
    ring = MovableObject("ring", "cylinder", (0.3,), (13.0, 1.0, 0.0), 5.0)
    box = MovableObject("box", "box", (0.5, 0.5), (12.0, 8.5, 0.0), 10.0)
    can = MovableObject("can", "cylinder", (0.2,), (1.0, 9.0, 0.0), 2.0)
    scene = krex_scene(robot=(7.0, 5.0, 3.0), objects=(ring, box, can))
    robot = make_robot(scene, 0.01)
    result = replay(scene, start_configuration(scene, robot), EDGES)
    assert result.valid
    edges = [Edge(tuple(actions), end) for actions, end in zip(EDGES, result.edge_ends)]
    return scene, path_document(scene, {"name": "hand-made"}, {"iterations": 0}, False, edges, result), result


def test_actions_carry_their_steps_durations_edges_and_start_times(document):
    _, doc, _ = document
    assert doc["format"] == "rearrange-path/1"
    assert doc["planner"] == {"name": "hand-made"} and doc["stats"] == {"iterations": 0} and doc["solved"] is False
    assert doc["scene"]["name"] == "test-scene"
    actions = doc["actions"]
    assert [a["type"] for a in actions] == ["random"] * 3
    assert [a["steps"] for a in actions] == [100, 50, 40]
    assert [a["duration"] for a in actions] == pytest.approx([1.0, 0.5, 0.4])
    assert [a["edge"] for a in actions] == [0, 1, 1]
    # each edge ends with 15 settle steps (0.15 s), which belong to its last action
    assert [a["start_time"] for a in actions] == pytest.approx([0.0, 1.15, 1.65])
    assert actions[1]["params"] == {"v": 0.5, "steer": 0.0}
    assert all("object" not in a for a in actions)
    # the first action ends heading 3.0 + 0.4276 = 3.4276 rad, written as 3.4276 - 2 pi
    assert actions[0]["end_state"]["robot"][2] == pytest.approx(3.4276 - 2 * math.pi, abs=0.01)
    objects = actions[0]["end_state"]["objects"]
    assert list(objects) == ["ring", "box", "can"]
    assert objects["ring"] == pytest.approx([13.0, 1.0, 0.0], abs=1e-6)
    assert objects["box"] == pytest.approx([12.0, 8.5, 0.0], abs=1e-6)
    assert objects["can"] == pytest.approx([1.0, 9.0, 0.0], abs=1e-6)


def test_the_trajectory_is_sampled_at_20_hz_to_the_last_state_with_headings_wrapped(document):
    _, doc, result = document
    samples = doc["trajectory"]
    steps = 100 + 15 + 50 + 40 + 15  # every step of both edges with their settles
    assert len(result.configs) == steps + 1
    assert [s["t"] for s in samples[:3]] == pytest.approx([0.0, 0.05, 0.1])  # every 5th step
    assert samples[-1]["t"] == pytest.approx(steps * 0.01)
    assert len(samples) == steps // 5 + 1
    assert [s["action"] for s in samples[:2]] == [0, 0] and samples[-1]["action"] == 2
    assert samples[0]["robot"] == pytest.approx([7.0, 5.0, 3.0])
    assert samples[-1]["objects"]["can"] == pytest.approx([1.0, 9.0, 0.0], abs=1e-6)
    assert all(-math.pi <= s["robot"][2] < math.pi for s in samples)
    assert min(s["robot"][2] for s in samples) < -2.5  # past pi, wrapped
    assert all(-math.pi <= s["objects"]["box"][2] < math.pi for s in samples)


def test_the_file_round_trip_gives_back_the_same_actions(document, tmp_path):
    scene, doc, _ = document
    out = tmp_path / "deep" / "er" / "p.json"
    write_path(doc, out)
    assert json.loads(out.read_text()) == doc
    assert out.read_text().startswith('{\n "format": "rearrange-path/1",\n')  # one key a line
    write_path(doc, out)  # again, into the folder that now exists
    assert [p.name for p in out.parent.iterdir()] == ["p.json"]  # no temporary file left
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~umask
    edges = edges_from_document(read_path(out), scene)
    assert edges == EDGES
    push = dict(doc, actions=[*doc["actions"][:1]])
    push["actions"] = [
        doc["actions"][0],
        {"type": "transit", "params": {"target": [4, 5, 0.5]}, "steps": 1, "edge": 1},
        {"type": "push", "object": "box", "params": {"start": [1, 2, 3], "distance": 1.5}, "steps": 7, "edge": 1},
    ]
    (first,), (transit, push) = edges_from_document(push, scene)
    assert transit == Action("transit", {"target": [4, 5, 0.5]}, 1)
    assert push == Action("push", {"start": [1, 2, 3], "distance": 1.5}, 7, "box")


def broken(doc, **changes):
    return {**doc, **changes}


@pytest.mark.parametrize(
    "change, message",
    [
        ({"solved": "yes"}, "p.json: solved: must be a bool"),
        ({"actions": {}}, "p.json: actions: must be a list"),
        ({"scene": {"name": "x", "path": "x", "sha256": 1}}, "p.json: scene.sha256: must be a string"),
        ({"stats": None}, "p.json: stats: must be a dict"),
    ],
)
def test_a_broken_file_is_a_one_line_error_naming_the_field(document, tmp_path, change, message):
    _, doc, _ = document
    path = tmp_path / "p.json"
    path.write_text(json.dumps(broken(doc, **change)))
    with pytest.raises(PathFormatError) as err:
        read_path(path)
    assert str(err.value).endswith(message) and "\n" not in str(err.value)


def test_unreadable_and_non_json_files_are_one_line_errors(document, tmp_path):
    _, doc, _ = document
    with pytest.raises(PathFormatError, match=r"missing\.json: cannot read file"):
        read_path(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(PathFormatError, match=r"bad\.json: not valid JSON"):
        read_path(tmp_path / "bad.json")
    (tmp_path / "list.json").write_text("[]")
    with pytest.raises(PathFormatError, match=r"list\.json: top level must be a JSON object"):
        read_path(tmp_path / "list.json")
    without = {k: v for k, v in doc.items() if k != "trajectory"}
    (tmp_path / "short.json").write_text(json.dumps(without))
    with pytest.raises(PathFormatError, match=r"short\.json: trajectory: missing"):
        read_path(tmp_path / "short.json")


@pytest.mark.parametrize(
    "action, message",
    [
        ("not an object", "actions[1]: must be an object"),
        ({"type": "fly", "params": {}, "steps": 5, "edge": 0}, "actions[1].type: must be random, transit or push"),
        ({"type": "random", "params": {"v": 0, "steer": 0}, "steps": 0, "edge": 0}, "actions[1].steps: must be a"),
        ({"type": "random", "params": {"v": 0, "steer": 0}, "steps": True, "edge": 0}, "actions[1].steps: must be"),
        ({"type": "random", "params": {"v": 0, "steer": 0}, "steps": 5, "edge": 2}, "actions[1].edge: must count"),
        ({"type": "random", "params": {"v": 0, "steer": 0}, "steps": 5, "edge": False}, "actions[1].edge: must"),
        ({"type": "random", "params": [], "steps": 5, "edge": 0}, "actions[1].params: must be an object"),
        ({"type": "random", "params": {"v": 0}, "steps": 5, "edge": 1}, "actions[1].params: wrong or missing"),
        (
            {"type": "push", "object": "ball", "params": {"start": [0, 0, 0], "distance": 1}, "steps": 5, "edge": 1},
            "actions[1].object: 'ball' is not an object of scene 'test-scene'",
        ),
    ],
)
def test_a_broken_action_is_a_one_line_error_naming_it(document, action, message):
    scene, doc, _ = document
    tampered = broken(doc, actions=[doc["actions"][0], action])
    with pytest.raises(PathFormatError) as err:
        edges_from_document(tampered, scene, source="p.json")
    assert str(err.value).startswith("p.json: " + message)


def test_the_document_names_its_scene_and_a_push_its_object(document):
    scene, doc, result = document
    assert doc["scene"] == {"name": "test-scene", "path": "<memory>", "sha256": ""}
    # the first action turned the car on a circle of radius 0.8 / tan(0.6) = 1.169356 m by 0.427586 rad (then
    # it settled where it stopped): from (7, 5) heading 3.0 it ends at
    r, turn = 1.169356, 0.427586
    x = 7.0 + r * (math.sin(3.0 + turn) - math.sin(3.0))
    y = 5.0 - r * (math.cos(3.0 + turn) - math.cos(3.0))
    assert doc["actions"][0]["end_state"]["robot"][:2] == pytest.approx([x, y], abs=0.01)
    # a push (a straight drive that names the box) from where the path ended
    robot = make_robot(scene, 0.01)
    pose = [float(v) for v in result.edge_ends[-1][:3]]
    push = Action("push", {"start": pose, "distance": 0.2, "target": [0.0, 0.0]}, 40, "box")
    edges = [*EDGES, [push]]
    again = replay(scene, start_configuration(scene, robot), edges)
    assert again.valid
    planned = [Edge(tuple(actions), end) for actions, end in zip(edges, again.edge_ends)]
    pushed = path_document(scene, {}, {}, False, planned, again)["actions"][-1]
    assert pushed["type"] == "push" and pushed["object"] == "box"
    assert pushed["end_state"]["robot"][:2] == pytest.approx(
        [pose[0] + 0.2 * math.cos(pose[2]), pose[1] + 0.2 * math.sin(pose[2])], abs=0.01
    )


def test_a_document_without_a_replay_has_no_actions_or_trajectory(document):
    scene, _, result = document
    edges = [Edge(tuple(actions), end) for actions, end in zip(EDGES, result.edge_ends)]
    doc = path_document(scene, {"name": "x"}, {"iterations": 3}, False, edges, None)
    assert doc["actions"] == [] and doc["trajectory"] == [] and doc["stats"] == {"iterations": 3}


def test_a_failed_write_leaves_neither_the_file_nor_a_temporary_one(tmp_path):
    from rearrange.path import write_text

    out = tmp_path / "p.json"
    with pytest.raises(UnicodeEncodeError):
        write_text("\udc80 cannot be encoded", out)
    assert list(tmp_path.iterdir()) == []
    write_text("old\n", out)
    with pytest.raises(UnicodeEncodeError):
        write_text("\udc80", out)
    assert out.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["p.json"]


def test_errors_name_the_path_when_no_file_name_is_given(document):
    scene, doc, _ = document
    with pytest.raises(PathFormatError, match=r"^path: actions\[1\]: must be an object$"):
        edges_from_document(broken(doc, actions=[doc["actions"][0], 7]), scene)


def test_a_replay_on_a_coarser_time_step_is_timed_and_sampled_on_that_step(document):
    # 0.025 s steps: 41 steps of driving are 1.025 s, the settle round(0.15 / 0.025) = 6 steps, and the
    # trajectory takes every 1 / (20 Hz * 0.025 s) = 2nd of the 48 states, then the last one (47)
    from rearrange.world import PhysicsOptions

    scene, _, _ = document
    robot = make_robot(scene, 0.025)
    edges = [[Action("random", {"v": 0.5, "steer": 0.0}, 41)]]
    result = replay(scene, start_configuration(scene, robot), edges, PhysicsOptions(timestep=0.025))
    assert result.valid and result.timestep == 0.025 and len(result.configs) == 48
    doc = path_document(scene, {}, {}, False, [Edge(tuple(edges[0]), result.edge_ends[0])], result)
    assert doc["actions"][0]["duration"] == pytest.approx(1.025)
    times = [s["t"] for s in doc["trajectory"]]
    assert times == pytest.approx([0.025 * s for s in [*range(0, 47, 2), 47]])
    # the car drove about 0.5 m/s * 1.025 s along its heading of 3 rad (at 0.01 s steps it would be 0.205 m)
    assert doc["trajectory"][-1]["robot"][0] == pytest.approx(7.0 + 0.5125 * math.cos(3.0), abs=0.03)


def test_a_file_is_written_through_a_temporary_file_beside_it(tmp_path, monkeypatch):
    from rearrange.path import write_text

    moves = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda src, dst: moves.append((src, dst)) or real(src, dst))
    out = tmp_path / "deep" / "p.json"
    write_text("text\n", out)
    ((src, dst),) = moves
    assert os.path.dirname(src) == str(out.parent) and os.path.basename(src).startswith(".p.json.")
    assert dst == out and out.read_text() == "text\n"


def scene_file_and_document(folder):
    """A scene file in `folder`/scenes and a path document naming it as given."""
    from conftest import scene_toml
    from rearrange.loader import load_scene

    scene_path = folder / "scenes" / "room.toml"
    scene_path.parent.mkdir(parents=True)
    scene_path.write_text(scene_toml(krex_scene(name="room")))
    scene = load_scene(str(scene_path))
    return scene_path, {"scene": {"name": "room", "path": str(scene_path), "sha256": scene.sha256}, "solved": False}


def test_a_written_path_names_its_scene_file_relative_to_itself_and_absolutely(tmp_path):
    scene_path, doc = scene_file_and_document(tmp_path)
    out = tmp_path / "runs" / "one" / "p.json"
    write_path(doc, out)
    stored = json.loads(out.read_text())["scene"]
    assert stored == {
        "name": "room",
        "path": "../../scenes/room.toml",
        "sha256": doc["scene"]["sha256"],
        "absolute_path": scene_path.resolve().as_posix(),
    }
    assert doc["scene"]["path"] == str(scene_path)  # the document itself is left alone
    # a bundled scene's name, a scene built in memory and a document without a scene are written as they are
    for scene in ({"name": "krex-easy-1", "path": "krex-easy-1", "sha256": "x"}, {"path": 3}, None):
        other = {"solved": True} if scene is None else {"scene": scene}
        write_path(other, tmp_path / "q.json")
        assert json.loads((tmp_path / "q.json").read_text()) == other


def test_the_scene_of_a_path_is_found_beside_it_in_the_working_directory_absolutely_or_by_name(tmp_path, monkeypatch):
    from rearrange.path import scene_of_document

    scene_path, doc = scene_file_and_document(tmp_path)
    out = tmp_path / "runs" / "p.json"
    write_path(doc, out)
    stored = json.loads(out.read_text())
    assert scene_of_document(stored, out).source == str(out.parent / "../scenes/room.toml")
    # moved with its scene folder: the relative path still finds it; given relative to the working directory
    monkeypatch.chdir(tmp_path)
    as_given = {**stored, "scene": {**stored["scene"], "path": "scenes/room.toml"}}
    assert scene_of_document(as_given, out).source == "scenes/room.toml"
    # neither beside nor in the working directory: the absolute path
    lost = {**stored, "scene": {**stored["scene"], "path": "gone/room.toml"}}
    assert scene_of_document(lost, out).source == scene_path.resolve().as_posix()
    # a bundled scene by its path, then by its name
    from rearrange.loader import load_scene

    easy = load_scene("krex-easy-1")
    by_path = {"scene": {"name": "?", "path": "krex-easy-1", "sha256": easy.sha256}}
    by_name = {"scene": {"name": "krex-easy-1", "path": "nowhere.toml", "sha256": easy.sha256}}
    assert scene_of_document(by_path, out).name == "krex-easy-1" == scene_of_document(by_name, out).name


def test_a_changed_or_missing_scene_is_a_one_line_error(tmp_path):
    from rearrange.path import scene_of_document

    scene_path, doc = scene_file_and_document(tmp_path)
    changed = {"scene": {**doc["scene"], "sha256": "0" * 64}}
    with pytest.raises(PathFormatError) as caught:
        scene_of_document(changed, "p.json")
    assert str(caught.value) == (
        f"p.json: scene.sha256: scene file {scene_path} has changed since this path was planned "
        "(give the original with --scene FILE)"
    )
    with pytest.raises(PathFormatError) as caught:
        scene_of_document(changed, "p.json", override=str(scene_path))
    assert str(caught.value) == f"p.json: scene.sha256: scene file {scene_path} has changed since this path was planned"
    assert scene_of_document(doc, "p.json", override=str(scene_path)).name == "room"
    bundled = {"scene": {"name": "?", "path": "krex-easy-1", "sha256": "0" * 64}}
    with pytest.raises(PathFormatError) as caught:
        scene_of_document(bundled, "p.json")
    assert str(caught.value) == (
        "p.json: scene.sha256: scene file krex-easy-1 has changed since this path was planned "
        "(give the original with --scene FILE)"
    )
    missing = {"scene": {"name": "lost-room", "path": "nowhere/room.toml", "sha256": "0" * 64}}
    with pytest.raises(PathFormatError) as caught:
        scene_of_document(missing, tmp_path / "p.json")
    assert str(caught.value) == (
        f"{tmp_path / 'p.json'}: scene.path: cannot find the scene 'nowhere/room.toml' (beside the path file, in the "
        "working directory, nor a bundled 'lost-room'); give it with --scene FILE"
    )


def test_a_replay_names_every_condition_its_end_misses_and_the_layout_of_its_rows():
    from rearrange.state import StateLayout
    from test_goals import scene_with

    scene = scene_with()  # box, crate and can, none where its condition wants it at the start
    result = replay(scene, start_configuration(scene, make_robot(scene, 0.01)), [])
    assert result.valid and not result.reached_goal
    assert result.problem == (
        "goal conditions not met at the end: box in disk (12, 2.5) r 0.5; "
        "crate in rectangle x [11, 13] y [7, 8] at yaw 0 ± 0.3 rad; disk (9, 5) r 1 clear of can"
    )
    assert result.layout == StateLayout(3, 3) and result.configs.shape == (1, 12)


def test_at_20_hz_or_slower_steps_the_trajectory_keeps_every_state(document):
    # 0.05 s steps are 20 Hz already: every one of a hand-made replay's 5 states is a sample
    from rearrange.path import Replay
    from rearrange.state import StateLayout

    scene, _, _ = document
    robot = make_robot(scene, 0.05)
    start = start_configuration(scene, robot)
    configs = np.tile(start, (5, 1))
    result = Replay(True, False, "", configs, np.zeros(5, int), [4], [start], 0.05, StateLayout(3, 3))
    action = Action("random", {"v": 0.0, "steer": 0.0}, 4)
    doc = path_document(scene, {}, {}, False, [Edge((action,), start)], result, robot)
    assert [s["t"] for s in doc["trajectory"]] == pytest.approx([0.0, 0.05, 0.1, 0.15, 0.2])
    assert doc["actions"][0]["duration"] == pytest.approx(0.2)
