"""The declarative rearrangement problem: frozen dataclasses and the TOML loader.

A scene names the world bounds, one robot, the movable objects, the static obstacles and the goal
(one object whose centre must end inside a disk). `load_scene` validates everything a person could get
wrong and raises `SceneError` whose message is one line naming the file and the field.
"""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import NoReturn

__all__ = [
    "ROBOT_TYPES",
    "SHAPES",
    "Bounds",
    "Goal",
    "MovableObject",
    "Obstacle",
    "RigidBody",
    "RobotSpec",
    "Scene",
    "SceneError",
    "bundled_scene_names",
    "footprint_inside",
    "footprints_overlap",
    "load_scene",
    "parse_scene",
    "resolve_scene_path",
    "robot_footprint",
]


class SceneError(ValueError):
    """A malformed or impossible scene. `str(err)` is one line: `file: field: problem`."""

    def __init__(self, source: str, field_path: str, problem: str):
        self.source = source
        self.field_path = field_path
        self.problem = problem
        where = f"{source}: {field_path}" if field_path else source
        super().__init__(f"{where}: {problem}")


@dataclass(frozen=True)
class Bounds:
    """Axis-aligned world region (metres); every footprint must stay inside it."""

    x: tuple[float, float]
    y: tuple[float, float]

    def contains_disk(self, cx: float, cy: float, r: float) -> bool:
        """True if the disk lies fully inside the bounds."""
        return self.x[0] + r <= cx <= self.x[1] - r and self.y[0] + r <= cy <= self.y[1] - r


@dataclass(frozen=True)
class RigidBody:
    """A planar rigid body: `shape` "box" (size = (length, width)) or "cylinder" (size = (radius,))."""

    name: str
    shape: str
    size: tuple[float, ...]
    pose: tuple[float, float, float]  # x, y, yaw (rad)

    def half_extents(self, yaw: float | None = None) -> tuple[float, float]:
        """Half widths of the axis-aligned box around the footprint at `yaw` (default: its own)."""
        if self.shape == "cylinder":
            return self.size[0], self.size[0]
        a = self.pose[2] if yaw is None else yaw
        c, s = abs(math.cos(a)), abs(math.sin(a))
        hl, hw = self.size[0] / 2, self.size[1] / 2
        return c * hl + s * hw, s * hl + c * hw


@dataclass(frozen=True)
class Obstacle(RigidBody):
    """A static obstacle: the robot may never touch it."""


@dataclass(frozen=True)
class MovableObject(RigidBody):
    """A movable object, pushed quasistatically."""

    mass: float = 10.0


@dataclass(frozen=True)
class RobotSpec:
    """The robot: `type` selects a module in `rearrange.robots`; the rest are its parameters.

    For "krex": pose = (x, y, yaw) and the car's dimensions. Robots that need other parameters read them
    from `params` (the remaining keys of the `[robot]` table, already validated by the robot module).
    For "herb": pose = the 7 start joint angles (the `joints` key) and params = {"base": (x, y, yaw),
    "table_height": m, "plane_height": m}, defaults filled in.
    """

    type: str
    pose: tuple[float, ...]
    length: float = 1.2
    width: float = 0.8
    wheelbase: float = 0.8
    max_steer: float = 0.6
    max_speed: float = 0.5
    params: dict = field(default_factory=dict, compare=False, hash=False)

    @property
    def turning_radius(self) -> float:
        """Minimum turning radius of the bicycle model, wheelbase / tan(max_steer)."""
        return self.wheelbase / math.tan(self.max_steer)


@dataclass(frozen=True)
class Goal:
    """The target object's centre must end inside the disk (center, radius)."""

    object: str
    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class Scene:
    """A whole problem. `source` is the file it came from and `sha256` that file's hash."""

    name: str
    description: str
    bounds: Bounds
    robot: RobotSpec
    objects: tuple[MovableObject, ...]
    obstacles: tuple[Obstacle, ...]
    goal: Goal
    tags: tuple[str, ...] = ()
    source: str = "<memory>"
    sha256: str = ""

    @property
    def target_index(self) -> int:
        """Index of the goal's object in `objects`."""
        return next(i for i, o in enumerate(self.objects) if o.name == self.goal.object)

    def object_names(self) -> list[str]:
        return [o.name for o in self.objects]


