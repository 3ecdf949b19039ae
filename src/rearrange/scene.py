"""The declarative rearrangement problem: frozen dataclasses, footprint geometry and field checks.

A scene names the world bounds, one robot, the movable objects, the static obstacles and the goal
(object goals, each an object's centre in a disk or a rectangle, optionally at a heading, and regions to
keep clear). This module knows no robot: `Scene.robot` is the spec
that the robot's own module parsed from the `[robot]` table (`rearrange.robots`), and the TOML loader is
`rearrange.loader`. `Checker` is the field validation both use: it raises `SceneError`, whose message is
one line naming the file and the field.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import NoReturn, Protocol

import numpy as np

__all__ = [
    "MAX_MAGNITUDE",
    "MIN_POSITIVE",
    "SHAPES",
    "Bounds",
    "Checker",
    "Disk",
    "Goal",
    "KeepClear",
    "MovableObject",
    "Obstacle",
    "Rectangle",
    "Region",
    "RigidBody",
    "RobotSpec",
    "Scene",
    "SceneError",
    "Uncertainty",
    "bundled_scene_names",
    "clip_text",
    "describe_value",
    "footprint_inside",
    "footprints_overlap",
    "join_path",
    "resolve_scene_path",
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

    def __post_init__(self) -> None:
        # plain floats, whatever numbers the caller gave (numpy's print as np.float64(...) in a model's XML)
        object.__setattr__(self, "size", tuple(float(v) for v in self.size))
        object.__setattr__(self, "pose", tuple(float(v) for v in self.pose))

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

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "mass", float(self.mass))


class RobotSpec(Protocol):
    """A robot's validated `[robot]` table: a frozen dataclass of the robot module's own (`type` names the
    module in `rearrange.robots`)."""

    @property
    def type(self) -> str: ...

    def summary(self) -> str:
        """One line describing the robot's start and dimensions."""
        ...


@dataclass(frozen=True)
class Disk:
    """A goal or keep-clear region: the disk of `radius` around `center` (m)."""

    center: tuple[float, float]
    radius: float

    def contains(self, x, y):
        """Whether points (x, y) (numbers or arrays) lie in the disk, its edge included."""
        return np.hypot(x - self.center[0], y - self.center[1]) <= self.radius

    def gap(self, x, y):
        """How far points lie outside the disk (0 inside)."""
        return np.maximum(0.0, np.hypot(x - self.center[0], y - self.center[1]) - self.radius)

    def depth(self, x, y):
        """How far points lie inside the disk, from its edge (0 outside)."""
        return np.maximum(0.0, self.radius - np.hypot(x - self.center[0], y - self.center[1]))

    def sample(self, rng) -> tuple[float, float]:
        """A point uniform in the disk."""
        r = self.radius * math.sqrt(rng.random())
        a = rng.uniform(-math.pi, math.pi)
        return self.center[0] + r * math.cos(a), self.center[1] + r * math.sin(a)

    def inside(self, bounds: Bounds) -> bool:
        """Whether the whole disk lies inside `bounds`."""
        return bounds.contains_disk(self.center[0], self.center[1], self.radius)

    def within(self, other: Region) -> bool:
        """Whether the whole disk lies inside the region `other`."""
        cx, cy = self.center
        if isinstance(other, Disk):
            return math.hypot(cx - other.center[0], cy - other.center[1]) + self.radius <= other.radius
        return (
            other.x[0] <= cx - self.radius
            and cx + self.radius <= other.x[1]
            and (other.y[0] <= cy - self.radius and cy + self.radius <= other.y[1])
        )


