"""Robots: one module each, behind the small `Robot` protocol the world and the planner rely on, and the
registry that maps a scene's `[robot] type` to its module.

A robot module owns everything about its robot: the `[robot]` TOML keys and their validation
(`parse_spec`), its start checks, its physics time step, its MJCF fragment, its control space (random
actions), its object-centric primitives (transit, push), how an action turns into open-loop per-step
controls, its outline for drawings, and what the OMPL baselines need to know about its state. Adding a
robot is one module plus one line in `ROBOT_CLASSES`.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from rearrange.scene import Bounds, Checker, RigidBody, RobotSpec, Scene

__all__ = [
    "ROBOT_CLASSES",
    "ROBOT_TYPES",
    "Action",
    "ChainedControls",
    "Outline",
    "PrimitiveNoise",
    "PushGeometry",
    "Robot",
    "RobotClass",
    "RobotLimits",
    "SensorBand",
    "box_corners",
    "default_stop_time",
    "default_timestep",
    "make_robot",
    "params_have",
    "parse_robot_spec",
    "push_geometry",
    "robot_class",
    "settle_controls",
    "start_configuration",
    "support_distance",
]


@dataclass(frozen=True)
class Action:
    """One action of a candidate: `type` "random", "transit" or "push", JSON-able `params`, and its length
    in physics steps (a truncated action keeps only the steps that were valid)."""

    type: str
    params: dict[str, Any]
    steps: int
    object: str | None = None

    @property
    def is_primitive(self) -> bool:
        return self.type != "random"

    def truncated(self, steps: int) -> Action:
        return Action(self.type, self.params, steps, self.object)


@dataclass(frozen=True)
class PrimitiveNoise:
    """Noise on primitive parameters (the paper's Algorithm 3 samples noisy primitive sequences)."""

    target_position: float = 0.1  # m, std of the jitter on a transit or push target position
    target_yaw: float = 0.15  # rad, std of the jitter on a transit target heading
    push_distance: tuple[float, float] = (0.8, 1.2)  # push distance scaled by a uniform factor
    standoff: tuple[float, float] = (0.02, 0.15)  # m, gap between robot and object before a push


@dataclass(frozen=True)
class SensorBand:
    """Component `component` of the robot's sensor `sensor` must stay within `tolerance` of `center`."""

    sensor: str
    component: int
    center: float
    tolerance: float


@dataclass(frozen=True)
class RobotLimits:
    """What makes the robot's own state invalid, checked at every physics step (`rearrange.validity`).

    `joint_low`/`joint_high` bound each joint (-inf/inf where free). `footprint` is the half length and half
    width of a planar body whose (x, y, yaw) are the first three joints and which must stay inside the world
    bounds (None: no such body); with `footprint_round` it is a disk whose radius is the half length. `band`
    is a sensor value that must stay near a set value (None: none).
    """

    joint_low: np.ndarray
    joint_high: np.ndarray
    footprint: tuple[float, float] | None = None
    band: SensorBand | None = None
    footprint_round: bool = False


class Robot(Protocol):
    """What the world and planner need from a robot. Arrays of robot configurations have shape (..., dof)."""

    type: str
    dof: int
    root_body: str
    surface_height: float  # z of the surface objects rest on
    object_half_height: float
    angle_dims: tuple[int, ...]  # configuration dims that wrap around (for the metric)
    timestep: float
    # Per-step controls start with the `dof` position targets; a robot further than this from them (m or
    # rad) has been blocked, and the step is invalid.
    tracking_tolerance: float
    # True when the first three joints are a planar base's x, y, yaw inside the world bounds (the OMPL
    # baselines then use SE2 for it); otherwise `config_bounds()` gives the joints' box.
    planar_base: bool

    def start_config(self, scene: Scene) -> np.ndarray: ...
    def sample_config(self, rng: np.random.Generator, n: int) -> np.ndarray: ...
    def mjcf_body(self, scene: Scene) -> str: ...
    def mjcf_actuators(self, scene: Scene) -> str: ...
    def mjcf_obstacle_geoms(self, scene: Scene) -> str: ...
    # MJCF <sensor> elements recorded at every roll-out step; `limits().band` may name one, so a check needs
    # no kinematics in Python.
    def mjcf_sensors(self, scene: Scene) -> str: ...
    def hold_control(self, config: np.ndarray) -> np.ndarray: ...
    def limits(self) -> RobotLimits: ...
    def random_actions(self, rng: np.random.Generator, n: int) -> list[Action]: ...
    def transit(
        self, rng: np.random.Generator | None, start: np.ndarray, target: np.ndarray, noise: PrimitiveNoise | None
    ) -> list[Action]: ...
    def push(
        self,
        rng: np.random.Generator | None,
        start: np.ndarray,
        object_index: int,
        object_pose: np.ndarray,
        target_xy: np.ndarray,
        noise: PrimitiveNoise | None,
        turn: float = 0.0,
    ) -> list[Action]: ...
    def controls(self, actions: list[Action], start: np.ndarray) -> np.ndarray: ...
    # Optional: `lazy_controls(actions, start)`, the same rows made only as far as a roll-out asks for them
    # (an object with `steps` and `segment(begin, end)`, see `World.simulate`); the planner uses it if present.
    def params_valid(self, action_type: str, params: dict) -> bool: ...
    # The uniform box of random actions, (low, high) per parameter, and the duration range in seconds.
    def random_action_bounds(self) -> tuple[dict[str, tuple[Any, Any]], tuple[float, float]]: ...
    def outline(self, config: np.ndarray) -> Outline: ...
    def trace_point(self, config: np.ndarray) -> tuple[float, float]: ...
    # `trace_point` of every row of `configs`, (n, 2): the robot path's length is measured along them.
    def trace_points(self, configs: np.ndarray) -> np.ndarray: ...
    # Noise-free ways from robot configuration `start` to `target` (anything `transit` takes as a target)
    # with the robot's own action types, shortest first; the shortcutter's steering (a car may reverse).
    def steer(self, start: np.ndarray, target: np.ndarray) -> list[list[Action]]: ...


class RobotClass(Protocol):
    """What the registry needs of a robot module's class, before any scene is built."""

    type: ClassVar[str]
    default_timestep: ClassVar[float]  # s, the physics time step its motions were measured with
    default_stop_time: ClassVar[float]  # s it takes to come to rest after its actions (`settle_controls`)

    def __call__(self, scene: Scene, timestep: float) -> Robot: ...
    # Validate the `[robot]` table (`type` included) and return the module's own frozen spec.
    def parse_spec(self, check: Checker, table: dict) -> RobotSpec: ...
    # The robot's footprint at the start, checked against the bounds and the bodies like theirs (or None).
    def start_footprint(self, spec: RobotSpec) -> RigidBody | None: ...
    # Any further start check of the robot's own (an arm's hand on its plane), raising through `check`.
    def check_start(self, check: Checker, spec: RobotSpec, bounds: Bounds) -> None: ...


@dataclass(frozen=True)
class Outline:
    """The robot seen from above, in world metres, for drawings: closed `polygons` (a body), open
    `polylines` (an arm; `joints` marks their vertices) and thick `bars` (a paddle), each an (n, 2) array."""

    polygons: tuple[np.ndarray, ...] = ()
    polylines: tuple[np.ndarray, ...] = ()
    bars: tuple[np.ndarray, ...] = ()
    joints: bool = False


class Track(Protocol):
    """One action's per-step control rows: `steps` of them, `rows(begin, end)` any range of them."""

    steps: int

    def rows(self, begin: int, end: int) -> np.ndarray: ...


class ChainedControls:
    """Per-step controls of a sequence of actions of a planar base, made only as far as a roll-out asks for
    them: `track(action, pose)` gives one action's rows from the base's planned (x, y, yaw) at its start,
    each action starting where the last one's rows end (their first three columns). Rows are the same bit
    for bit however the sequence is cut into segments; `segment(0, steps)` is the whole."""

    def __init__(
        self, track: Callable[[Action, np.ndarray], Track], actions: list[Action], start: np.ndarray, width: int
    ):
        self._make_track = track
        self._actions = list(actions)
        self._starts = np.cumsum([0] + [a.steps for a in self._actions])  # each action's first row
        self.steps = int(self._starts[-1])
        self._pose = np.array(start, float)
        self._tracks: list[Track] = []  # the actions' rows, made in order: each starts where the last one ends
        self._width = width
        self._made = np.empty((self.steps, width))  # rows [0, self._upto) are made
        self._upto = 0

    def segment(self, begin: int, end: int) -> np.ndarray:
        """Rows [begin, end) of the controls (fewer if the sequence ends first)."""
        end = min(end, self.steps)
        if end > self._upto:
            self._made[self._upto : end] = self._rows(self._upto, end)
            self._upto = end
        return self._made[begin:end]

    def _rows(self, begin: int, end: int) -> np.ndarray:
        parts = []
        for k in range(len(self._actions)):
            first, last = int(self._starts[k]), int(self._starts[k + 1])
            if last <= begin or first >= last:
                continue
            if first >= end:
                break
            parts.append(self._track(k).rows(max(begin - first, 0), min(end, last) - first))
        if not parts:
            return np.empty((0, self._width))
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def _track(self, k: int) -> Track:
        while len(self._tracks) <= k:
            if self._tracks:  # the next action starts where the last one ends
                last = self._tracks[-1]
                pose = last.rows(last.steps - 1, last.steps)[0, :3]
            else:
                pose = self._pose
            self._tracks.append(self._make_track(self._actions[len(self._tracks)], pose))
        return self._tracks[k]


def start_configuration(scene: Scene, robot: Robot) -> np.ndarray:
    """The scene's start configuration: the robot's joints, then x, y, yaw of every object."""
    objects = np.array([o.pose for o in scene.objects], float).reshape(-1)
    return np.concatenate([robot.start_config(scene), objects])


STOP_LIMIT_MARGIN = 0.01  # rad or m: how far inside its joint limits a robot coming to rest stops


def settle_controls(
    robot: Robot, config: np.ndarray, last_control: np.ndarray | None, steps: int, stop_steps: int
) -> np.ndarray:
    """The robot's `steps` control rows while the world settles after its actions. Without `stop_steps` (or
    a last row) it is held at once where it stands, `config` (`hold_control`). With them it comes to rest
    the way a trajectory controller stops: from its actions' last row `last_control` (position targets,
    then velocity targets, `dof` each) its velocity targets fall linearly to zero over `stop_steps` steps,
    the position targets following them, and then it is held there. Where that would take a joint within
    `STOP_LIMIT_MARGIN` of its limit, every joint's velocity is scaled down alike, so the robot stops
    short of it on the same path. An arm stopped at once in mid-motion brakes each joint on its own, which
    swings its links off their path (into what they were pushing)."""
    if not stop_steps or last_control is None:
        return np.repeat(robot.hold_control(config)[None], steps, axis=0)
    dof = robot.dof
    last = np.asarray(last_control, float)
    share = np.clip(1.0 - np.arange(1, steps + 1) / stop_steps, 0.0, None)[:, None]
    speed = last[dof : 2 * dof]
    travel = robot.timestep * share.sum() * speed  # each joint's position target moves this far in all
    limits = robot.limits()
    room = np.where(travel > 0, limits.joint_high - last[:dof], last[:dof] - limits.joint_low) - STOP_LIMIT_MARGIN
    moving = np.abs(travel) > 0
    scale = float(np.clip(np.min(room[moving] / np.abs(travel[moving]), initial=1.0), 0.0, 1.0))
    velocity = share * (scale * speed)
    rows = np.repeat(last[None], steps, axis=0)
    rows[:, :dof] = last[:dof] + robot.timestep * np.cumsum(velocity, axis=0)
    rows[:, dof : 2 * dof] = velocity
    return rows


@dataclass(frozen=True)
class PushGeometry:
    """Where a push starts and how far it goes: the pusher at `behind` = (x, y, heading), its front
    `standoff` from the object, then `drive` metres along the heading; `target` is the object's aim."""

    behind: np.ndarray
    drive: float
    target: np.ndarray

    def push_action(self, steps: int, object_name: str) -> Action:
        """The straight-line part of the push as an Action (its controls are the robot's business)."""
        params = {
            "start": [float(b) for b in self.behind],
            "distance": float(self.drive),
            "target": [float(t) for t in self.target],
        }
        return Action("push", params, steps, object=object_name)


def push_geometry(
    rng: np.random.Generator,
    body: RigidBody,
    object_pose: np.ndarray,
    target_xy: np.ndarray,
    noise: PrimitiveNoise | None,
    pusher_reach: float,
    *,
    turn: float = 0.0,
    pusher_half_width: float = 0.0,
) -> PushGeometry | None:
    """The push primitive's geometry, shared by every robot: the pose "behind" the object on the ray from
    the object through its (noisy) target, facing along the ray, with a noisy standoff and push distance.
    `pusher_reach` is how far the pusher's front is ahead of its reference point. None if the object is
    already at the target.

    `turn` in [-1, 1] moves the push sideways so that it turns the object as it moves it. The pusher's
    front is a flat face `pusher_half_width` (W) to either side of its centre line (0: a point contact). A
    push turns an object only if its contact lies wholly to one side of the object's centre (a contact
    across the centre can push it straight), so the push is moved by |turn| h + W, h the object's half-
    extent across the ray: the front's near edge (or the point) meets the face |turn| h off the centre, to
    the right (seen along the ray) for a positive turn, which turns the object counterclockwise, and to the
    left for a negative one."""
    target = np.array(target_xy[:2], float)
    if noise is not None:
        target += rng.normal(0.0, noise.target_position, 2)
    obj = np.asarray(object_pose, float)
    ray = target - obj[:2]
    distance = float(np.hypot(*ray))
    if distance < 1e-6:
        return None
    u = ray / distance
    standoff = rng.uniform(*noise.standoff) if noise is not None else 0.05
    if noise is not None:
        distance *= rng.uniform(*noise.push_distance)
    back = support_distance(body, obj[2], u) + standoff + pusher_reach
    behind = np.array([obj[0] - u[0] * back, obj[1] - u[1] * back, math.atan2(u[1], u[0])])
    if turn:
        left = np.array([-u[1], u[0]])
        shift = abs(turn) * support_distance(body, obj[2], left) + pusher_half_width
        behind[:2] -= math.copysign(shift, turn) * left
    return PushGeometry(behind, distance + standoff, target)


def box_corners(cx: float, cy: float, yaw: float, length: float, width: float) -> list[tuple[float, float]]:
    """Corners of a length x width rectangle centred at (cx, cy), its length along `yaw`."""
    c, s = math.cos(yaw), math.sin(yaw)
    hl, hw = length / 2, width / 2
    return [(cx + c * dx - s * dy, cy + s * dx + c * dy) for dx, dy in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]


def finite_number(v) -> bool:
    """A real, finite JSON number (booleans excluded)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def params_have(params: dict, shapes: dict[str, int] | None) -> bool:
    """Whether action `params` (read from a path file) hold every key of `shapes`: 0 means one finite
    number, n a list of n finite numbers. `shapes` None (an unknown action type) is never satisfied."""
    if shapes is None:
        return False
    for key, length in shapes.items():
        v = params.get(key)
        if length == 0 and not finite_number(v):
            return False
        if length != 0 and not (isinstance(v, list) and len(v) == length and all(map(finite_number, v))):
            return False
    return True


def support_distance(body: RigidBody, yaw: float, direction: np.ndarray) -> float:
    """How far the body's footprint reaches from its centre along the unit vector `direction`."""
    if body.shape == "cylinder":
        return body.size[0]
    c, s = np.cos(yaw), np.sin(yaw)
    along = abs(direction[0] * c + direction[1] * s)
    across = abs(-direction[0] * s + direction[1] * c)
    return float(along * body.size[0] / 2 + across * body.size[1] / 2)


# Robot type name -> "module:class". A new robot is one module and one line here.
ROBOT_CLASSES = {
    "krex": "rearrange.robots.krex:KRex",
    "herb": "rearrange.robots.herb:Herb",
    "pusher": "rearrange.robots.pusher:Pusher",
}
ROBOT_TYPES = tuple(ROBOT_CLASSES)


def robot_class(type_name: str) -> RobotClass:
    """The class registered for a robot type; ValueError naming the known types if there is none."""
    if type_name not in ROBOT_CLASSES:
        raise ValueError(f"unknown robot type {type_name!r} (known: {', '.join(ROBOT_TYPES)})")
    module, name = ROBOT_CLASSES[type_name].split(":")
    return getattr(importlib.import_module(module), name)


def parse_robot_spec(check: Checker, table: object) -> RobotSpec:
    """Validate a scene's `[robot]` table with the module its `type` names."""
    table = check.table("robot", table)
    if "type" not in table:
        check.fail("robot.type", "missing required key")
    kind = check.string("robot.type", table["type"])
    if kind not in ROBOT_CLASSES:
        check.fail("robot.type", f"unknown robot type {kind!r} (known: {', '.join(ROBOT_TYPES)})")
    return robot_class(kind).parse_spec(check, table)


def default_timestep(type_name: str) -> float:
    """The physics time step of a robot type (the car 0.01 s, the arm 0.005 s, as the physics notes set)."""
    return robot_class(type_name).default_timestep


def default_stop_time(type_name: str) -> float:
    """How long a robot type takes to come to rest after its actions (`PhysicsOptions.stop_time`)."""
    return robot_class(type_name).default_stop_time


def make_robot(scene: Scene, timestep: float | None = None) -> Robot:
    """The robot of `scene`, built by its module (at its default time step unless one is given)."""
    cls = robot_class(scene.robot.type)
    return cls(scene, cls.default_timestep if timestep is None else timestep)
