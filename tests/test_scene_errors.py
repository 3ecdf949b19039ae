"""Scene file mistakes of the keep-clear regions and the [uncertainty] table, each as its whole one-line error,
and where a loaded scene says it came from."""

from __future__ import annotations

import copy
import math
import pathlib

import pytest

from conftest import krex_scene, scene_toml
from rearrange.loader import load_scene, parse_scene
from rearrange.scene import SceneError
from test_goals import BASE

KEEP_CLEAR_KEYS = "center, radius, region, objects"
UNCERTAINTY_KEYS = "object_position, object_yaw, mass, friction, actuation"


def with_changes(**changes):
    doc = copy.deepcopy(BASE)
    doc.update(changes)
    return doc


def crate_goal(**changes):
    """BASE's goals with the crate's (goals[1]: a rectangle, yaw 0 +- 0.3) changed; None removes a key."""
    goal = {**BASE["goals"][1], **changes}
    return {"goals": [BASE["goals"][0], {k: v for k, v in goal.items() if v is not None}]}


def clear(**table):
    return {"keep_clear": [{"center": [9.0, 5.0], "radius": 1.0, **table}]}


@pytest.mark.parametrize(
    ("changes", "error"),
    [
        (clear(colour=1), f"keep_clear[0].colour: unknown key (known: {KEEP_CLEAR_KEYS})"),
        ({"keep_clear": [{"radius": 1.0}]}, "keep_clear[0].center: missing required key (or give a rectangle as `region`)"),
        (clear(objects=[]), "keep_clear[0].objects: must be a non-empty list of object names, got a list of 0 ([])"),
        (clear(objects="can"), "keep_clear[0].objects: must be a non-empty list of object names, got a string ('can')"),
        (clear(objects=["can", "can"]), "keep_clear[0].objects[1]: 'can' is listed twice"),
        (clear(objects=["can", "lamp"]), "keep_clear[0].objects[1]: no movable object named 'lamp' (objects: box, crate, can)"),
        (crate_goal(center=[12.0, 7.5]), "goals[1].center: give a disk (center, radius) or a rectangle (region), not both"),
        (crate_goal(radius=0.5), "goals[1].radius: give a disk (center, radius) or a rectangle (region), not both"),
        (crate_goal(region=3), "goals[1].region: must be a table like { x = [1.0, 3.0], y = [7.0, 9.0] }, got 3"),
        (crate_goal(region={"x": [11.0, 13.0]}), "goals[1].region.y: missing required key"),
        (crate_goal(region={"x": [11.0], "y": [7.0, 8.0]}),
         "goals[1].region.x: must be a list of 2 numbers [min, max], got a list of 1 ([11.0])"),
        (crate_goal(region={"x": [13.0, 11.0], "y": [7.0, 8.0]}), "goals[1].region.x: min must be less than max, got [13, 11]"),
        (crate_goal(region={"x": [11.0, 13.0], "y": [7.5, 7.5]}), "goals[1].region.y: min must be less than max, got [7.5, 7.5]"),
        (crate_goal(region={"x": [14.0, 16.0], "y": [7.0, 8.0]}), "goals[1].region: the rectangle is not fully inside the world bounds"),
        ({"goals": [{"object": "box", "radius": 0.5}]}, "goals[0].center: missing required key (or give a rectangle as `region`)"),
        ({"goal": {"object": "box", "center": [12.0, 2.5], "radius": 0.5}}, "goals: give [goal] (one goal) or [[goals]] (several), not both"),
        ({"goals": 3}, "goals: must be a list of tables ([[goals]]), got 3"),
        ({"goals": [BASE["goals"][0], BASE["goals"][0]]}, "goals[1].object: 'box' already has a goal (goals[0])"),
        ({"goals": [{"object": "box", "center": [9.0, 5.0], "radius": 0.3}], **clear(objects=["can", "box"])},
         "goals[0]: the goal region of 'box' lies inside keep_clear[0], which 'box' must leave"),
        ({"goals": [{"object": "box", "center": [9.0, 5.0], "radius": 0.3}], **clear()},
         "goals[0]: the goal region of 'box' lies inside keep_clear[0], which 'box' must leave"),
        ({"world": {"bounds": 3}}, "world.bounds: must be a table like { x = [0.0, 15.0], y = [0.0, 10.0] }, got 3"),
        ({"world": {"bounds": {"x": [0.0], "y": [0.0, 10.0]}}},
         "world.bounds.x: must be a list of 2 numbers [min, max], got a list of 1 ([0.0])"),
        ({"objects": [{**BASE["objects"][0], "pose": [6.0, 3.0]}]},
         "objects[0].pose: must be a list of 3 numbers [x, y, yaw], got a list of 2 ([6.0, 3.0])"),
        ({"colour": "red"}, "colour: unknown key (known: name, description, tags, world, robot, objects, obstacles, goal, "
         "goals, keep_clear, uncertainty)"),
        ({"goals": [], "keep_clear": []}, "goal: missing required key: a scene needs [goal], [[goals]] or [[keep_clear]]"),
        ({"keep_clear": 3}, "keep_clear: must be a list of tables ([[keep_clear]]), got 3"),
        (crate_goal(yaw_tolerance=-0.1), "goals[1].yaw_tolerance: must be positive, got -0.1"),
        (crate_goal(yaw_tolerance=math.pi), f"goals[1].yaw_tolerance: must be less than pi (any heading then holds), got {math.pi!r}"),
        (crate_goal(yaw="x"), "goals[1].yaw: must be a number, got a string ('x')"),
        (crate_goal(yaw_tolerance=None), "goals[1].yaw_tolerance: required with yaw (rad)"),
        (crate_goal(yaw=None), "goals[1].yaw_tolerance: given without yaw"),
        (crate_goal(yaw_tolerance=3.5), "goals[1].yaw_tolerance: must be less than pi (any heading then holds), got 3.5"),
        ({"uncertainty": 3}, "uncertainty: must be a table, got 3"),
        ({"uncertainty": {"wind": 1.0}}, f"uncertainty.wind: unknown key (known: {UNCERTAINTY_KEYS})"),
        ({"uncertainty": {"object_position": 1.5}}, "uncertainty.object_position: must be in [0, 1 m], got 1.5"),
        ({"uncertainty": {"object_position": -0.1}}, "uncertainty.object_position: must be in [0, 1 m], got -0.1"),
        ({"uncertainty": {"object_yaw": 3.2}}, "uncertainty.object_yaw: must be in [0, 3.14159 rad], got 3.2"),
        ({"uncertainty": {"mass": 1.0}}, "uncertainty.mass: must be in [0, 1), got 1.0"),
        ({"uncertainty": {"friction": 1}}, "uncertainty.friction: must be in [0, 1), got 1.0"),
        ({"uncertainty": {"actuation": "x"}}, "uncertainty.actuation: must be a number, got a string ('x')"),
    ],
)  # fmt: skip
def test_each_keep_clear_and_uncertainty_mistake_is_its_own_one_line_error(changes, error):
    with pytest.raises(SceneError) as caught:
        parse_scene(with_changes(**changes), source="s.toml")
    assert str(caught.value) == f"s.toml: {error}"


