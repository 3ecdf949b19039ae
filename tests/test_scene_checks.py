"""The scene module's field checks (`Checker`) and message helpers, each mistake as its whole one-line error, and
the errors of a scene's goal accessors."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import pytest

from conftest import krex_scene
from rearrange.scene import (
    Checker,
    Goal,
    KeepClear,
    Rectangle,
    SceneError,
    clip_text,
    describe_value,
    join_path,
    resolve_scene_path,
)

CHECK = Checker("room.toml")


def error_of(call, *args) -> str:
    with pytest.raises(SceneError) as caught:
        call(*args)
    return str(caught.value)


def test_a_scene_error_is_file_field_and_problem_on_one_line():
    err = SceneError("room.toml", "robot.pose", "must be a list")
    assert (err.source, err.field_path, err.problem) == ("room.toml", "robot.pose", "must be a list")
    assert str(err) == "room.toml: robot.pose: must be a list"
    assert str(SceneError("room.toml", "", "not UTF-8 text")) == "room.toml: not UTF-8 text"
    assert isinstance(err, ValueError)


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (True, "a boolean (true)"),
        (False, "a boolean (false)"),
        (3, "3"),
        (2.5, "2.5"),
        (10**70, "1" + "0" * 56 + "..."),
        ("ab", "a string ('ab')"),
        ([1, 2], "a list of 2 ([1, 2])"),
        ([], "a list of 0 ([])"),
        ({"x": 1}, "a table"),
        (None, "a NoneType (None)"),
        ((1,), "a tuple ((1,))"),
    ],
)
def test_describe_value_names_the_kind_and_shows_the_value(value, text):
    assert describe_value(value) == text


def test_clip_text_keeps_60_characters_and_cuts_longer_text_with_an_ellipsis():
    assert clip_text("a" * 60) == "a" * 60
    assert clip_text("a" * 61) == "a" * 57 + "..."
    assert clip_text("abcdef", limit=5) == "ab..."
    assert clip_text("abcde", limit=5) == "abcde"


@pytest.mark.parametrize(
    ("path", "key", "joined"),
    [
        ("robot", "pose", "robot.pose"),
        ("", "pose", "pose"),
        ("goals", "yaw_tolerance", "goals.yaw_tolerance"),
        ("goals", "keep-clear", "goals.keep-clear"),
        ("robot", "a b", "robot.'a b'"),
        ("robot", "", "robot.''"),
        ("robot", "x.y", "robot.'x.y'"),
        ("objects", 3, "objects.3"),
        ("robot", "k" * 70, "robot." + "k" * 70),  # a bare key is never cut
        ("robot", "k " * 35, "robot.'" + "k " * 28 + "..."),
    ],
)
def test_join_path_quotes_keys_that_are_not_bare(path, key, joined):
    assert join_path(path, key) == joined


def test_table_and_keys():
    assert CHECK.table("robot", {"a": 1}) == {"a": 1}
    assert error_of(CHECK.table, "robot", 3) == "room.toml: robot: must be a table, got 3"
    assert (
        error_of(CHECK.table, "robot", [1], " ([robot])")
        == "room.toml: robot: must be a table ([robot]), got a list of 1 ([1])"
    )
    known, required = ("type", "pose", "width"), ("type", "pose")
    CHECK.keys("robot", {"type": "krex", "pose": []}, known, required)
    assert error_of(CHECK.keys, "robot", {"pose": [], "colour": 1}, known, required) == (
        "room.toml: robot.colour: unknown key (known: type, pose, width)"
    )
    assert (
        error_of(CHECK.keys, "robot", {"type": "krex"}, known, required)
        == "room.toml: robot.pose: missing required key"
    )


def test_strings_and_names():
    assert CHECK.string("name", "") == ""
    assert error_of(CHECK.string, "name", 3) == "room.toml: name: must be a string, got 3"
    assert CHECK.name("name", " a ") == " a "
    assert error_of(CHECK.name, "name", " \t") == "room.toml: name: must be a non-empty string"
    assert error_of(CHECK.name, "name", ["a"]) == "room.toml: name: must be a string, got a list of 1 (['a'])"
    assert error_of(CHECK.name, "name", "a\nb") == "room.toml: name: must not contain control characters, got 'a\\nb'"


def test_numbers_are_finite_floats_of_sane_magnitude():
    value = CHECK.number("mass", 3)
    assert value == 3.0 and isinstance(value, float)
    assert CHECK.number("x", -1e4) == -1e4  # the largest magnitude is allowed
    assert CHECK.number("mass", 1e-3, positive=True) == 1e-3  # and the smallest positive value
    assert CHECK.number("x", -2.0) == -2.0
    errors = [
        (("x", True), "x: must be a number, got a boolean (true)"),
        (("x", "1"), "x: must be a number, got a string ('1')"),
        (("x", None), "x: must be a number, got a NoneType (None)"),
        (("x", math.nan), "x: must be a finite number, got nan"),
        (("x", -math.inf), "x: must be a finite number, got -inf"),
        (("x", 10000.5), "x: must be at most 10000 in magnitude, got 10000.5"),
        (("x", -20000), "x: must be at most 10000 in magnitude, got -20000"),
        (("mass", 0, True), "mass: must be positive, got 0"),
        (("mass", -0.5, True), "mass: must be positive, got -0.5"),
        (("mass", 0.0009, True), "mass: must be at least 0.001, got 0.0009"),
    ]
    for args, text in errors:
        assert error_of(CHECK.number, *args) == f"room.toml: {text}"


def test_lists_of_numbers_and_sizes():
    assert CHECK.numbers("pose", [1, 2.5, 0], 3, "[x, y, yaw]") == (1.0, 2.5, 0.0)
    assert error_of(CHECK.numbers, "pose", [1, 2], 3, "[x, y, yaw]") == (
        "room.toml: pose: must be a list of 3 numbers [x, y, yaw], got a list of 2 ([1, 2])"
    )
    assert error_of(CHECK.numbers, "pose", "1 2 3", 3, "[x, y, yaw]") == (
        "room.toml: pose: must be a list of 3 numbers [x, y, yaw], got a string ('1 2 3')"
    )
    assert error_of(CHECK.numbers, "pose", [1, "2", 3], 3, "[x, y, yaw]") == (
        "room.toml: pose[1]: must be a number, got a string ('2')"
    )
    assert CHECK.size("size", "box", [0.5, 2]) == (0.5, 2.0)
    assert CHECK.size("size", "cylinder", [0.001]) == (0.001,)
    box = "must be 2 positive numbers for a box ([length, width])"
    cylinder = "must be 1 positive number for a cylinder ([radius])"
    errors = [
        (("box", [0.5]), f"size: {box}, got a list of 1 ([0.5])"),
        (("box", 0.5), f"size: {box}, got 0.5"),
        (("box", [0.5, 0.0]), f"size: {box}, got a list of 2 ([0.5, 0.0])"),
        (("box", [-0.5, 0.5]), f"size: {box}, got a list of 2 ([-0.5, 0.5])"),
        (("box", [0.5, "a"]), "size[1]: must be a number, got a string ('a')"),
        (("box", [0.5, 0.0005]), "size: must be at least 0.001 m, got a list of 2 ([0.5, 0.0005])"),
        (("cylinder", [0.5, 0.5]), f"size: {cylinder}, got a list of 2 ([0.5, 0.5])"),
        (("cylinder", [-1]), f"size: {cylinder}, got a list of 1 ([-1])"),
    ]
    for (shape, value), text in errors:
        assert error_of(CHECK.size, "size", shape, value) == f"room.toml: {text}"


def test_a_scene_path_is_a_file_or_a_bundled_name(tmp_path):
    mine = tmp_path / "mine.toml"
    mine.write_text("")
    assert resolve_scene_path(str(mine)) == mine
    assert resolve_scene_path("krex-easy-1") == Path(str(resources.files("rearrange") / "scenes" / "krex-easy-1.toml"))
    folder = resources.files("rearrange") / "scenes"
    names = sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))
    assert error_of(resolve_scene_path, "nowhere") == (
        f"nowhere: no such file and no bundled scene of that name (bundled: {', '.join(names)})"
    )


def test_a_rectangle_goal_has_no_radius_and_a_scene_of_keep_clear_regions_no_goal():
    crate = Goal("crate", Rectangle((11.0, 13.0), (7.0, 8.0)))
    assert crate.center == (12.0, 7.5)
    with pytest.raises(AttributeError) as caught:
        _ = crate.radius
    assert str(caught.value) == "the goal of 'crate' is a rectangle, which has no radius"
    clear_only = krex_scene(name="clearing")
    clear_only = type(clear_only)(**{**clear_only.__dict__, "goals": (), "keep_clear": (KeepClear(crate.region),)})
    with pytest.raises(AttributeError) as caught:
        _ = clear_only.goal
    assert str(caught.value) == "scene 'clearing' has keep-clear regions only, no object goal"
    assert clear_only.target_index == 0
