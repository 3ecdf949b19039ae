"""The viewer page of an execution file and of a robustness report (`rearrange view EXEC.json`, `rearrange view
PATH.json --robustness REPORT`): what the page is given, and the one-line errors for files that do not fit."""

from __future__ import annotations

import json
import re

import pytest

from conftest import krex_scene, replanned_execution, run_cli, scene_toml
from rearrange.loader import load_scene
from rearrange.path import path_document, replay, write_path
from rearrange.planner import Edge
from rearrange.robots import make_robot, start_configuration


def _embedded(page) -> dict:
    m = re.search(r'<script type="application/json" id="viewer-data">(.*?)</script>', page.read_text(), re.S)
    assert m
    return json.loads(m.group(1))


@pytest.fixture(scope="module")
def execution(tmp_path_factory):
    folder = tmp_path_factory.mktemp("execution")
    scene_file, path = replanned_execution(folder)
    return scene_file, path, json.loads(open(path).read())


def test_the_page_of_an_execution_marks_its_replan_where_and_when_it_happened(execution, tmp_path, capsys):
    _, path, doc = execution
    page = tmp_path / "e.html"
    code, stdout, err = run_cli(capsys, "view", path, str(page))
    assert code == 0, err
    assert "1 replans" in stdout
    data = _embedded(page)
    (replan,) = data["execution"]["replans"]
    # the first plan (one edge) ran out: the replan came before edge 1, where the car stood after edge 0
    assert replan["beforeEdge"] == 1 and replan["kind"] == "ran-out" and "the plan ran out" in replan["text"]
    last_of_edge_0 = [a for a in doc["actions"] if a["edge"] == 0][-1]
    assert replan["point"] == pytest.approx(last_of_edge_0["end_state"]["robot"][:2], abs=1e-4)
    first_of_edge_1 = next(a for a in doc["actions"] if a["edge"] == 1)
    assert replan["time"] == pytest.approx(first_of_edge_1["start_time"], abs=1e-3)
    assert 8.0 < replan["point"][0] < 9.0  # behind the box it left near (9, 5)
    # the executed trajectory first, then the two plans, each shown from when it took over
    executed, first, second = data["trajectories"]
    assert executed["name"] == "executed" and "style" not in executed
    assert first["style"] == second["style"] == "planned"
    assert first["window"] == [0.0, replan["time"]] and second["window"] == [replan["time"], None]
    plan = doc["execution"]["replans"][0]["path"]["trajectory"]
    assert second["t"][0] == pytest.approx(replan["time"]) and second["t"][-1] == pytest.approx(
        replan["time"] + plan[-1]["t"], abs=1e-3
    )
    assert data["execution"]["goalReached"] is True and data["execution"]["failureMark"] is None
    assert "executed in world 0" in data["title"]


def _bad(tmp_path, capsys, doc, *extra) -> str:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    page = tmp_path / "out.html"
    code, _, err = run_cli(capsys, "view", str(bad), str(page), *extra)
    assert code == 2 and not page.exists()
    assert len(err.strip().splitlines()) == 1
    return err


def test_a_malformed_execution_is_one_line_naming_the_field(execution, tmp_path, capsys):
    scene_file, _, doc = execution
    doc = json.loads(json.dumps(doc))
    doc["scene"]["path"] = scene_file
    broken = json.loads(json.dumps(doc))
    broken["execution"]["replans"][0]["before_edge"] = 7
    err = _bad(tmp_path, capsys, broken)
    assert "bad.json: execution.replans[0].before_edge" in err
    broken = json.loads(json.dumps(doc))
    broken["execution"]["replans"][0]["path"]["trajectory"][3]["robot"] = [1.0, 2.0]
    err = _bad(tmp_path, capsys, broken)
    assert "bad.json: execution.replans[0].path.trajectory[3].robot" in err
    broken = json.loads(json.dumps(doc))
    del broken["execution"]["goal_reached"]
    assert "bad.json: execution.goal_reached" in _bad(tmp_path, capsys, broken)
    broken = json.loads(json.dumps(doc))
    broken["execution"] = []
    assert "bad.json: execution: " in _bad(tmp_path, capsys, broken)
    broken = json.loads(json.dumps(doc))
    broken["execution"]["edges_executed"] = 3
    assert "bad.json: execution.edges_executed" in _bad(tmp_path, capsys, broken)
    other = tmp_path / "other.toml"
    other.write_text(scene_toml(krex_scene(goal=("box", (12.0, 6.0), 0.5))) + "[uncertainty]\n")
    err = _bad(tmp_path, capsys, doc, "--scene", str(other))
    assert "bad.json: scene.sha256" in err