def bundled_scene_names() -> list[str]:
    """Names of the scenes shipped inside the package, sorted."""
    folder = resources.files("rearrange") / "scenes"
    if not folder.is_dir():  # git keeps no empty folders, so a fresh clone may lack it
        return []
    return sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml"))


def resolve_scene_path(name_or_path: str) -> Path:
    """A path as given if it exists, else the bundled scene of that name; `SceneError` if neither."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    bundled = resources.files("rearrange") / "scenes" / f"{name_or_path}.toml"
    if bundled.is_file():
        return Path(str(bundled))
    raise SceneError(
        name_or_path,
        "",
        f"no such file and no bundled scene of that name (bundled: {', '.join(bundled_scene_names())})",
    )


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


# --- geometry of footprints ----------------------------------------------------------------------------

TOUCH_TOLERANCE = 1e-9  # footprints may touch (or interpenetrate by up to this much) without overlapping


def robot_footprint(spec: RobotSpec) -> RigidBody:
    """The car's footprint: a length x width box centred at its pose and rotated by its yaw."""
    x, y, yaw = spec.pose[:3]
    return RigidBody(name="robot", shape="box", size=(spec.length, spec.width), pose=(x, y, yaw))


def footprint_inside(bounds: Bounds, body: RigidBody, tol: float = TOUCH_TOLERANCE) -> bool:
    """True if the body's footprint lies inside the bounds (touching the edge is allowed)."""
    # A rotated rectangle lies inside an axis-aligned box exactly when its bounding box does.
    hx, hy = body.half_extents()
    x, y = body.pose[0], body.pose[1]
    return (
        bounds.x[0] - tol <= x - hx
        and x + hx <= bounds.x[1] + tol
        and bounds.y[0] - tol <= y - hy
        and y + hy <= bounds.y[1] + tol
    )


def footprints_overlap(a: RigidBody, b: RigidBody, tol: float = TOUCH_TOLERANCE) -> bool:
    """True if two footprints interpenetrate by more than `tol`; merely touching is not an overlap."""
    a_round, b_round = a.shape == "cylinder", b.shape == "cylinder"
    if a_round and b_round:
        gap = math.hypot(b.pose[0] - a.pose[0], b.pose[1] - a.pose[1])
        return a.size[0] + b.size[0] - gap > tol
    if a_round:
        a, b = b, a
    if b.shape == "cylinder":
        return _box_circle_overlap(a, b, tol)
    return _boxes_overlap(a, b, tol)


def _box_circle_overlap(box: RigidBody, circle: RigidBody, tol: float) -> bool:
    """Closest point of the box to the circle's centre, worked out in the box's frame."""
    c, s = math.cos(box.pose[2]), math.sin(box.pose[2])
    dx, dy = circle.pose[0] - box.pose[0], circle.pose[1] - box.pose[1]
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    hl, hw = box.size[0] / 2, box.size[1] / 2
    qx, qy = min(max(lx, -hl), hl), min(max(ly, -hw), hw)
    return circle.size[0] - math.hypot(lx - qx, ly - qy) > tol


def _boxes_overlap(a: RigidBody, b: RigidBody, tol: float) -> bool:
    """Separating axis theorem: two rectangles are disjoint iff one of their 4 edge normals separates them."""
    frames = []
    for box in (a, b):
        c, s = math.cos(box.pose[2]), math.sin(box.pose[2])
        frames.append(((c, s), (-s, c), box.size[0] / 2, box.size[1] / 2))
    dx, dy = b.pose[0] - a.pose[0], b.pose[1] - a.pose[1]
    for u, v, _, _ in frames:
        for nx, ny in (u, v):
            reach = sum(
                hl * abs(fu[0] * nx + fu[1] * ny) + hw * abs(fv[0] * nx + fv[1] * ny) for fu, fv, hl, hw in frames
            )
            if reach - abs(dx * nx + dy * ny) <= tol:
                return False
    return True


# --- validation -------------------------------------------------------------------------------------------