def test_a_document_that_is_not_a_table_and_a_scene_without_objects():
    with pytest.raises(SceneError) as caught:
        parse_scene(3, source="s.toml")  # type: ignore[arg-type]
    assert str(caught.value) == "s.toml: must be a table, got 3"
    doc = with_changes(keep_clear=[{"region": {"x": [8.0, 10.0], "y": [4.0, 6.0]}}])
    del doc["objects"], doc["goals"]
    scene = parse_scene(doc, source="s.toml")
    assert scene.objects == () and scene.goals == () and len(scene.keep_clear) == 1


def test_one_goal_given_as_a_table_is_named_goal_in_errors():
    doc = with_changes(goal={"object": "box", "center": [9.0, 5.0], "radius": 0.3}, **clear())
    del doc["goals"]
    with pytest.raises(SceneError) as caught:
        parse_scene(doc, source="s.toml")
    assert (
        str(caught.value) == "s.toml: goal: the goal region of 'box' lies inside keep_clear[0], which 'box' must leave"
    )
    doc["goal"] = {"object": "box", "center": [12.0, 2.5], "radius": 0.5}
    assert [g.object for g in parse_scene(doc, source="s.toml").goals] == ["box"]


def test_a_keep_clear_region_away_from_the_goals_of_its_objects_is_fine():
    doc = with_changes(**clear(objects=["box", "can"]))  # the box's goal disk (12, 2.5) lies outside it
    assert [k.objects for k in parse_scene(doc, source="s.toml").keep_clear] == [("box", "can")]


@pytest.mark.parametrize("length", [70, 80, 81])
def test_the_objects_a_goal_may_name_are_listed_up_to_80_characters(length):
    doc = copy.deepcopy(BASE)
    name = "n" * length
    doc["objects"] = [{**BASE["objects"][0], "name": name}]
    doc["goals"] = [BASE["goals"][0]]  # names "box", which is now called otherwise
    del doc["keep_clear"]
    shown = name if length <= 80 else name[:77] + "..."
    with pytest.raises(SceneError) as caught:
        parse_scene(doc, source="s.toml")
    assert str(caught.value) == f"s.toml: goals[0].object: no movable object named 'box' (objects: {shown})"


def test_uncertainty_limits_are_inclusive_only_for_positions_and_headings():
    doc = with_changes(uncertainty={"object_position": 1.0, "object_yaw": math.pi, "mass": 0.99, "friction": 0.0})
    u = parse_scene(doc, source="s.toml").uncertainty
    assert (u.object_position, u.object_yaw, u.mass, u.friction) == (1.0, math.pi, 0.99, 0.0)


def test_a_loaded_scene_names_its_source_and_a_file_its_path(tmp_path):
    assert load_scene("krex-easy-1").source == "krex-easy-1"  # a bundled scene by its name, valid anywhere
    path = tmp_path / "mine.toml"
    path.write_text(scene_toml(krex_scene(name="mine")))
    scene = load_scene(str(path))
    assert scene.source == str(path) and len(scene.sha256) == 64
    assert load_scene(f"{tmp_path}/./mine.toml").source == str(path)  # the path, tidied
    assert parse_scene(copy.deepcopy(BASE), source="s.toml").source == "s.toml"
    path.write_text(scene_toml(krex_scene(name="mine")).replace("radius = 0.5", "radius = -1"))
    with pytest.raises(SceneError) as caught:
        load_scene(str(path))
    assert str(caught.value).startswith(f"{path}: goal.radius: ")


def test_a_scene_file_that_cannot_be_read_is_a_one_line_error(tmp_path, monkeypatch):
    path = tmp_path / "locked.toml"
    path.write_text(scene_toml(krex_scene()))

    def refuse(self):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(pathlib.Path, "read_bytes", refuse)
    with pytest.raises(SceneError) as caught:
        load_scene(str(path))
    assert str(caught.value) == f"{path}: cannot read file (Permission denied)"