# --- robustness ------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pushed(tmp_path_factory):
    """(path file, its document) of the straight push of the box to the goal, on a scene whose box may start
    up to metres off (so that many worlds miss it)."""
    folder = tmp_path_factory.mktemp("robust")
    scene_file = folder / "scene.toml"
    scene_file.write_text(scene_toml(krex_scene()) + "[uncertainty]\nobject_position = 0.6\n")
    scene = load_scene(str(scene_file))
    robot = make_robot(scene)
    start = start_configuration(scene, robot)
    import numpy as np

    actions = robot.push(np.random.default_rng(0), start[:3], 0, start[3:6], np.array([12.0, 5.0]), None)
    result = replay(scene, start, [actions], robot=robot)
    doc = path_document(
        scene, {"name": "hand-made"}, {}, True, [Edge(tuple(actions), result.edge_ends[0])], result, robot
    )
    path = folder / "path.json"
    write_path(doc, path)
    return path, json.loads(path.read_text())


def test_the_page_shows_the_success_rate_and_where_worlds_failed(pushed, tmp_path, capsys):
    path, _ = pushed
    report = tmp_path / "r.json"
    assert run_cli(capsys, "robustness", str(path), "--trials", "8", "--seed", "1", "--out", str(report))[0] == 0
    r = json.loads(report.read_text())
    page = tmp_path / "p.html"
    code, stdout, err = run_cli(capsys, "view", str(path), str(page), "--robustness", str(report))
    assert code == 0, err
    assert "robustness over 8 worlds" in stdout
    data = _embedded(page)["robustness"]
    assert (
        data["successes"] == r["successes"] and data["rate"] == r["success_rate"] and data["interval"] == r["interval"]
    )
    failed = [w for w in r["worlds"] if w.get("failure") == "goal"]
    assert failed, "some worlds miss the box"
    ends = sorted(tuple(round(v, 4) for v in w["objects"]["box"][:2]) for w in failed)
    assert sorted(tuple(m["point"]) for m in data["marks"] if m["kind"] == "goal") == ends


def _report(scene, worlds) -> dict:
    return {
        "format": "rearrange-robustness/1",
        "scene": {"name": scene.name, "path": scene.source, "sha256": scene.sha256},
        "trials": 2,
        "invalid_starts": 0,
        "valid_worlds": 2,
        "successes": 1,
        "success_rate": 0.5,
        "interval": [0.1, 0.9],
        "worlds": worlds,
    }


def test_a_robustness_report_that_does_not_fit_is_one_line_naming_the_field(pushed, execution, tmp_path, capsys):
    path, doc = pushed
    scene = load_scene(doc["scene"]["absolute_path"])
    invalid = {"world": 1, "success": False, "failure": "invalid", "reason": "robot hits an obstacle"}
    invalid |= {"action": 0, "action_type": "transit", "time": 1.0, "where": [3.0, 5.0]}

    def bad(report) -> str:
        file = tmp_path / "r.json"
        file.write_text(report if isinstance(report, str) else json.dumps(report))
        page = tmp_path / "p.html"
        code, _, err = run_cli(capsys, "view", str(path), str(page), "--robustness", str(file))
        assert code == 2 and not page.exists() and len(err.strip().splitlines()) == 1
        return err

    good = _report(scene, [{"world": 0, "success": True}, invalid])
    page = tmp_path / "good.html"
    assert run_cli(capsys, "view", str(path), str(page), "--robustness", str(tmp_path / "g.json"))[0] == 2
    (tmp_path / "g.json").write_text(json.dumps(good))
    assert run_cli(capsys, "view", str(path), str(page), "--robustness", str(tmp_path / "g.json"))[0] == 0
    (mark,) = _embedded(page)["robustness"]["marks"]
    assert mark["kind"] == "invalid" and mark["point"] == [3.0, 5.0]

    assert "r.json: not valid JSON" in bad("{")
    assert "r.json: format" in bad(good | {"format": "rearrange-path/1"})
    other = load_scene("krex-easy-1")
    assert "r.json: scene.sha256" in bad(good | {"scene": {"name": "x", "path": "x", "sha256": other.sha256}})
    assert "r.json: interval" in bad(good | {"interval": [0.9, 0.1]})
    # the path is a transit (action 0) and the push of the box (action 1): a transit failing as action 1 is
    # of another path
    assert "r.json: worlds[0].action_type" in bad(good | {"worlds": [invalid | {"action": 1}]})
    assert "r.json: worlds[1].action" in bad(
        good | {"worlds": [{"world": 0, "success": True}, invalid | {"action": 4}]}
    )
    assert "r.json: worlds[0].where" in bad(good | {"worlds": [invalid | {"where": [1]}]})
    _, exec_path, _ = execution
    code, _, err = run_cli(capsys, "view", exec_path, str(page), "--robustness", str(tmp_path / "g.json"))
    assert code == 2 and "--robustness" in err
