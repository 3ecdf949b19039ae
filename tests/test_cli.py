"""The command line: exit codes, one-line errors, files written only when complete."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from conftest import interrupt_once_shown, krex_scene, run_cli, scene_toml, sealing_walls
from rearrange.scene import MovableObject

BAD_SCENE = scene_toml(krex_scene(objects=(MovableObject("box", "box", (0.5, -1.0), (6.0, 5.0, 0.0)),), name="bad"))


run = run_cli


def test_plan_replay_render_round_trip(tmp_path, capsys):
    path = tmp_path / "p.json"
    code, out, _ = run(
        capsys, "plan", "krex-easy-1", "--seed", "0", "--out", str(path), "--render", str(tmp_path / "p.png")
    )
    assert code == 0 and "solved" in out
    doc = json.loads(path.read_text())
    assert doc["solved"] is True
    assert {"solved", "scene", "planner", "stats", "actions", "trajectory"} <= doc.keys()
    assert doc["scene"]["name"] == "krex-easy-1" and len(doc["scene"]["sha256"]) == 64
    assert doc["planner"]["name"] == "hybrid" and doc["planner"]["seed"] == 0
    assert all(a["type"] in ("random", "transit", "push") for a in doc["actions"])
    times = [s["t"] for s in doc["trajectory"]]
    assert max(b - a for a, b in zip(times, times[1:])) <= 0.1 + 1e-9  # at least 10 Hz
    assert (tmp_path / "p.png").stat().st_size > 1000
    assert run(capsys, "replay", str(path))[0] == 0
    assert run(capsys, "render", str(path), str(tmp_path / "p.gif"))[0] == 0


def test_the_plan_does_not_depend_on_the_roll_out_threads(tmp_path, capsys):
    docs = []
    for threads in ("1", "2"):
        path = tmp_path / f"p{threads}.json"
        code, _, _ = run(
            capsys,
            "plan",
            "krex-easy-2",
            "--seed",
            "105285406",
            "--threads",
            threads,
            "--shortcut",
            "0",
            "--out",
            str(path),
        )
        assert code == 0
        docs.append(json.loads(path.read_text()))
    assert docs[0]["actions"] == docs[1]["actions"] and docs[0]["trajectory"] == docs[1]["trajectory"]
    assert docs[0]["stats"]["physics_steps"] == docs[1]["stats"]["physics_steps"]


def test_unsolved_plan_exits_1_and_still_writes_the_json(tmp_path, capsys):
    path = tmp_path / "p.json"
    code, _, _ = run(
        capsys, "plan", "krex-easy-3", "--planner", "robot-centric", "--max-iterations", "2", "--out", str(path)
    )
    assert code == 1
    doc = json.loads(path.read_text())
    assert doc["solved"] is False and doc["stats"]["iterations"] == 2


def test_plan_of_an_unsolvable_scene_returns_at_its_time_limit(tmp_path, capsys):
    # the box is sealed in by walls the car may not touch; the whole command (load, build, plan, write)
    # must end within max(5%, 0.5 s) of --time-limit
    scene = tmp_path / "sealed.toml"
    scene.write_text(scene_toml(krex_scene(obstacles=sealing_walls(), name="sealed")))
    path = tmp_path / "p.json"
    import rearrange.pipeline  # noqa: F401  (module imports are start-up, not the command's work)

    t0 = time.perf_counter()
    code, _, _ = run(capsys, "plan", str(scene), "--time-limit", "3", "--out", str(path))
    elapsed = time.perf_counter() - t0
    assert code == 1
    assert 3.0 <= elapsed <= 3.5
    assert json.loads(path.read_text())["stats"]["plan_time"] <= 3.5


def test_bad_scene_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_text(BAD_SCENE)
    out = tmp_path / "p.json"
    code, _, err = run(capsys, "plan", str(scene), "--out", str(out))
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "scene.toml: objects[0].size" in err
    assert not out.exists()
    assert run(capsys, "check", str(scene))[0] == 2


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["plan", "krex-easy-1", "--time-limit", "-5"], "--time-limit"),
        (["plan", "krex-easy-1", "--time-limit", "nan"], "--time-limit"),
        (["plan", "krex-easy-1", "--p-rand", "1.5"], "--p-rand"),
        (["plan", "krex-easy-1", "--k", "0"], "--k"),
        (["plan", "krex-easy-1", "--threads", "0"], "--threads"),
        (["plan", "krex-easy-1", "--out", "x.txt"], "--out"),
        (["plan", "no-such-scene"], "no-such-scene"),
    ],
)
def test_bad_arguments_exit_2_with_a_one_line_error(argv, flag, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert flag in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv, line",
    [
        (
            ["plan", "krex-easy-1", "--time-limit", "-5"],
            "rearrange plan: argument --time-limit: must be a positive number, got '-5'",
        ),
        (
            ["plan", "krex-easy-1", "--shortcut", "soon"],
            "rearrange plan: argument --shortcut: must be a number of seconds, got 'soon'",
        ),
        (["plan", "krex-easy-1", "--seed", "-1"], "rearrange plan: argument --seed: must be at least 0, got '-1'"),
        (["plan", "krex-easy-1", "--k", "two"], "rearrange plan: argument --k: must be a whole number, got 'two'"),
        (
            ["plan", "krex-easy-1", "--p-rand", "half"],
            "rearrange plan: argument --p-rand: must be a number, got 'half'",
        ),
        (["bench", "--trials", "0", "--db", "b.db"], "rearrange bench: argument --trials: must be at least 1, got '0'"),
        (
            ["experiment", "p-rand", "krex-easy-1", "--values", "0,1.5", "--db", "p.db", "--out", "o"],
            "rearrange experiment: --values: '1.5' is out of range (must be in [0, 1])",
        ),
        (
            ["experiment", "extension-distance", "krex-easy-1", "--k", "5,0", "--out", "o"],
            "rearrange experiment: --k: '0' is out of range (must be at least 1)",
        ),
    ],
)
def test_a_bad_flag_value_is_one_line_naming_the_flag_once(argv, line, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2 and err.strip() == line
    assert list(tmp_path.iterdir()) == []


def test_replay_rejects_a_path_of_another_scene_or_a_tampered_action(tmp_path, capsys):
    path = tmp_path / "p.json"
    assert run(capsys, "plan", "krex-easy-1", "--out", str(path))[0] == 0
    doc = json.loads(path.read_text())

    wrong_hash = dict(doc, scene=dict(doc["scene"], sha256="0" * 64))
    (tmp_path / "a.json").write_text(json.dumps(wrong_hash))
    code, _, err = run(capsys, "replay", str(tmp_path / "a.json"))
    assert code == 2 and "sha256" in err

    unknown = json.loads(json.dumps(doc))
    pushes = [a for a in unknown["actions"] if a["type"] == "push"]
    pushes[0]["object"] = "piano"
    (tmp_path / "b.json").write_text(json.dumps(unknown))
    code, _, err = run(capsys, "replay", str(tmp_path / "b.json"))
    assert code == 2 and "piano" in err

    shortened = json.loads(json.dumps(doc))
    shortened["actions"][-1]["steps"] = 5  # the box no longer reaches the goal
    (tmp_path / "c.json").write_text(json.dumps(shortened))
    assert run(capsys, "replay", str(tmp_path / "c.json"))[0] == 1

    (tmp_path / "d.json").write_text("{not json")
    code, _, err = run(capsys, "render", str(tmp_path / "d.json"), str(tmp_path / "d.png"))
    assert code == 2 and not (tmp_path / "d.png").exists()


def test_scenes_and_check_list_bundled_scenes(capsys):
    code, out, _ = run(capsys, "scenes")
    assert code == 0 and "krex-easy-1" in out
    code, out, _ = run(capsys, "check", "krex-easy-2")
    assert code == 0 and "3 objects" in out


def test_python_dash_m_entry_point():
    done = subprocess.run([sys.executable, "-m", "rearrange", "scenes"], capture_output=True, text=True)
    assert done.returncode == 0 and "krex-easy-1" in done.stdout


def test_ctrl_c_during_plan_writes_the_json_and_exits_130(tmp_path):
    out = tmp_path / "p.json"
    args = ["plan", "krex-difficult-1", "--planner", "object-centric", "--time-limit", "60", "--out", str(out)]
    code, seen = interrupt_once_shown(args, b"iterations", pause=0.5)
    assert b"iterations" in seen
    assert code == 130
    doc = json.loads(out.read_text())
    assert doc["solved"] is False and doc["stats"]["interrupted"] is True
    assert doc["stats"]["plan_time"] < 30


def test_export_mjcf_writes_a_model_mujoco_loads(tmp_path, capsys):
    import mujoco

    out = tmp_path / "scene.xml"
    assert run(capsys, "export-mjcf", "krex-easy-2", str(out))[0] == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nq == 3 + 3 * 3  # the car and three objects, planar joints each
    assert run(capsys, "export-mjcf", "krex-easy-2", str(tmp_path / "scene.txt"))[0] == 2


def test_render_3d_writes_frames_or_says_why_not(tmp_path):
    path = tmp_path / "p.json"
    subprocess.run(
        [sys.executable, "-m", "rearrange", "plan", "krex-easy-1", "--out", str(path)], check=True, capture_output=True
    )
    done = subprocess.run(
        [sys.executable, "-m", "rearrange", "render", str(path), str(tmp_path / "p.png"), "--3d"],
        capture_output=True,
        text=True,
    )
    if done.returncode == 0:
        from PIL import Image

        image = Image.open(tmp_path / "p.png")
        assert image.size == (640, 480) and len(image.convert("RGB").getcolors(1 << 20)) > 10
    else:  # no OpenGL backend on this machine: a clear one-line message, no file
        assert done.returncode == 1 and "OpenGL" in done.stderr and not (tmp_path / "p.png").exists()


def test_a_closed_pipe_is_not_a_traceback():
    done = subprocess.run(
        f"{sys.executable} -m rearrange check krex-easy-2 | head -c 1", shell=True, capture_output=True, text=True
    )
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize(("scene", "guided"), [("krex-hard-pocket", True), ("krex-easy-1", False)])
def test_plan_says_when_goal_samples_follow_the_way_round_the_obstacles(tmp_path, capsys, scene, guided):
    # the pocket's goal lies behind its back wall, a way round it several times the straight line; the easy
    # scene's box has a straight way to its goal
    args = ("plan", scene, "--max-iterations", "1", "--out", str(tmp_path / "p.json"))
    _, out, _ = run(capsys, *args)
    assert ("followed the goal object's way round the obstacles" in out) is guided
    _, out, _ = run(capsys, *args, "--route-detour", "0")
    assert "followed the goal object's way round the obstacles" in out  # wherever there is a way