@dataclass(frozen=True)
class Rectangle:
    """A goal or keep-clear region: the axis-aligned rectangle x in [x0, x1], y in [y0, y1] (m)."""

    x: tuple[float, float]
    y: tuple[float, float]

    @property
    def center(self) -> tuple[float, float]:
        return (self.x[0] + self.x[1]) / 2, (self.y[0] + self.y[1]) / 2

    @property
    def size(self) -> tuple[float, float]:
        """Width (along x) and height (along y)."""
        return self.x[1] - self.x[0], self.y[1] - self.y[0]

    def corners(self) -> list[tuple[float, float]]:
        """The four corners, counter-clockwise from (x0, y0)."""
        (x0, x1), (y0, y1) = self.x, self.y
        return [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]

    def contains(self, x, y):
        """Whether points (x, y) lie in the rectangle, its edge included."""
        return (self.x[0] <= x) & (x <= self.x[1]) & (self.y[0] <= y) & (y <= self.y[1])

    def gap(self, x, y):
        """How far points lie outside the rectangle (0 inside)."""
        dx = np.maximum(np.maximum(self.x[0] - x, x - self.x[1]), 0.0)
        dy = np.maximum(np.maximum(self.y[0] - y, y - self.y[1]), 0.0)
        return np.hypot(dx, dy)

    def depth(self, x, y):
        """How far points lie inside the rectangle, from its nearest edge (0 outside)."""
        inner = np.minimum(np.minimum(x - self.x[0], self.x[1] - x), np.minimum(y - self.y[0], self.y[1] - y))
        return np.maximum(0.0, inner)

    def sample(self, rng) -> tuple[float, float]:
        """A point uniform in the rectangle."""
        return float(rng.uniform(*self.x)), float(rng.uniform(*self.y))

    def inside(self, bounds: Bounds) -> bool:
        """Whether the whole rectangle lies inside `bounds`."""
        return (
            bounds.x[0] <= self.x[0]
            and self.x[1] <= bounds.x[1]
            and bounds.y[0] <= self.y[0]
            and (self.y[1] <= bounds.y[1])
        )

    def within(self, other: Region) -> bool:
        """Whether the whole rectangle lies inside the region `other`."""
        if isinstance(other, Rectangle):
            return (
                other.x[0] <= self.x[0]
                and self.x[1] <= other.x[1]
                and other.y[0] <= self.y[0]
                and (self.y[1] <= other.y[1])
            )
        corners = [(x, y) for x in self.x for y in self.y]
        return all(math.hypot(x - other.center[0], y - other.center[1]) <= other.radius for x, y in corners)


Region = Disk | Rectangle


@dataclass(frozen=True)
class Goal:
    """One object's goal condition: its centre must end in `region`, and, if `yaw` is set, its heading
    within `yaw_tolerance` of `yaw` (rad)."""

    object: str
    region: Region
    yaw: float | None = None
    yaw_tolerance: float | None = None

    @classmethod
    def disk(cls, object_name: str, center: tuple[float, float], radius: float) -> Goal:
        """The paper's goal: the object's centre within `radius` of `center`."""
        return cls(object_name, Disk((float(center[0]), float(center[1])), float(radius)))

    @property
    def center(self) -> tuple[float, float]:
        """The region's centre."""
        return self.region.center

    @property
    def radius(self) -> float:
        """The disk's radius (a rectangle has none)."""
        if not isinstance(self.region, Disk):
            raise AttributeError(f"the goal of {self.object!r} is a rectangle, which has no radius")
        return self.region.radius


@dataclass(frozen=True)
class KeepClear:
    """A region that no part of the footprint of the listed objects (every movable object when empty) may
    end in."""

    region: Region
    objects: tuple[str, ...] = ()


@dataclass(frozen=True)
class Uncertainty:
    """The distribution that perturbed worlds are drawn from (the `[uncertainty]` table; `rearrange.ensemble`).

    Each object's start x and y move by N(0, `object_position`) m and its yaw by N(0, `object_yaw`) rad; its
    mass is scaled by U[1 - `mass`, 1 + `mass`] and its sliding resistance (the damping and dry friction of
    its planar joints) by U[1 - `friction`, 1 + `friction`], independently per object; the robot's commanded
    speed in each action is scaled by U[1 - `actuation`, 1 + `actuation`].
    """

    object_position: float = 0.01
    object_yaw: float = 0.035
    mass: float = 0.2
    friction: float = 0.2
    actuation: float = 0.05

    @classmethod
    def none(cls) -> Uncertainty:
        """No perturbation at all: every drawn world is the nominal one."""
        return cls(0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Scene:
    """A whole problem. `source` is the file it came from and `sha256` that file's hash."""

    name: str
    description: str
    bounds: Bounds
    robot: RobotSpec
    objects: tuple[MovableObject, ...]
    obstacles: tuple[Obstacle, ...]
    goals: tuple[Goal, ...]  # every one must hold at the end, with every keep-clear region
    keep_clear: tuple[KeepClear, ...] = ()
    tags: tuple[str, ...] = ()
    source: str = "<memory>"
    sha256: str = ""
    uncertainty: Uncertainty = Uncertainty()

    @property
    def goal(self) -> Goal:
        """The first object goal (scenes of the paper's kind have exactly one)."""
        if not self.goals:
            raise AttributeError(f"scene {self.name!r} has keep-clear regions only, no object goal")
        return self.goals[0]

    @property
    def target_index(self) -> int:
        """Index in `objects` of the first goal's object (the first object if there is no object goal)."""
        if not self.goals:
            return 0
        return next(i for i, o in enumerate(self.objects) if o.name == self.goals[0].object)

    def object_names(self) -> list[str]:
        return [o.name for o in self.objects]

    @property
    def problem_sha256(self) -> str:
        """A hash of the problem itself (bounds, robot, bodies, goal conditions), not of its name, description
        or file: a benchmark may resume on a scene whose file changed only in its words."""
        doc = asdict(self)
        for key in ("name", "description", "tags", "source", "sha256"):
            del doc[key]
        if self.uncertainty == Uncertainty():
            # the default distribution hashes as a scene that states none, so that runs stored before the
            # table existed still match their scene
            del doc["uncertainty"]
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=repr).encode()).hexdigest()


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


