"""Path files that travel: a path planned from a scene file given by a relative path works from any folder."""

from __future__ import annotations

import json
import shutil

from conftest import krex_scene, run_cli, scene_toml


def _plan_in(folder, monkeypatch, capsys) -> None:
    """Plan my.toml (a box straight ahead of the car) from inside `folder`, by relative names only."""
    (folder / "my.toml").write_text(scene_toml(krex_scene(name="my-scene")))
    monkeypatch.chdir(folder)
    code, out, err = run_cli(capsys, "plan", "my.toml", "--seed", "0", "--quiet", "--out", "p.json")
    assert code == 0, err


def test_a_path_file_works_from_another_working_directory(tmp_path, monkeypatch, capsys):
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir()
    elsewhere.mkdir()
    _plan_in(work, monkeypatch, capsys)
    assert json.loads((work / "p.json").read_text())["scene"]["path"] == "my.toml"  # beside the path file
    monkeypatch.chdir(elsewhere)
    path = str(work / "p.json")
    assert run_cli(capsys, "replay", path)[0] == 0
    assert run_cli(capsys, "render", path, "p.png")[0] == 0
    assert run_cli(capsys, "view", path, "p.html")[0] == 0
    assert (elsewhere / "p.png").is_file() and (elsewhere / "p.html").is_file()


def test_a_folder_moved_with_its_scene_and_path_still_works(tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    _plan_in(work, monkeypatch, capsys)
    monkeypatch.chdir(tmp_path)
    shutil.move(work, tmp_path / "moved")
    assert run_cli(capsys, "replay", str(tmp_path / "moved" / "p.json"))[0] == 0


def test_a_moved_scene_is_found_with_scene_and_still_checked(tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"
    work.mkdir()
    _plan_in(work, monkeypatch, capsys)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenes").mkdir()
    moved = tmp_path / "scenes" / "renamed.toml"
    shutil.move(work / "my.toml", moved)
    path = str(work / "p.json")

    code, _, err = run_cli(capsys, "replay", path)
    assert code == 2 and "cannot find the scene 'my.toml'" in err and "--scene" in err
    assert len(err.strip().splitlines()) == 1
    assert run_cli(capsys, "replay", path, "--scene", str(moved))[0] == 0
    assert run_cli(capsys, "view", path, str(tmp_path / "v.html"), "--scene", str(moved))[0] == 0

    moved.write_text(moved.read_text().replace("radius = 0.5", "radius = 0.6"))  # no longer the planned scene
    code, _, err = run_cli(capsys, "render", path, str(tmp_path / "r.png"), "--scene", str(moved))
    assert code == 2 and "sha256" in err and not (tmp_path / "r.png").exists()
