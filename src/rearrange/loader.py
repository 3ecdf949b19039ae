"""Scene files: TOML reading and validation into a `Scene`.

The loader validates the robot-free problem itself (bounds, bodies, goal, the start's footprints) and hands
the `[robot]` table to the module that `rearrange.robots` registers for its `type`, which validates its own
keys. Every problem raises `SceneError`, one line naming the file and the field.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import replace
from pathlib import Path
from typing import Any

from rearrange.robots import parse_robot_spec, robot_class
from rearrange.scene import (
    SHAPES,
    Bounds,
    Checker,
    Disk,
    Goal,
    KeepClear,
    MovableObject,
    Obstacle,
    Rectangle,
    Region,
    RigidBody,
    RobotSpec,
    Scene,
    SceneError,
    Uncertainty,
    clip_text,
    describe_value,
    footprint_inside,
    footprints_overlap,
    join_path,
    resolve_scene_path,
)

__all__ = ["load_scene", "parse_scene"]

_TOP_KEYS = (
    "name", "description", "tags", "world", "robot", "objects", "obstacles", "goal", "goals", "keep_clear",
    "uncertainty",
)  # fmt: skip
_TOP_REQUIRED = ("name", "world", "robot")
_BODY_KEYS = ("name", "shape", "size", "pose")
_OBJECT_KEYS = (*_BODY_KEYS, "mass")
_GOAL_KEYS = ("object", "center", "radius", "region", "yaw", "yaw_tolerance")
_KEEP_CLEAR_KEYS = ("center", "radius", "region", "objects")
# [uncertainty] keys and the largest value each may take: a standard deviation of more than a metre or half a
# turn is a typo, and a relative spread of 1 or more would make a mass, a resistance or a speed non-positive.
_UNCERTAINTY_LIMITS = {
    "object_position": (1.0, "m", True),
    "object_yaw": (math.pi, "rad", True),
    "mass": (1.0, "", False),
    "friction": (1.0, "", False),
    "actuation": (1.0, "", False),
}


def load_scene(name_or_path: str) -> Scene:
    """Read, validate and return a scene from a TOML file or a bundled scene name."""
    path = resolve_scene_path(name_or_path)
    bundled = not Path(name_or_path).is_file()
    source = path.name if bundled else str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SceneError(source, "", f"cannot read file ({exc.strerror})") from None
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise SceneError(source, "", "not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(source, "", f"TOML syntax error: {exc}") from None
    scene = parse_scene(doc, source=source)
    # A bundled scene is known by its name, which resolves on any machine; a user's file by its path.
    return replace(scene, source=name_or_path if bundled else str(path), sha256=hashlib.sha256(raw).hexdigest())


def parse_scene(doc: dict, source: str = "<memory>") -> Scene:
    """Validate a parsed TOML document and build the Scene. Raises SceneError."""
    check = Checker(source)
    check.table("", doc)
    check.keys("", doc, _TOP_KEYS, _TOP_REQUIRED)
    name = check.name("name", doc["name"])
    description = check.string("description", doc.get("description", ""))
    tags = doc.get("tags", [])
    if not isinstance(tags, list):
        check.fail("tags", f"must be a list of strings, got {describe_value(tags)}")
    tags = tuple(check.string(f"tags[{i}]", t) for i, t in enumerate(tags))

    bounds = _parse_bounds(check, doc["world"])
    robot = parse_robot_spec(check, doc["robot"])
    objects = tuple(
        _parse_body(check, "objects", i, t, movable=True)
        for i, t in enumerate(_table_list(check, "objects", doc.get("objects", [])))
    )
    obstacles = tuple(
        _parse_body(check, "obstacles", i, t, movable=False)
        for i, t in enumerate(_table_list(check, "obstacles", doc.get("obstacles", [])))
    )
    seen: dict[str, str] = {}  # one namespace for objects and obstacles: bodies are looked up by name
    for group, bodies in (("objects", objects), ("obstacles", obstacles)):
        for i, body in enumerate(bodies):
            path = f"{group}[{i}].name"
            if body.name in seen:
                check.fail(path, f"duplicate name {body.name!r} (also {seen[body.name]})")
            seen[body.name] = path
    goals, keep_clear = _parse_conditions(check, doc, objects, obstacles, bounds)

    _check_start(check, bounds, robot, objects, obstacles)
    uncertainty = _parse_uncertainty(check, doc.get("uncertainty", {}))
    return Scene(
        name=name,
        description=description,
        bounds=bounds,
        robot=robot,
        objects=objects,
        obstacles=obstacles,
        goals=goals,
        keep_clear=keep_clear,
        tags=tags,
        source=source,
        uncertainty=uncertainty,
    )


def _table_list(check: Checker, path: str, value: object) -> list[dict]:
    if not isinstance(value, list):
        check.fail(path, f"must be a list of tables ([[{path}]]), got {describe_value(value)}")
    return [check.table(f"{path}[{i}]", t) for i, t in enumerate(value)]


def _parse_bounds(check: Checker, world: object) -> Bounds:
    world = check.table("world", world)
    check.keys("world", world, ("bounds",), ("bounds",))
    table = check.table("world.bounds", world["bounds"], " like { x = [0.0, 15.0], y = [0.0, 10.0] }")
    check.keys("world.bounds", table, ("x", "y"), ("x", "y"))
    axes = {}
    for axis in ("x", "y"):
        path = f"world.bounds.{axis}"
        lo, hi = check.numbers(path, table[axis], 2, "[min, max]")
        if not lo < hi:
            check.fail(path, f"min must be less than max, got [{lo:g}, {hi:g}]")
        axes[axis] = (lo, hi)
    return Bounds(x=axes["x"], y=axes["y"])


def _parse_body(check: Checker, group: str, index: int, table: dict, movable: bool) -> Any:
    path = f"{group}[{index}]"
    known = _OBJECT_KEYS if movable else _BODY_KEYS
    check.keys(path, table, known, _BODY_KEYS)
    name = check.name(f"{path}.name", table["name"])
    shape = check.string(f"{path}.shape", table["shape"])
    if shape not in SHAPES:
        check.fail(f"{path}.shape", f"unknown shape {shape!r} (known: {', '.join(SHAPES)})")
    size = check.size(f"{path}.size", shape, table["size"])
    pose = check.numbers(f"{path}.pose", table["pose"], 3, "[x, y, yaw]")
    if not movable:
        return Obstacle(name=name, shape=shape, size=size, pose=(pose[0], pose[1], pose[2]))
    mass = check.number(f"{path}.mass", table.get("mass", 10.0), positive=True)
    return MovableObject(name=name, shape=shape, size=size, pose=(pose[0], pose[1], pose[2]), mass=mass)


def _parse_region(check: Checker, path: str, table: dict, bounds: Bounds) -> Region:
    """A disk (`center`, `radius`) or a rectangle (`region = { x = [x0, x1], y = [y0, y1] }`) inside the bounds."""
    if "region" in table:
        for key in ("center", "radius"):
            if key in table:
                check.fail(join_path(path, key), "give a disk (center, radius) or a rectangle (region), not both")
        rect = check.table(f"{path}.region", table["region"], " like { x = [1.0, 3.0], y = [7.0, 9.0] }")
        check.keys(f"{path}.region", rect, ("x", "y"), ("x", "y"))
        axes = []
        for axis in ("x", "y"):
            lo, hi = check.numbers(f"{path}.region.{axis}", rect[axis], 2, "[min, max]")
            if not lo < hi:
                check.fail(f"{path}.region.{axis}", f"min must be less than max, got [{lo:g}, {hi:g}]")
            axes.append((lo, hi))
        region: Region = Rectangle(axes[0], axes[1])
        if not region.inside(bounds):
            check.fail(f"{path}.region", "the rectangle is not fully inside the world bounds")
        return region
    for key in ("center", "radius"):
        if key not in table:
            check.fail(join_path(path, key), "missing required key (or give a rectangle as `region`)")
    cx, cy = check.numbers(f"{path}.center", table["center"], 2, "[x, y]")
    radius = check.number(f"{path}.radius", table["radius"], positive=True)
    region = Disk((cx, cy), radius)
    if not region.inside(bounds):
        check.fail(f"{path}.center", f"the disk (radius {radius:g}) is not fully inside the world bounds")
    return region


def _object_name(check: Checker, path: str, value: object, objects, obstacles) -> str:
    name = check.string(path, value)
    if name not in {o.name for o in objects}:
        if name in {o.name for o in obstacles}:
            check.fail(path, f"{name!r} is a static obstacle; a goal must name a movable object")
        known = clip_text(", ".join(o.name for o in objects), 80) or "none"
        check.fail(path, f"no movable object named {clip_text(repr(name))} (objects: {known})")
    return name


def _parse_goal(check: Checker, path: str, goal: object, objects, obstacles, bounds: Bounds) -> Goal:
    table = check.table(path, goal)
    check.keys(path, table, _GOAL_KEYS, ("object",))
    name = _object_name(check, f"{path}.object", table["object"], objects, obstacles)
    region = _parse_region(check, path, table, bounds)
    yaw = tolerance = None
    if "yaw" in table:
        yaw = check.number(f"{path}.yaw", table["yaw"])
        if "yaw_tolerance" not in table:
            check.fail(f"{path}.yaw_tolerance", "required with yaw (rad)")
    if "yaw_tolerance" in table:
        if yaw is None:
            check.fail(f"{path}.yaw_tolerance", "given without yaw")
        tolerance = check.number(f"{path}.yaw_tolerance", table["yaw_tolerance"], positive=True)
        if tolerance >= math.pi:
            check.fail(f"{path}.yaw_tolerance", f"must be less than pi (any heading then holds), got {tolerance!r}")
    return Goal(object=name, region=region, yaw=yaw, yaw_tolerance=tolerance)


def _parse_keep_clear(check: Checker, path: str, table: dict, objects, obstacles, bounds: Bounds) -> KeepClear:
    check.keys(path, table, _KEEP_CLEAR_KEYS, ())
    region = _parse_region(check, path, table, bounds)
    names: list[str] = []
    if "objects" in table:
        listed = table["objects"]
        if not isinstance(listed, list) or not listed:
            check.fail(f"{path}.objects", f"must be a non-empty list of object names, got {describe_value(listed)}")
        for i, item in enumerate(listed):
            name = _object_name(check, f"{path}.objects[{i}]", item, objects, obstacles)
            if name in names:
                check.fail(f"{path}.objects[{i}]", f"{name!r} is listed twice")
            names.append(name)
    return KeepClear(region=region, objects=tuple(names))


def _parse_conditions(
    check: Checker, doc: dict, objects, obstacles, bounds: Bounds
) -> tuple[tuple[Goal, ...], tuple[KeepClear, ...]]:
    """`[goal]` (one goal) or `[[goals]]`, and `[[keep_clear]]`; at least one condition in all."""
    if "goal" in doc and "goals" in doc:
        check.fail("goals", "give [goal] (one goal) or [[goals]] (several), not both")
    goals: tuple[Goal, ...]
    if "goal" in doc:
        goals = (_parse_goal(check, "goal", doc["goal"], objects, obstacles, bounds),)
    else:
        goals = tuple(
            _parse_goal(check, f"goals[{i}]", t, objects, obstacles, bounds)
            for i, t in enumerate(_table_list(check, "goals", doc.get("goals", [])))
        )
    clears = tuple(
        _parse_keep_clear(check, f"keep_clear[{i}]", t, objects, obstacles, bounds)
        for i, t in enumerate(_table_list(check, "keep_clear", doc.get("keep_clear", [])))
    )
    if not goals and not clears:
        check.fail("goal", "missing required key: a scene needs [goal], [[goals]] or [[keep_clear]]")
    where = "goal" if "goal" in doc else "goals"
    seen: dict[str, int] = {}
    for i, g in enumerate(goals):
        if g.object in seen:
            check.fail(f"{where}[{i}].object", f"{g.object!r} already has a goal (goals[{seen[g.object]}])")
        seen[g.object] = i
        for j, k in enumerate(clears):
            if (not k.objects or g.object in k.objects) and _region_within(g.region, k.region):
                check.fail(
                    f"{where}[{i}]" if where == "goals" else "goal",
                    f"the goal region of {g.object!r} lies inside keep_clear[{j}], which {g.object!r} must leave",
                )
    return goals, clears


def _region_within(inner: Region, outer: Region) -> bool:
    return inner.within(outer)


def _parse_uncertainty(check: Checker, table: object) -> Uncertainty:
    """The `[uncertainty]` table: every key optional (defaults in `Uncertainty`), each a number >= 0 below its
    limit (`_UNCERTAINTY_LIMITS`)."""
    table = check.table("uncertainty", table)
    check.keys("uncertainty", table, tuple(_UNCERTAINTY_LIMITS), ())
    values = {}
    for key, (limit, unit, inclusive) in _UNCERTAINTY_LIMITS.items():
        if key not in table:
            continue
        path = f"uncertainty.{key}"
        value = check.number(path, table[key])
        below = value <= limit if inclusive else value < limit
        if value < 0 or not below:
            bracket = "]" if inclusive else ")"
            check.fail(path, f"must be in [0, {limit:g}{' ' + unit if unit else ''}{bracket}, got {value!r}")
        values[key] = value
    return Uncertainty(**values)


def _check_start(
    check: Checker,
    bounds: Bounds,
    robot: RobotSpec,
    objects: tuple[MovableObject, ...],
    obstacles: tuple[Obstacle, ...],
) -> None:
    """Every footprint inside the bounds; robot and objects clear of each other and of the obstacles; then
    the robot module's own start checks.

    Obstacles may overlap one another (walls meeting at a corner, say). A robot without a footprint (the
    arm) is checked by its module alone.
    """
    cls = robot_class(robot.type)
    movers: list[tuple[str, RigidBody]] = [(f"objects[{i}]", o) for i, o in enumerate(objects)]
    footprint = cls.start_footprint(robot)
    if footprint is not None:
        movers.insert(0, ("robot", footprint))
    fixed: list[tuple[str, RigidBody]] = [(f"obstacles[{i}]", o) for i, o in enumerate(obstacles)]
    for label, body in movers + fixed:
        if not footprint_inside(bounds, body):
            check.fail(f"{label}.pose", "footprint extends outside the world bounds at the start")
    for i, (label, body) in enumerate(movers):
        for other_label, other in movers[i + 1 :] + fixed:
            if footprints_overlap(body, other):
                kind = "object" if other_label.startswith("objects") else "obstacle"
                check.fail(f"{label}.pose", f"footprint overlaps {kind} {other.name!r} ({other_label}) at the start")
    cls.check_start(check, robot, bounds)