# --- geometry of footprints ----------------------------------------------------------------------------

TOUCH_TOLERANCE = 1e-9  # footprints may touch (or interpenetrate by up to this much) without overlapping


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

SHAPES = ("box", "cylinder")
MAX_MAGNITUDE = 1e4  # metres (or kg, rad, ...): anything larger is a typo, not a scene
MIN_POSITIVE = 1e-3  # 1 mm, 1 g: smaller sizes and masses are typos, and MuJoCo cannot simulate them

_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def join_path(path: str, key: object) -> str:
    """`path.key`, quoting keys that are not bare TOML keys so the path stays one readable line."""
    text = key if isinstance(key, str) and _BARE_KEY.fullmatch(key) else clip_text(repr(key))
    return f"{path}.{text}" if path else text


def clip_text(text: str, limit: int = 60) -> str:
    """`text`, cut to `limit` characters with an ellipsis."""
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe_value(value: object) -> str:
    """A short, one-line description of a TOML value for error messages."""
    if isinstance(value, bool):
        return f"a boolean ({'true' if value else 'false'})"
    if isinstance(value, (int, float)):
        return clip_text(repr(value))
    if isinstance(value, str):
        return f"a string ({clip_text(repr(value))})"
    if isinstance(value, list):
        return f"a list of {len(value)} ({clip_text(repr(value))})"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__} ({clip_text(repr(value))})"


class Checker:
    """Field-level checks that raise `SceneError` naming `source` and the field's path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, path: str, problem: str) -> NoReturn:
        raise SceneError(self.source, path, problem)

    def table(self, path: str, value: object, hint: str = "") -> dict:
        if not isinstance(value, dict):
            self.fail(path, f"must be a table{hint}, got {describe_value(value)}")
        return value

    def keys(self, path: str, table: dict, known: tuple[str, ...], required: tuple[str, ...]) -> None:
        # Unknown keys first: a misspelt key is reported as itself, not as the required key it misses.
        for key in table:
            if key not in known:
                self.fail(join_path(path, key), f"unknown key (known: {', '.join(known)})")
        for key in required:
            if key not in table:
                self.fail(join_path(path, key), "missing required key")

    def string(self, path: str, value: object) -> str:
        if not isinstance(value, str):
            self.fail(path, f"must be a string, got {describe_value(value)}")
        return value

    def name(self, path: str, value: object) -> str:
        text = self.string(path, value)
        if not text.strip():
            self.fail(path, "must be a non-empty string")
        if not text.isprintable():
            self.fail(path, f"must not contain control characters, got {clip_text(repr(text))}")
        return text

    def number(self, path: str, value: object, positive: bool = False) -> float:
        # bool is an int subclass in Python, but `true` where a number belongs is a mistake.
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(path, f"must be a number, got {describe_value(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            self.fail(path, f"must be a finite number, got {value!r}")
        if abs(value) > MAX_MAGNITUDE:
            self.fail(path, f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {describe_value(value)}")
        if positive and value <= 0:
            self.fail(path, f"must be positive, got {value!r}")
        if positive and value < MIN_POSITIVE:
            self.fail(path, f"must be at least {MIN_POSITIVE:g}, got {value!r}")
        return float(value)

    def numbers(self, path: str, value: object, n: int, layout: str) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != n:
            self.fail(path, f"must be a list of {n} numbers {layout}, got {describe_value(value)}")
        return tuple(self.number(f"{path}[{i}]", v) for i, v in enumerate(value))

    def size(self, path: str, shape: str, value: object) -> tuple[float, ...]:
        n, wanted = (
            (2, "2 positive numbers for a box ([length, width])")
            if shape == "box"
            else (1, "1 positive number for a cylinder ([radius])")
        )
        if not isinstance(value, list) or len(value) != n:
            self.fail(path, f"must be {wanted}, got {describe_value(value)}")
        size = tuple(self.number(f"{path}[{i}]", v) for i, v in enumerate(value))
        if any(v <= 0 for v in size):
            self.fail(path, f"must be {wanted}, got {describe_value(value)}")
        if any(v < MIN_POSITIVE for v in size):
            self.fail(path, f"must be at least {MIN_POSITIVE:g} m, got {describe_value(value)}")
        return size
