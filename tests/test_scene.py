"""The scene loader: one valid scene loads exactly; every kind of mistake is a one-line SceneError."""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import tomllib

import pytest

from conftest import krex_scene, scene_toml, wall
from rearrange.loader import load_scene, parse_scene
from rearrange.robots.krex import KRexSpec
from rearrange.scene import (
    Bounds,
    MovableObject,
    Obstacle,
    RigidBody,
    SceneError,
    bundled_scene_names,
    footprint_inside,
    footprints_overlap,
    resolve_scene_path,
)

BASE = scene_toml(
    krex_scene(
        name="krex-easy-1",
        description="Box in open floor; push it to the goal.",
        tags=("easy",),
        obstacles=(wall(9.0),),
    )
)

DELETE = object()  # an edit value meaning "remove this key"
BALL = {"name": "ball", "shape": "cylinder", "size": [0.3], "pose": [6.0, 8.0, 0.0]}
QUARTER = math.pi / 4


# --- helpers: edit the base document and write it back as TOML ----------------------------------------


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON string escapes are valid TOML basic-string escapes
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(value)


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def dump_toml(doc: dict) -> str:
    """Every top-level key as `key = value`, with inline tables and arrays (same parse as [[tables]])."""
    return "".join(f"{_toml_key(k)} = {_toml_value(v)}\n" for k, v in doc.items())


def edited(*edits: tuple[str, object]) -> dict:
    """The base document with each (dotted.path, value) applied; list indices are numbers in the path."""
    doc = tomllib.loads(BASE)
    for dotted, value in edits:
        *parents, last = [int(p) if p.isdigit() else p for p in dotted.split(".")]
        node = doc
        for key in parents:
            node = node[key]
        if value is DELETE:
            del node[last]
        elif isinstance(node, list) and last == len(node):
            node.append(copy.deepcopy(value))
        else:
            node[last] = copy.deepcopy(value)
    return doc