ROBOT_TYPES = ("krex", "herb")
SHAPES = ("box", "cylinder")
MAX_MAGNITUDE = 1e4  # metres (or kg, rad, ...): anything larger is a typo, not a scene
MIN_POSITIVE = 1e-3  # 1 mm, 1 g: smaller sizes and masses are typos, and MuJoCo cannot simulate them

_TOP_KEYS = ("name", "description", "tags", "world", "robot", "objects", "obstacles", "goal")
_TOP_REQUIRED = ("name", "world", "robot", "goal")
_KREX_KEYS = ("type", "pose", "length", "width", "wheelbase", "max_steer", "max_speed")
_KREX_MAX_STEER = 1.5  # rad, exclusive; tan() blows up towards pi/2
_HERB_KEYS = ("type", "joints", "base", "table_height", "plane_height")
_HERB_PLANE_TOLERANCE = 5e-3  # m (and rad of tilt): how far off its plane the start EE may be
_BODY_KEYS = ("name", "shape", "size", "pose")
_OBJECT_KEYS = _BODY_KEYS + ("mass",)
_GOAL_KEYS = ("object", "center", "radius")
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def _join(path: str, key: object) -> str:
    """`path.key`, quoting keys that are not bare TOML keys so the path stays one readable line."""
    text = key if isinstance(key, str) and _BARE_KEY.fullmatch(key) else _clip(repr(key))
    return f"{path}.{text}" if path else text


def _clip(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _describe(value: object) -> str:
    """A short, one-line description of a TOML value for error messages."""
    if isinstance(value, bool):
        return f"a boolean ({'true' if value else 'false'})"
    if isinstance(value, (int, float)):
        return _clip(repr(value))
    if isinstance(value, str):
        return f"a string ({_clip(repr(value))})"
    if isinstance(value, list):
        return f"a list of {len(value)} ({_clip(repr(value))})"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__} ({_clip(repr(value))})"


