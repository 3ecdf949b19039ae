"""The scene module's field checks (`Checker`) and message helpers, each mistake as its whole one-line error, and
the errors of a scene's goal accessors."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from conftest import krex_scene
from rearrange.scene import (
    Bounds,
    Checker,
    Disk,
    Goal,
    KeepClear,
    Rectangle,
    RigidBody,
    SceneError,
    Uncertainty,
    clip_text,
    describe_value,
    footprint_inside,
    footprints_overlap,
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
    with pytest.raises(SceneError) as caught:
        resolve_scene_path("nowhere")
    assert (caught.value.source, caught.value.field_path) == ("nowhere", "")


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


def test_a_disk_region_by_hand():
    disk = Disk((1.0, 2.0), 0.5)
    assert disk.contains(1.5, 2.0) and disk.contains(1.0, 1.5) and not disk.contains(1.51, 2.0)
    assert disk.contains(np.array([1.0, 1.0]), np.array([2.0, 2.6])).tolist() == [True, False]
    assert disk.gap(2.0, 2.0) == pytest.approx(0.5) and disk.gap(1.2, 2.0) == 0.0
    assert disk.depth(1.0, 2.0) == pytest.approx(0.5) and disk.depth(1.0, 1.7) == pytest.approx(0.2)
    assert disk.depth(3.0, 2.0) == 0.0
    bounds = Bounds((0.0, 2.0), (0.0, 3.0))
    assert disk.inside(bounds) and Disk((1.5, 2.5), 0.5).inside(bounds)  # touching two sides
    for centre in ((1.6, 2.0), (0.4, 2.0), (1.0, 2.6), (1.0, 0.4)):
        assert not Disk(centre, 0.5).inside(bounds), centre
    assert bounds.contains_disk(0.5, 0.5, 0.5) and not bounds.contains_disk(0.5, 0.49, 0.5)
    # within a disk: 0.2 off centre plus 0.5 reaches 0.7 exactly
    assert disk.within(Disk((1.2, 2.0), 0.7)) and not disk.within(Disk((1.3, 2.0), 0.7))
    assert not disk.within(Disk((1.0, 2.0), 0.49))
    assert disk.within(Disk((1.0, 2.25), 0.75)) and not disk.within(Disk((1.0, 2.5), 0.75))  # off along y
    # within a rectangle: touching all four sides, then past each one
    assert disk.within(Rectangle((0.5, 1.5), (1.5, 2.5)))
    for x, y in (
        ((0.51, 1.5), (1.5, 2.5)),
        ((0.5, 1.49), (1.5, 2.5)),
        ((0.5, 1.5), (1.51, 2.5)),
        ((0.5, 1.5), (1.5, 2.49)),
    ):
        assert not disk.within(Rectangle(x, y)), (x, y)


def test_disk_samples_fill_the_disk_uniformly():
    disk = Disk((1.0, 2.0), 0.5)
    rng = np.random.default_rng(2)
    points = np.array([disk.sample(rng) for _ in range(2000)])
    r = np.hypot(points[:, 0] - 1.0, points[:, 1] - 2.0)
    assert r.max() <= 0.5
    # half the area lies within 0.5 / sqrt 2, and half on each side of each axis (5 sigma of 1000 is 0.056)
    assert abs(np.mean(r < 0.5 / math.sqrt(2)) - 0.5) < 0.06
    assert abs(np.mean(points[:, 0] > 1.0) - 0.5) < 0.06 and abs(np.mean(points[:, 1] > 2.0) - 0.5) < 0.06


def test_a_rectangle_region_by_hand():
    rect = Rectangle((0.0, 2.0), (1.0, 4.0))
    assert rect.center == (1.0, 2.5) and rect.size == (2.0, 3.0)
    assert rect.corners() == [(0.0, 1.0), (2.0, 1.0), (2.0, 4.0), (0.0, 4.0)]
    assert rect.contains(0.0, 1.0) and rect.contains(2.0, 4.0)
    for x, y in ((-0.01, 2.0), (2.01, 2.0), (1.0, 0.99), (1.0, 4.01)):
        assert not rect.contains(x, y), (x, y)
    assert rect.gap(3.0, 5.0) == pytest.approx(math.sqrt(2)) and rect.gap(-1.0, 2.0) == pytest.approx(1.0)
    assert rect.gap(1.0, 0.5) == pytest.approx(0.5) and rect.gap(1.0, 2.0) == 0.0
    assert rect.depth(0.5, 2.0) == pytest.approx(0.5) and rect.depth(1.0, 1.25) == pytest.approx(0.25)
    assert rect.depth(1.75, 2.0) == pytest.approx(0.25) and rect.depth(1.0, 3.5) == pytest.approx(0.5)
    assert rect.depth(3.0, 2.0) == 0.0
    assert Rectangle((1.0, 3.0), (1.0, 4.0)).depth(1.5, 2.5) == pytest.approx(0.5)  # nearest the left side
    assert rect.inside(Bounds((0.0, 2.0), (1.0, 4.0)))
    for x, y in (
        ((0.01, 2.0), (1.0, 4.0)),
        ((0.0, 1.99), (1.0, 4.0)),
        ((0.0, 2.0), (1.01, 4.0)),
        ((0.0, 2.0), (1.0, 3.99)),
    ):
        assert not rect.inside(Bounds(x, y)), (x, y)
        assert not rect.within(Rectangle(x, y)), (x, y)
    assert rect.within(Rectangle((0.0, 2.0), (1.0, 4.0)))
    # within a disk: every corner in it; the corners lie hypot(1, 1.5) from the centre
    reach = math.hypot(1.0, 1.5)
    assert rect.within(Disk((1.0, 2.5), reach)) and not rect.within(Disk((1.0, 2.5), reach - 1e-6))
    assert not rect.within(Disk((1.1, 2.5), reach))
    rng = np.random.default_rng(0)
    points = np.array([rect.sample(rng) for _ in range(400)])
    assert points[:, 0].min() >= 0.0 and points[:, 0].max() <= 2.0 and points[:, 1].min() >= 1.0
    assert points[:, 1].max() <= 4.0 and abs(np.mean(points[:, 0] > 1.0) - 0.5) < 0.13
    assert all(type(v) is float for v in rect.sample(rng))


def test_half_extents_of_turned_boxes_and_cylinders():
    box = RigidBody("b", "box", (2.0, 1.0), (0.0, 0.0, math.pi / 2))
    assert box.half_extents() == pytest.approx((0.5, 1.0))
    assert box.half_extents(0.0) == pytest.approx((1.0, 0.5))
    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    assert box.half_extents(-math.pi / 6) == pytest.approx((c * 1.0 + s * 0.5, s * 1.0 + c * 0.5))
    assert RigidBody("c", "cylinder", (0.3,), (0.0, 0.0, 1.0)).half_extents(0.5) == (0.3, 0.3)


def test_the_goal_of_the_paper_and_no_uncertainty():
    goal = Goal.disk("box", (1, 2), 1)
    assert goal == Goal("box", Disk((1.0, 2.0), 1.0)) and goal.radius == 1.0
    assert all(type(v) is float for v in (*goal.region.center, goal.region.radius))
    none = Uncertainty.none()
    assert (none.object_position, none.object_yaw, none.mass, none.friction, none.actuation) == (0.0,) * 5


def test_a_circle_against_a_turned_box_is_measured_in_the_boxs_frame():
    # a 2 x 0.5 box turned 30 degrees; circles of radius 0.2 placed by their coordinates in the box's frame
    yaw = math.pi / 6
    box = RigidBody("b", "box", (2.0, 0.5), (0.0, 0.0, yaw))

    def circle(along, across):
        x = math.cos(yaw) * along - math.sin(yaw) * across
        y = math.sin(yaw) * along + math.cos(yaw) * across
        return RigidBody("c", "cylinder", (0.2,), (x, y, 0.0))

    assert footprints_overlap(box, circle(1.15, 0.0))  # 0.15 past the end
    assert not footprints_overlap(box, circle(1.3, 0.0))  # 0.3 past it
    assert footprints_overlap(box, circle(0.0, 0.4))  # 0.15 beside the long side
    assert not footprints_overlap(box, circle(0.0, 0.5))  # 0.25 beside it
    assert not footprints_overlap(box, circle(0.0, -0.5)) and not footprints_overlap(circle(-1.3, 0.0), box)
    # touching is never an overlap, not even with no tolerance
    flat = RigidBody("b", "box", (2.0, 0.5), (0.0, 0.0, 0.0))
    assert not footprints_overlap(flat, RigidBody("c", "cylinder", (0.25,), (1.25, 0.0, 0.0)), tol=0.0)
    assert footprints_overlap(flat, RigidBody("c", "cylinder", (0.25,), (1.2, 0.0, 0.0)), tol=0.0)


def test_boxes_and_cylinders_touching_do_not_overlap_even_with_no_tolerance():
    square = RigidBody("a", "box", (1.0, 1.0), (0.0, 0.0, 0.0))
    assert not footprints_overlap(square, RigidBody("b", "box", (1.0, 1.0), (1.0, 0.0, 0.0)), tol=0.0)
    assert footprints_overlap(square, RigidBody("b", "box", (1.0, 1.0), (0.75, 0.0, 0.0)), tol=0.0)
    can = RigidBody("c", "cylinder", (0.5,), (0.0, 0.0, 0.0))
    assert not footprints_overlap(can, RigidBody("d", "cylinder", (0.25,), (0.75, 0.0, 0.0)), tol=0.0)
    assert footprints_overlap(can, RigidBody("d", "cylinder", (0.25,), (0.7, 0.0, 0.0)), tol=0.0)
    # a 2 x 0.2 stick along the diagonal and a 0.2 square on that diagonal at (0.6, 0.6) overlap; the
    # square at (0.6, -0.6), across the diagonal, does not
    stick = RigidBody("s", "box", (2.0, 0.2), (0.0, 0.0, math.pi / 4))
    assert footprints_overlap(stick, RigidBody("q", "box", (0.2, 0.2), (0.6, 0.6, 0.0)))
    assert not footprints_overlap(stick, RigidBody("q", "box", (0.2, 0.2), (0.6, -0.6, 0.0)))


def test_a_footprint_touching_the_bounds_is_inside_even_with_no_tolerance():
    bounds = Bounds((0.0, 4.0), (0.0, 2.0))
    for pose in ((0.5, 1.0, 0.0), (3.5, 1.0, 0.0), (2.0, 0.25, 0.0), (2.0, 1.75, 0.0)):
        assert footprint_inside(bounds, RigidBody("b", "box", (1.0, 0.5), pose), tol=0.0), pose
    for pose in ((0.49, 1.0, 0.0), (3.51, 1.0, 0.0), (2.0, 0.24, 0.0), (2.0, 1.76, 0.0)):
        assert not footprint_inside(bounds, RigidBody("b", "box", (1.0, 0.5), pose), tol=0.0), pose