def write(tmp_path, text: str | bytes, name: str = "scene.toml"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def expect_error(path, field: str) -> SceneError:
    """Load `path`, expecting a SceneError on `field`; check the one-line `file: field: problem` form."""
    with pytest.raises(SceneError) as info:
        load_scene(str(path))
    err = info.value
    message = str(err)
    assert "\n" not in message and "\r" not in message
    assert err.field_path == field, message
    assert message.startswith(f"{path}: {field}: " if field else f"{path}: "), message
    return err


# --- the valid scene ------------------------------------------------------------------------------------


def test_valid_scene_loads_with_the_right_values(tmp_path):
    path = write(tmp_path, BASE)
    scene = load_scene(str(path))

    assert scene.name == "krex-easy-1"
    assert scene.description == "Box in open floor; push it to the goal."
    assert scene.tags == ("easy",)
    assert scene.bounds == Bounds(x=(0.0, 15.0), y=(0.0, 10.0))
    assert scene.robot == KRexSpec(pose=(2.0, 5.0, 0.0))
    assert (scene.robot.length, scene.robot.width, scene.robot.wheelbase) == (1.2, 0.8, 0.8)
    assert (scene.robot.max_steer, scene.robot.max_speed) == (0.6, 0.5)
    assert scene.objects == (MovableObject(name="box", shape="box", size=(0.5, 0.5), pose=(6.0, 5.0, 0.0), mass=10.0),)
    assert scene.obstacles == (Obstacle(name="wall", shape="box", size=(0.3, 4.0), pose=(9.0, 5.0, 0.0)),)
    assert (scene.goal.object, scene.goal.center, scene.goal.radius) == ("box", (12.0, 5.0), 0.5)
    assert scene.target_index == 0
    assert scene.source == str(path)
    assert scene.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()


def test_optional_keys_default_and_integers_become_floats(tmp_path):
    doc = edited(
        ("description", DELETE),
        ("tags", DELETE),
        ("obstacles", DELETE),
        ("objects.0.mass", DELETE),
        ("world.bounds", {"x": [0, 15], "y": [-10, 10]}),
        ("robot.pose", [2, 5, 0]),
        ("objects.0.size", [1, 1]),
        ("goal.radius", 1),
    )
    scene = load_scene(str(write(tmp_path, dump_toml(doc))))
    assert (scene.description, scene.tags, scene.obstacles) == ("", (), ())
    assert scene.objects[0].mass == 10.0
    values = [*scene.bounds.x, *scene.bounds.y, *scene.robot.pose, *scene.objects[0].size, scene.goal.radius]
    assert all(type(v) is float for v in values)
    assert scene.bounds.y == (-10.0, 10.0)


def test_robot_dimensions_are_read(tmp_path):
    doc = edited(
        ("robot.length", 2),
        ("robot.width", 1.0),
        ("robot.wheelbase", 1.5),
        ("robot.max_steer", 0.5),
        ("robot.max_speed", 1.25),
    )
    robot = load_scene(str(write(tmp_path, dump_toml(doc)))).robot
    assert (robot.length, robot.width, robot.wheelbase, robot.max_steer, robot.max_speed) == (2.0, 1.0, 1.5, 0.5, 1.25)


def test_parse_scene_takes_a_document_directly():
    scene = parse_scene(tomllib.loads(BASE))
    assert scene.source == "<memory>" and scene.sha256 == ""
    with pytest.raises(SceneError, match=r"^<memory>: goal\.radius: "):
        parse_scene(edited(("goal.radius", 0)))
    with pytest.raises(SceneError, match=r"^here\.toml: must be a table"):
        parse_scene(["not", "a", "table"], source="here.toml")  # type: ignore[arg-type]


VALID_EDGE_CASES = [
    pytest.param([("goal.center", [6.0, 5.0])], id="goal-already-reached"),
    pytest.param([("goal.center", [14.5, 9.5])], id="goal-disk-touches-bounds"),
    pytest.param(
        [("objects.1", {**BALL, "shape": "box", "size": [0.5, 0.5], "pose": [6.5, 5.0, 0.0]})], id="boxes-touch"
    ),
    pytest.param([("objects.0.pose", [8.6, 5.0, 0.0])], id="box-touches-wall"),
    pytest.param([("objects.0.pose", [14.75, 9.75, 0.0])], id="box-touches-bounds-corner"),
    pytest.param([("robot.pose", [0.6, 0.4, 0.0])], id="robot-touches-bounds-corner"),
    pytest.param([("robot.pose", [2.0, 0.45, 0.0])], id="robot-near-edge-along-its-width"),
    pytest.param(
        [("objects.1", {**BALL, "shape": "box", "size": [0.5, 0.5], "pose": [6.6, 5.6, QUARTER]})],
        id="rotated-boxes-aabbs-overlap-but-not-boxes",
    ),
    pytest.param([("objects.1", {**BALL, "size": [0.25], "pose": [6.45, 5.45, 0.0]})], id="circle-near-box-corner"),
    pytest.param(
        [("objects.0.shape", "cylinder"), ("objects.0.size", [0.3]), ("objects.1", {**BALL, "pose": [6.6, 5.0, 0.0]})],
        id="cylinders-touch",
    ),
    pytest.param(
        [("obstacles.1", {"name": "wall2", "shape": "box", "size": [0.3, 4.0], "pose": [9, 5, math.pi / 2]})],
        id="obstacles-may-cross",
    ),
    pytest.param([("objects", DELETE), ("objects", [BALL]), ("goal.object", "ball")], id="cylinder-target"),
]


@pytest.mark.parametrize("edits", VALID_EDGE_CASES)
def test_valid_edge_cases_load(tmp_path, edits):
    load_scene(str(write(tmp_path, dump_toml(edited(*edits)))))


# --- every kind of mistake -------------------------------------------------------------------------------


def case(edits, field, fragment, id):
    return pytest.param(edits if isinstance(edits, list) else [edits], field, fragment, id=id)


MISSING = [
    case((key, DELETE), field, "missing required key", f"missing-{field}")
    for key, field in [
        ("name", "name"),
        ("world", "world"),
        ("world.bounds", "world.bounds"),
        ("world.bounds.x", "world.bounds.x"),
        ("world.bounds.y", "world.bounds.y"),
        ("robot", "robot"),
        ("robot.type", "robot.type"),
        ("robot.pose", "robot.pose"),
        ("objects.0.name", "objects[0].name"),
        ("objects.0.shape", "objects[0].shape"),
        ("objects.0.size", "objects[0].size"),
        ("objects.0.pose", "objects[0].pose"),
        ("obstacles.0.name", "obstacles[0].name"),
        ("obstacles.0.shape", "obstacles[0].shape"),
        ("obstacles.0.size", "obstacles[0].size"),
        ("obstacles.0.pose", "obstacles[0].pose"),
        ("goal", "goal"),
        ("goal.object", "goal.object"),
        ("goal.center", "goal.center"),
        ("goal.radius", "goal.radius"),
    ]
]

UNKNOWN = [
    case(
        ("colour", "red"),
        "colour",
        "unknown key (known: name, description, tags, world, robot, objects, obstacles, goal, goals, keep_clear, uncertainty)",
        "top-level",
    ),
    case([("object", [BALL])], "object", "unknown key", "top-level-misspelt-objects"),
    case(("world.gravity", 9.81), "world.gravity", "unknown key (known: bounds)", "world"),
    case(("world.bounds.z", [0.0, 1.0]), "world.bounds.z", "unknown key (known: x, y)", "bounds"),
    case(
        ("robot.colour", "red"),
        "robot.colour",
        "unknown key (known: type, pose, length, width, wheelbase, max_steer, max_speed)",
        "robot",
    ),
    case(
        ("objects.0.colour", "red"), "objects[0].colour", "unknown key (known: name, shape, size, pose, mass)", "object"
    ),
    case(
        ("obstacles.0.mass", 5.0),
        "obstacles[0].mass",
        "unknown key (known: name, shape, size, pose)",
        "obstacle-has-no-mass",
    ),
    case(
        ("goal.tolerance", 0.1),
        "goal.tolerance",
        "unknown key (known: object, center, radius, region, yaw, yaw_tolerance)",
        "goal",
    ),
]

WRONG_TYPES = [
    case(("name", 3), "name", "must be a string, got 3", "name-number"),
    case(("name", ""), "name", "non-empty", "name-empty"),
    case(("name", "   "), "name", "non-empty", "name-blank"),
    case(("name", "a\nb"), "name", "control characters", "name-newline"),
    case(("description", 1), "description", "must be a string", "description-number"),
    case(("tags", "easy"), "tags", "must be a list of strings, got a string", "tags-string"),
    case(("tags", ["easy", 1]), "tags[1]", "must be a string", "tags-element"),
    case(("world", [1]), "world", "must be a table, got a list", "world-list"),
    case(("world.bounds", [0.0, 15.0]), "world.bounds", "must be a table", "bounds-list"),
    case(("world.bounds.x", "0..15"), "world.bounds.x", "must be a list of 2 numbers", "bounds-string"),
    case(("world.bounds.x", {"min": 0, "max": 15}), "world.bounds.x", "got a table", "bounds-x-table"),
    case(("world.bounds.x", [0.0]), "world.bounds.x", "must be a list of 2 numbers", "bounds-short"),
    case(("world.bounds.x", [0.0, 15.0, 20.0]), "world.bounds.x", "must be a list of 2", "bounds-long"),
    case(("world.bounds.x", [0.0, "15"]), "world.bounds.x[1]", "must be a number, got a string", "bounds-str"),
    case(("world.bounds.x", [True, 15.0]), "world.bounds.x[0]", "got a boolean", "bounds-bool"),
    case(("world.bounds.x", [15.0, 0.0]), "world.bounds.x", "min must be less than max", "bounds-reversed"),
    case(("world.bounds.y", [5, 5]), "world.bounds.y", "min must be less than max", "bounds-empty"),
    case(("world.bounds.y", [0.0, math.nan]), "world.bounds.y[1]", "finite", "bounds-nan"),
    case(("world.bounds.y", [-math.inf, 10.0]), "world.bounds.y[0]", "finite", "bounds-inf"),
    case(("world.bounds.x", [0.0, 1e5]), "world.bounds.x[1]", "magnitude", "bounds-absurd"),
    case(("robot", "krex"), "robot", "must be a table", "robot-string"),
    case(("robot.type", "pr2"), "robot.type", "unknown robot type 'pr2' (known: krex, herb, pusher)", "robot-type-pr2"),
    case(("robot.type", 1), "robot.type", "must be a string", "robot-type-number"),
    case(
        ("robot.pose", {"x": 2.0, "y": 5.0, "yaw": 0.0}),
        "robot.pose",
        "must be a list of 3 numbers",
        "robot-pose-table",
    ),
    case(("robot.pose", [2.0, 5.0]), "robot.pose", "must be a list of 3 numbers [x, y, yaw]", "robot-pose-short"),
    case(("robot.pose", [2.0, "5", 0.0]), "robot.pose[1]", "must be a number", "robot-pose-string"),
    case(("robot.pose", [2.0, 5.0, True]), "robot.pose[2]", "boolean", "robot-pose-bool"),
    case(("robot.pose", [2.0, 5.0, math.nan]), "robot.pose[2]", "finite", "robot-pose-nan"),
    case(("robot.pose", [20000, 5.0, 0.0]), "robot.pose[0]", "magnitude", "robot-pose-absurd"),
    case(("robot.length", 0), "robot.length", "must be positive", "robot-length-zero"),
    case(("robot.width", -0.8), "robot.width", "must be positive", "robot-width-negative"),
    case(("robot.wheelbase", "0.8"), "robot.wheelbase", "must be a number", "robot-wheelbase-string"),
    case(("robot.max_steer", 0.0), "robot.max_steer", "must be positive", "robot-max-steer-zero"),
    case(("robot.max_steer", 1.5), "robot.max_steer", "must be in (0, 1.5) rad", "robot-max-steer-too-big"),
    case(("robot.max_speed", math.inf), "robot.max_speed", "finite", "robot-max-speed-inf"),
    case(
        ("objects", {"name": "box"}), "objects", "must be a list of tables ([[objects]]), got a table", "objects-table"
    ),
    case(("objects", "box"), "objects", "must be a list of tables", "objects-string"),
    case(("objects", [1]), "objects[0]", "must be a table", "objects-element"),
    case(("obstacles", {"name": "wall"}), "obstacles", "must be a list of tables ([[obstacles]])", "obstacles-table"),
    case(("objects.0.name", ""), "objects[0].name", "non-empty", "object-name-empty"),
    case(("objects.0.name", 7), "objects[0].name", "must be a string", "object-name-number"),
    case(
        ("objects.0.shape", "sphere"),
        "objects[0].shape",
        "unknown shape 'sphere' (known: box, cylinder)",
        "object-shape-unknown",
    ),
    case(("objects.0.shape", ["box"]), "objects[0].shape", "must be a string", "object-shape-list"),
    case(("objects.0.size", [0.5]), "objects[0].size", "must be 2 positive numbers for a box", "box-size-short"),
    case(("objects.0.size", [0.5, 0.5, 0.5]), "objects[0].size", "must be 2 positive numbers", "box-size-long"),
    case(("objects.0.size", 0.5), "objects[0].size", "must be 2 positive numbers", "box-size-scalar"),
    case(("objects.0.size", [0.5, 0]), "objects[0].size", "must be 2 positive numbers for a box", "box-size-0"),
    case(("objects.0.size", [-0.5, 0.5]), "objects[0].size", "must be 2 positive numbers", "box-size-negative"),
    case(("objects.0.size", ["a", 0.5]), "objects[0].size[0]", "must be a number", "box-size-string"),
    case(("objects.0.size", [0.5, math.nan]), "objects[0].size[1]", "finite", "box-size-nan"),
    case(("objects.0.size", [2e4, 0.5]), "objects[0].size[0]", "magnitude", "box-size-absurd"),
    case(
        [("objects.0.shape", "cylinder")],
        "objects[0].size",
        "must be 1 positive number for a cylinder",
        "cylinder-size-box-like",
    ),
    case(
        [("objects.1", BALL), ("objects.1.size", [0.0])],
        "objects[1].size",
        "must be 1 positive number for a cylinder",
        "cylinder-size-zero",
    ),
    case(("objects.0.pose", [6.0, 5.0]), "objects[0].pose", "must be a list of 3 numbers", "object-pose-short"),
    case(("objects.0.pose", [6.0, 5.0, "0"]), "objects[0].pose[2]", "must be a number", "object-pose-string"),
    case(("objects.0.pose", [6.0, 5e4, 0.0]), "objects[0].pose[1]", "magnitude", "object-pose-absurd"),
    case(("objects.0.mass", 0), "objects[0].mass", "must be positive", "mass-zero"),
    case(("objects.0.mass", -1.0), "objects[0].mass", "must be positive", "mass-negative"),
    case(("objects.0.mass", True), "objects[0].mass", "must be a number, got a boolean (true)", "mass-bool"),
    case(("objects.0.mass", "10"), "objects[0].mass", "must be a number, got a string", "mass-string"),
    case(("obstacles.0.name", ""), "obstacles[0].name", "non-empty", "obstacle-name-empty"),
    case(("obstacles.0.shape", "triangle"), "obstacles[0].shape", "unknown shape 'triangle'", "obstacle-shape"),
    case(
        ("obstacles.0.size", [0.3, -4.0]),
        "obstacles[0].size",
        "must be 2 positive numbers for a box",
        "obstacle-size-negative",
    ),
    case(("goal", "box"), "goal", "must be a table", "goal-string"),
    case(("goal.object", 1), "goal.object", "must be a string", "goal-object-number"),
    case(("goal.center", [12.0]), "goal.center", "must be a list of 2 numbers [x, y]", "goal-center-short"),
    case(("goal.center", [12.0, "5"]), "goal.center[1]", "must be a number", "goal-center-string"),
    case(("goal.radius", "0.5"), "goal.radius", "must be a number", "goal-radius-string"),
]

NAMES_AND_GOAL = [
    case(
        ("obstacles.0.name", "box"),
        "obstacles[0].name",
        "duplicate name 'box' (also objects[0].name)",
        "duplicate-object-and-obstacle",
    ),
    case(
        [("objects.1", {**BALL, "name": "box"})],
        "objects[1].name",
        "duplicate name 'box' (also objects[0].name)",
        "duplicate-objects",
    ),
    case(
        [("obstacles.1", {"name": "wall", "shape": "box", "size": [0.3, 2.0], "pose": [12.0, 8.0, 0.0]})],
        "obstacles[1].name",
        "duplicate name 'wall' (also obstacles[0].name)",
        "duplicate-obstacles",
    ),
    case(
        ("goal.object", "ghost"), "goal.object", "no movable object named 'ghost' (objects: box)", "goal-unknown-object"
    ),
    case(("goal.object", "wall"), "goal.object", "'wall' is a static obstacle", "goal-names-obstacle"),
    case(("objects", []), "goal.object", "(objects: none)", "goal-without-objects"),
    case(("goal.radius", 0), "goal.radius", "must be positive", "goal-radius-zero"),
    case(("goal.radius", -0.5), "goal.radius", "must be positive", "goal-radius-negative"),
    case(("goal.center", [14.8, 5.0]), "goal.center", "not fully inside the world bounds", "goal-disk-right"),
    case(("goal.center", [12.0, 0.2]), "goal.center", "not fully inside the world bounds", "goal-disk-bottom"),
    case(("goal.center", [-12.0, 5.0]), "goal.center", "not fully inside the world bounds", "goal-center-out"),
    case(("goal.radius", 6.0), "goal.center", "not fully inside the world bounds", "goal-disk-too-big"),
]

OUT_OF_BOUNDS = [
    case(("robot.pose", [0.3, 5.0, 0.0]), "robot.pose", "outside the world bounds", "robot-left-edge"),
    case(("robot.pose", [-5.0, 5.0, 0.0]), "robot.pose", "outside the world bounds", "robot-outside"),
    case(("robot.pose", [2.0, 0.45, math.pi / 2]), "robot.pose", "outside the world bounds", "robot-rotated"),
    case(("robot.length", 4.5), "robot.pose", "outside the world bounds", "robot-too-long-for-pose"),
    case(("objects.0.pose", [14.9, 5.0, 0.0]), "objects[0].pose", "outside the world bounds", "box-right-edge"),
    case(("objects.0.pose", [6.0, 9.9, QUARTER]), "objects[0].pose", "outside the world bounds", "box-rotated"),
    case(
        [("objects.0.shape", "cylinder"), ("objects.0.size", [0.5]), ("objects.0.pose", [6.0, 0.4, 0.0])],
        "objects[0].pose",
        "outside the world bounds",
        "cylinder-bottom-edge",
    ),
    case(("obstacles.0.pose", [9.0, 8.5, 0.0]), "obstacles[0].pose", "outside the world bounds", "obstacle-top-edge"),
    case(
        ("obstacles.0.pose", [15.0, 5.0, 0.0]),
        "obstacles[0].pose",
        "outside the world bounds",
        "obstacle-straddles-edge",
    ),
]

OVERLAPS = [
    case(("robot.pose", [6.0, 5.0, 0.0]), "robot.pose", "overlaps object 'box' (objects[0])", "robot-on-box"),
    case(("robot.pose", [5.3, 5.0, 0.0]), "robot.pose", "overlaps object 'box' (objects[0])", "robot-nose-in-box"),
    case(("robot.pose", [8.5, 5.0, 0.0]), "robot.pose", "overlaps obstacle 'wall' (obstacles[0])", "robot-wall"),
    case(("robot.pose", [8.6, 5.0, math.pi / 2]), "robot.pose", "overlaps obstacle 'wall'", "robot-rotated-wall"),
    case(
        ("objects.0.pose", [9.0, 5.0, 0.0]), "objects[0].pose", "overlaps obstacle 'wall' (obstacles[0])", "box-in-wall"
    ),
    case(("objects.0.pose", [8.7, 5.0, 0.0]), "objects[0].pose", "overlaps obstacle 'wall'", "box-grazes-wall"),
    case(
        [("objects.1", {**BALL, "shape": "box", "size": [0.5, 0.5], "pose": [6.4, 5.0, 0.0]})],
        "objects[0].pose",
        "overlaps object 'ball' (objects[1])",
        "boxes",
    ),
    case(
        [("objects.1", {**BALL, "shape": "box", "size": [0.5, 0.5], "pose": [6.4, 5.4, QUARTER]})],
        "objects[0].pose",
        "overlaps object 'ball' (objects[1])",
        "rotated-boxes-sat",
    ),
    case(
        [("objects.1", {**BALL, "pose": [6.45, 5.45, 0.0]})],
        "objects[0].pose",
        "overlaps object 'ball'",
        "circle-on-box-corner",
    ),
    case(
        [("objects.1", {**BALL, "pose": [6.45, 5.0, 0.0]})],
        "objects[0].pose",
        "overlaps object 'ball'",
        "circle-on-box-side",
    ),
    case(
        [("objects.0.shape", "cylinder"), ("objects.0.size", [0.3]), ("objects.1", {**BALL, "pose": [6.5, 5, 0]})],
        "objects[0].pose",
        "overlaps object 'ball' (objects[1])",
        "cylinders",
    ),
    case(
        [("obstacles.1", {"name": "post", "shape": "cylinder", "size": [0.2], "pose": [2.5, 5.3, 0.0]})],
        "robot.pose",
        "overlaps obstacle 'post' (obstacles[1])",
        "robot-on-post",
    ),
]


@pytest.mark.parametrize(
    "edits, field, fragment", MISSING + UNKNOWN + WRONG_TYPES + NAMES_AND_GOAL + OUT_OF_BOUNDS + OVERLAPS
)
def test_bad_scene_is_a_one_line_error_naming_the_field(tmp_path, edits, field, fragment):
    path = write(tmp_path, dump_toml(edited(*edits)))
    err = expect_error(path, field)
    assert fragment in err.problem, str(err)


def test_unknown_key_with_odd_characters_stays_on_one_line(tmp_path):
    path = write(tmp_path, '"bad\\nkey" = 1\n' + BASE)
    err = expect_error(path, "'bad\\nkey'")
    assert "unknown key" in err.problem


def test_unreadable_files_are_scene_errors(tmp_path):
    err = expect_error(write(tmp_path, "name = \n" + BASE), "")
    assert "TOML syntax error" in err.problem
    err = expect_error(write(tmp_path, b'name = "\xff"\n', "binary.toml"), "")
    assert err.problem == "not UTF-8 text"
    missing = tmp_path / "missing.toml"
    with pytest.raises(SceneError, match=r"^\S*missing\.toml: no such file and no bundled scene"):
        load_scene(str(missing))


# --- geometry helpers ------------------------------------------------------------------------------------


def box(x, y, yaw=0.0, length=0.5, width=0.5):
    return RigidBody(name="b", shape="box", size=(length, width), pose=(x, y, yaw))


def disk(x, y, r=0.3):
    return RigidBody(name="c", shape="cylinder", size=(r,), pose=(x, y, 0.0))


@pytest.mark.parametrize(
    "a, b, overlap",
    [
        (box(0, 0), box(0.5, 0), False),  # edges touch exactly
        (box(0, 0), box(0.5 - 1e-10, 0), False),  # within the touching tolerance
        (box(0, 0), box(0.49, 0), True),
        (box(0, 0), box(0.6, 0.6, QUARTER), False),  # bounding boxes overlap, boxes do not
        (box(0, 0), box(0.4, 0.4, QUARTER), True),
        (box(0, 0, 0.3, length=2.0, width=0.1), box(0, 0, 1.8, length=2.0, width=0.1), True),  # crossed sticks
        (box(0, 0), disk(0.55, 0), False),
        (box(0, 0), disk(0.5, 0), True),
        (box(0, 0), disk(0.45, 0.45, 0.25), False),  # near the corner: closest point, not bounding box
        (box(0, 0), disk(0.45, 0.45, 0.3), True),
        (box(0, 0), disk(0.1, 0.1, 0.05), True),  # circle inside the box
        (disk(0, 0), disk(0.6, 0), False),
        (disk(0, 0), disk(0.59, 0), True),
    ],
)
def test_footprints_overlap(a, b, overlap):
    assert footprints_overlap(a, b) is overlap
    assert footprints_overlap(b, a) is overlap


def test_footprint_inside_and_robot_footprint():
    bounds = Bounds(x=(0.0, 10.0), y=(0.0, 5.0))
    assert footprint_inside(bounds, box(0.25, 0.25))
    assert not footprint_inside(bounds, box(0.25, 0.25, QUARTER))
    assert footprint_inside(bounds, disk(9.7, 4.7))
    assert not footprint_inside(bounds, disk(9.8, 2.0))

    car = KRexSpec(pose=(1.0, 2.0, 0.5), length=1.5, width=0.7).footprint()
    assert (car.shape, car.size, car.pose) == ("box", (1.5, 0.7), (1.0, 2.0, 0.5))


# --- bundled scenes ----------------------------------------------------------------------------------------

BUNDLED = bundled_scene_names()


def test_bundled_scene_names_are_sorted_stems():
    assert sorted(BUNDLED) == BUNDLED
    assert all(isinstance(n, str) and n and not n.endswith(".toml") for n in BUNDLED)


@pytest.mark.parametrize(
    "name", BUNDLED or [pytest.param(None, marks=pytest.mark.skip(reason="no bundled scenes yet"))]
)
def test_every_bundled_scene_loads_by_name(name):
    scene = load_scene(name)
    assert scene.sha256 == hashlib.sha256(resolve_scene_path(name).read_bytes()).hexdigest()
    assert all(g.object in scene.object_names() for g in scene.goals) and (scene.goals or scene.keep_clear)