class _Checker:
    """Field-level checks that raise `SceneError` naming `source` and the field's path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, problem: str) -> NoReturn:
        raise SceneError(self.source, path, problem)

    def table(self, path: str, value: object, hint: str = "") -> dict:
        if not isinstance(value, dict):
            self.fail(path, f"must be a table{hint}, got {_describe(value)}")
        return value

    def keys(self, path: str, table: dict, known: tuple[str, ...], required: tuple[str, ...]) -> None:
        # Unknown keys first: a misspelt key is reported as itself, not as the required key it misses.
        for key in table:
            if key not in known:
                self.fail(_join(path, key), f"unknown key (known: {', '.join(known)})")
        for key in required:
            if key not in table:
                self.fail(_join(path, key), "missing required key")

    def string(self, path: str, value: object) -> str:
        if not isinstance(value, str):
            self.fail(path, f"must be a string, got {_describe(value)}")
        return value

    def name(self, path: str, value: object) -> str:
        text = self.string(path, value)
        if not text.strip():
            self.fail(path, "must be a non-empty string")
        if not text.isprintable():
            self.fail(path, f"must not contain control characters, got {_clip(repr(text))}")
        return text

    def number(self, path: str, value: object, positive: bool = False) -> float:
        # bool is an int subclass in Python, but `true` where a number belongs is a mistake.
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f"must be a number, got {_describe(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            self.fail(path, f"must be a finite number, got {value!r}")
        if abs(value) > MAX_MAGNITUDE:
            self.fail(path, f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {_describe(value)}")
        if positive and value <= 0:
            self.fail(path, f"must be positive, got {value!r}")
        if positive and value < MIN_POSITIVE:
            self.fail(path, f"must be at least {MIN_POSITIVE:g}, got {value!r}")
        return float(value)

    def numbers(self, path: str, value: object, n: int, layout: str) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            self.fail(path, f"must be a list of {n} numbers {layout}, got {_describe(value)}")
        return tuple(self.number(f"{path}[{i}]", v) for i, v in enumerate(value))

    def size(self, path: str, shape: str, value: object) -> tuple[float, ...]:
        n, wanted = (
            (2, "2 positive numbers for a box ([length, width])")
            if shape == "box"
            else (1, "1 positive number for a cylinder ([radius])")
        )
        if not isinstance(value, list) or len(value) != n:
            self.fail(path, f"must be {wanted}, got {_describe(value)}")
        size = tuple(self.number(f"{path}[{i}]", v) for i, v in enumerate(value))
        if any(v <= 0 for v in size):
            self.fail(path, f"must be {wanted}, got {_describe(value)}")
        if any(v < MIN_POSITIVE for v in size):
            self.fail(path, f"must be at least {MIN_POSITIVE:g} m, got {_describe(value)}")
        return size


def parse_scene(doc: dict, source: str = "<memory>") -> Scene:
    """Validate a parsed TOML document and build the Scene. Raises SceneError."""
    check = _Checker(source)
    check.table("", doc)
    check.keys("", doc, _TOP_KEYS, _TOP_REQUIRED)
    name = check.name("name", doc["name"])
    description = check.string("description", doc.get("description", ""))
    tags = doc.get("tags", [])
    if not isinstance(tags, list):
        check.fail("tags", f"must be a list of strings, got {_describe(tags)}")
    tags = tuple(check.string(f"tags[{i}]", t) for i, t in enumerate(tags))

    bounds = _parse_bounds(check, doc["world"])
    robot = _parse_robot(check, doc["robot"])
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
    goal = _parse_goal(check, doc["goal"], objects, obstacles, bounds)

    _check_start(check, bounds, robot, objects, obstacles)
    return Scene(
        name=name,
        description=description,
        bounds=bounds,
        robot=robot,
        objects=objects,
        obstacles=obstacles,
        goal=goal,
        tags=tags,
        source=source,
    )


def _table_list(check: _Checker, path: str, value: object) -> list[dict]:
    if not isinstance(value, list):
        check.fail(path, f"must be a list of tables ([[{path}]]), got {_describe(value)}")
    return [check.table(f"{path}[{i}]", t) for i, t in enumerate(value)]


def _parse_bounds(check: _Checker, world: object) -> Bounds:
    check.table("world", world)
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


def _parse_robot(check: _Checker, robot: object) -> RobotSpec:
    check.table("robot", robot)
    if "type" not in robot:
        check.fail("robot.type", "missing required key")
    kind = check.string("robot.type", robot["type"])
    if kind not in ROBOT_TYPES:
        check.fail("robot.type", f"unknown robot type {kind!r} (known: {', '.join(ROBOT_TYPES)})")
    if kind == "herb":
        return _parse_herb(check, robot)
    check.keys("robot", robot, _KREX_KEYS, ("type", "pose"))
    pose = check.numbers("robot.pose", robot["pose"], 3, "[x, y, yaw]")
    dims = {
        key: check.number(f"robot.{key}", robot[key], positive=True)
        for key in ("length", "width", "wheelbase", "max_steer", "max_speed")
        if key in robot
    }
    if dims.get("max_steer", 0.0) >= _KREX_MAX_STEER:
        check.fail("robot.max_steer", f"must be in (0, {_KREX_MAX_STEER:g}) rad, got {dims['max_steer']!r}")
    return RobotSpec(type=kind, pose=pose, params={}, **dims)


def _parse_herb(check: _Checker, robot: dict) -> RobotSpec:
    """HERB's arm: 7 start joints within the WAM's limits, the base pose and the table / plane heights."""
    from rearrange.robots.herb import DEFAULT_PLANE_HEIGHT, DEFAULT_TABLE_HEIGHT, JOINT_LIMITS

    check.keys("robot", robot, _HERB_KEYS, ("type", "joints"))
    joints = check.numbers("robot.joints", robot["joints"], 7, "[j1, ..., j7] (rad)")
    for i, (v, (lo, hi)) in enumerate(zip(joints, JOINT_LIMITS)):
        if not lo <= v <= hi:
            check.fail(f"robot.joints[{i}]", f"j{i + 1} = {v!r} is outside its limits [{lo:g}, {hi:g}] rad")
    base = check.numbers("robot.base", robot["base"], 3, "[x, y, yaw]") if "base" in robot else (0.0, 0.0, 0.0)
    table = check.number("robot.table_height", robot.get("table_height", DEFAULT_TABLE_HEIGHT), positive=True)
    plane = check.number("robot.plane_height", robot.get("plane_height", DEFAULT_PLANE_HEIGHT), positive=True)
    return RobotSpec(type="herb", pose=joints, params={"base": base, "table_height": table, "plane_height": plane})


def _parse_body(check: _Checker, group: str, index: int, table: dict, movable: bool) -> RigidBody:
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
        return Obstacle(name=name, shape=shape, size=size, pose=pose)
    mass = check.number(f"{path}.mass", table.get("mass", 10.0), positive=True)
    return MovableObject(name=name, shape=shape, size=size, pose=pose, mass=mass)


def _parse_goal(
    check: _Checker, goal: object, objects: tuple[MovableObject, ...], obstacles: tuple[Obstacle, ...], bounds: Bounds
) -> Goal:
    check.table("goal", goal)
    check.keys("goal", goal, _GOAL_KEYS, _GOAL_KEYS)
    target = check.string("goal.object", goal["object"])
    if target not in {o.name for o in objects}:
        if target in {o.name for o in obstacles}:
            check.fail("goal.object", f"{target!r} is a static obstacle; the goal must name a movable object")
        known = _clip(", ".join(o.name for o in objects), 80) or "none"
        check.fail("goal.object", f"no movable object named {_clip(repr(target))} (objects: {known})")
    center = check.numbers("goal.center", goal["center"], 2, "[x, y]")
    radius = check.number("goal.radius", goal["radius"], positive=True)
    if not bounds.contains_disk(center[0], center[1], radius):
        check.fail("goal.center", f"the goal disk (radius {radius:g}) is not fully inside the world bounds")
    return Goal(object=target, center=(center[0], center[1]), radius=radius)


def _check_start(
    check: _Checker,
    bounds: Bounds,
    robot: RobotSpec,
    objects: tuple[MovableObject, ...],
    obstacles: tuple[Obstacle, ...],
) -> None:
    """Every footprint inside the bounds; robot and objects clear of each other and of the obstacles.

    Obstacles may overlap one another (walls meeting at a corner, say). The arm (herb) has no footprint:
    its start must put the end-effector on its plane and keep the arm above the table top.
    """
    movers = [(f"objects[{i}]", o) for i, o in enumerate(objects)]
    if robot.type == "krex":
        movers.insert(0, ("robot", robot_footprint(robot)))
    else:
        _check_herb_start(check, robot)
    fixed = [(f"obstacles[{i}]", o) for i, o in enumerate(obstacles)]
    for label, body in movers + fixed:
        if not footprint_inside(bounds, body):
            check.fail(f"{label}.pose", "footprint extends outside the world bounds at the start")
    for i, (label, body) in enumerate(movers):
        for other_label, other in movers[i + 1 :] + fixed:
            if footprints_overlap(body, other):
                kind = "object" if other_label.startswith("objects") else "obstacle"
                check.fail(f"{label}.pose", f"footprint overlaps {kind} {other.name!r} ({other_label}) at the start")


def _check_herb_start(check: _Checker, robot: RobotSpec) -> None:
    """The arm's start must put the end-effector level at its plane height (within 5 mm / 5 mrad).

    Contacts of the arm's links with the table, objects and obstacles are not checked here (that needs the
    physics model); such a start makes every candidate invalid at its first step. (No joint can be below the
    table top when the end-effector is level above it: the shoulder's reach down is limited by j2.)
    """
    from rearrange.robots.herb import plane_errors

    base, table, plane = robot.params["base"], robot.params["table_height"], robot.params["plane_height"]
    height, tilt = plane_errors(robot.pose, base, table, plane)
    if abs(height) > _HERB_PLANE_TOLERANCE:
        check.fail(
            "robot.joints",
            f"the end-effector is {1000 * float(height):+.1f} mm off its plane "
            f"({plane:g} m above the table) at the start",
        )
    if tilt > _HERB_PLANE_TOLERANCE:
        check.fail("robot.joints", f"the end-effector is tilted {float(tilt):.3f} rad from level at the start")
