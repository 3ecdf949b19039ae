"""Robots: one module each, behind the small `Robot` protocol the world and the planner rely on.

A robot owns its control space (random actions), its object-centric primitives (transit, push), how an
action turns into open-loop per-step controls from a start configuration, and its MJCF fragment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from rearrange.scene import ROBOT_TYPES, RigidBody, Scene

__all__ = [
    "DEFAULT_TIMESTEP",
    "ROBOT_TYPES",
    "Action",
    "PrimitiveNoise",
    "PushGeometry",
    "Robot",
    "RobotLimits",
    "SensorBand",
    "make_robot",
    "params_have",
    "push_geometry",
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
    bounds (None: no such body). `band` is a sensor value that must stay near a set value (None: none).
    """

    joint_low: np.ndarray
    joint_high: np.ndarray
    footprint: tuple[float, float] | None = None
    band: SensorBand | None = None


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
        self, rng: np.random.Generator, start: np.ndarray, target: np.ndarray, noise: PrimitiveNoise | None
    ) -> list[Action]: ...
    def push(
        self,
        rng: np.random.Generator,
        start: np.ndarray,
        object_index: int,
        object_pose: np.ndarray,
        target_xy: np.ndarray,
        noise: PrimitiveNoise | None,
    ) -> list[Action]: ...
    def controls(self, actions: list[Action], start: np.ndarray) -> np.ndarray: ...
    # Optional: `lazy_controls(actions, start)`, the same rows made only as far as a roll-out asks for them
    # (an object with `steps` and `segment(begin, end)`, see `World.simulate`); the planner uses it if present.
    def params_valid(self, action_type: str, params: dict) -> bool: ...


def start_configuration(scene: Scene, robot: Robot) -> np.ndarray:
    """The scene's start configuration: the robot's joints, then x, y, yaw of every object."""
    objects = np.array([o.pose for o in scene.objects], float).reshape(-1)
    return np.concatenate([robot.start_config(scene), objects])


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
) -> PushGeometry | None:
    """The push primitive's geometry, shared by every robot: the pose "behind" the object on the ray from
    the object through its (noisy) target, facing along the ray, with a noisy standoff and push distance.
    `pusher_reach` is how far the pusher's front is ahead of its reference point. None if the object is
    already at the target."""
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
    return PushGeometry(behind, distance + standoff, target)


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


# Physics time step per robot type (the physics notes: 0.01 s for the car, 0.005 s for the arm).
DEFAULT_TIMESTEP = {"krex": 0.01, "herb": 0.005}


def make_robot(scene: Scene, timestep: float) -> Robot:
    """The robot module's instance for `scene.robot.type`."""
    if scene.robot.type == "krex":
        from rearrange.robots.krex import KRex

        return KRex(scene, timestep)
    if scene.robot.type == "herb":
        from rearrange.robots.herb import Herb

        return Herb(scene, timestep)
    raise ValueError(f"unknown robot type {scene.robot.type!r} (known: {', '.join(ROBOT_TYPES)})")
