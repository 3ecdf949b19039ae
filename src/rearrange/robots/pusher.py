"""A holonomic planar pusher, the robot of Haustein et al.'s kinodynamic rearrangement planners: a disk or a
box that slides and turns freely on the floor and pushes objects with its sides.

Configuration (x, y, yaw). A random action is a world-frame velocity (vx, vy) and a turn rate omega held for
a duration (the paper's 0.5–5 s); the planar speed is capped at `max_speed` (a velocity beyond it is scaled
down) and the turn rate at `max_turn_rate`. Transit moves in a straight line to a target pose, turning on
the way, at the speed or turn rate that takes longer; push is the car's geometry (a transit to a pose
behind the object on the ray toward its target, facing along the ray, then a straight drive along it).
Like the car, the pusher is driven kinematically by stiff position and velocity actuators on its three
planar joints, so contact does not slow it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from rearrange.robots import (
    Action,
    Outline,
    PrimitiveNoise,
    RobotLimits,
    box_corners,
    params_have,
    push_geometry,
    support_distance,
)
from rearrange.robots.planar import PlanarBase, planar_body_mjcf
from rearrange.scene import SHAPES, Checker, RigidBody, Scene

__all__ = ["Pusher", "PusherSpec"]

_KEYS = ("type", "shape", "size", "pose", "max_speed", "max_turn_rate")
PUSHER_MASS = 100.0  # kg
HALF_HEIGHT = 0.1  # m, of the pusher and of every object and obstacle in its scenes
RANDOM_DURATION = (0.5, 5.0)  # s


@dataclass(frozen=True)
class PusherSpec:
    """The pusher's `[robot]` table: its footprint (`shape` "cylinder" with size [radius], or "box" with
    [length, width]), start pose (x, y, yaw) and speed limits (m/s, rad/s)."""

    shape: str
    size: tuple[float, ...]
    pose: tuple[float, float, float]
    max_speed: float = 0.5
    max_turn_rate: float = 1.0
    type: str = "pusher"

    def footprint(self) -> RigidBody:
        """The pusher's footprint at its start pose."""
        return RigidBody(name="robot", shape=self.shape, size=self.size, pose=self.pose)

    def summary(self) -> str:
        return f"{self.shape} {list(self.size)} at {list(self.pose)}, max speed {self.max_speed:g} m/s"


class Pusher(PlanarBase):
    """The holonomic pusher. Per-step controls: position targets (x, y, yaw), then velocities (vx, vy, w)."""

    type = "pusher"
    object_half_height = HALF_HEIGHT
    tracking_tolerance = 0.05  # m / rad

    # -- scene file ----------------------------------------------------------------------------------
    @classmethod
    def parse_spec(cls, check: Checker, table: dict) -> PusherSpec:
        """`shape` and `size` as for objects, `pose` = [x, y, yaw]; optional positive `max_speed` and
        `max_turn_rate`."""
        check.keys("robot", table, _KEYS, ("type", "shape", "size", "pose"))
        shape = check.string("robot.shape", table["shape"])
        if shape not in SHAPES:
            check.fail("robot.shape", f"unknown shape {shape!r} (known: {', '.join(SHAPES)})")
        size = check.size("robot.size", shape, table["size"])
        x, y, yaw = check.numbers("robot.pose", table["pose"], 3, "[x, y, yaw]")
        limits: dict[str, Any] = {
            key: check.number(f"robot.{key}", table[key], positive=True)
            for key in ("max_speed", "max_turn_rate")
            if key in table
        }
        return replace(PusherSpec(shape=shape, size=size, pose=(x, y, yaw)), **limits)

    spec: PusherSpec

    def __init__(self, scene: Scene, timestep: float):
        spec: PusherSpec = scene.robot  # type: ignore[assignment]
        self.spec = spec
        self.timestep = timestep
        self.bounds = scene.bounds
        self.objects = scene.objects
        self.speed = spec.max_speed
        self.turn_rate = spec.max_turn_rate
        self._body = spec.footprint()
        hx, hy = self._body.half_extents(0.0)
        # the bounds check treats a box by its rotated rectangle and a disk by its radius
        self._half = (hx, hy)

    # -- configuration -------------------------------------------------------------------------------
    def limits(self) -> RobotLimits:
        """The pusher's footprint must stay inside the world bounds; its joints are free."""
        return RobotLimits(np.full(3, -np.inf), np.full(3, np.inf), footprint=self._half, footprint_round=self._round)

    @property
    def _round(self) -> bool:
        return self.spec.shape == "cylinder"

    def outline(self, config: np.ndarray) -> Outline:
        """The footprint (a disk drawn as a 32-gon) and a tick from the centre to the front."""
        x, y, yaw = (float(v) for v in config[:3])
        if self._round:
            r = self.spec.size[0]
            a = np.linspace(0.0, 2 * math.pi, 32, endpoint=False)
            body = np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])
            reach = r
        else:
            body = np.array(box_corners(x, y, yaw, self.spec.size[0], self.spec.size[1]))
            reach = self.spec.size[0] / 2
        front = (x + math.cos(yaw) * reach, y + math.sin(yaw) * reach)
        return Outline(polygons=(body,), polylines=(np.array([(x, y), front]),))

    # -- model ---------------------------------------------------------------------------------------
    def mjcf_body(self, scene: Scene) -> str:
        h = HALF_HEIGHT
        if self._round:
            geom = f'type="cylinder" size="{self.spec.size[0]!r} {h!r}"'
        else:
            geom = f'type="box" size="{self.spec.size[0] / 2!r} {self.spec.size[1] / 2!r} {h!r}"'
        return planar_body_mjcf(h, f'      <geom name="pusher" {geom} mass="{PUSHER_MASS!r}" rgba="0.9 0.5 0.1 1"/>\n')

    # -- actions -------------------------------------------------------------------------------------
    def random_actions(self, rng: np.random.Generator, n: int) -> list[Action]:
        """Uniform (vx, vy) in [-max_speed, max_speed]^2 (scaled into the speed limit when the controls are
        made), omega in [-max_turn_rate, max_turn_rate], duration in [0.5, 5] s."""
        box, durations = self.random_action_bounds()
        vx, vy, omega = (rng.uniform(*box[key], n) for key in ("vx", "vy", "omega"))
        duration = rng.uniform(*durations, n)
        steps = np.maximum(1, np.round(duration / self.timestep)).astype(int)
        return [
            Action("random", {"vx": float(vx[i]), "vy": float(vy[i]), "omega": float(omega[i])}, int(steps[i]))
            for i in range(n)
        ]

    def random_action_bounds(self) -> tuple[dict[str, tuple[float, float]], tuple[float, float]]:
        """The box `random_actions` samples uniformly, and the duration range in seconds."""
        v, w = self.speed, self.turn_rate
        return {"vx": (-v, v), "vy": (-v, v), "omega": (-w, w)}, RANDOM_DURATION

    def transit(self, rng, start, target, noise: PrimitiveNoise | None) -> list[Action]:
        """A straight line from the pose `start` toward `target` (x, y, yaw), jittered by `noise`."""
        goal = np.array(target[:3], float)
        if noise is not None:
            goal[:2] += rng.normal(0.0, noise.target_position, 2)
            goal[2] += rng.normal(0.0, noise.target_yaw)
        goal[2] = _wrap(goal[2])
        steps = self._line_steps(np.asarray(start, float), goal)
        if steps == 0:
            return []
        return [Action("transit", {"target": [float(g) for g in goal]}, steps)]

    def push(
        self, rng, start, object_index, object_pose, target_xy, noise: PrimitiveNoise | None, turn: float = 0.0
    ) -> list[Action]:
        """Transit to a pose behind the object on the ray toward `target_xy` (moved sideways by `turn`, see
        `push_geometry`), facing along it, then drive straight along the ray."""
        body = self.objects[object_index]
        reach = support_distance(self._body, 0.0, np.array([1.0, 0.0]))  # the pusher's front, facing the ray
        # a round pusher touches a face at one point; a square one with its whole front
        half_width = 0.0 if self._body.shape == "cylinder" else support_distance(self._body, 0.0, np.array([0.0, 1.0]))
        push = push_geometry(rng, body, object_pose, target_xy, noise, reach, turn=turn, pusher_half_width=half_width)
        if push is None:
            return []
        steps = math.ceil(push.drive / self.speed / self.timestep)
        return self.transit(None, start, push.behind, None) + [push.push_action(steps, body.name)]

    def steer(self, start: np.ndarray, target: np.ndarray) -> list[list[Action]]:
        """Noise-free ways from pose `start` to `target`: the straight-line transit, already the shortest for a
        holonomic robot. Used by the shortcutter (`rearrange.shortcut`)."""
        return [self.transit(None, start, target, None)]

    def params_valid(self, action_type: str, params: dict) -> bool:
        """Whether `params` (from a path file) carry what `controls` needs for this action type."""
        shapes = {
            "random": {"vx": 0, "vy": 0, "omega": 0},
            "transit": {"target": 3},
            "push": {"start": 3, "distance": 0},
        }
        return params_have(params, shapes.get(action_type))

    # -- trajectories --------------------------------------------------------------------------------
    def _line_steps(self, start: np.ndarray, goal: np.ndarray) -> int:
        return math.ceil(self._line_time(start, goal) / self.timestep - 1e-9)

    def _line_time(self, start: np.ndarray, goal: np.ndarray) -> float:
        """Time of a straight line at the speed limit or the turn-rate limit, whichever is slower."""
        length = math.hypot(goal[0] - start[0], goal[1] - start[1])
        turn = abs(_wrap(float(goal[2] - start[2])))
        return max(length / self.speed, turn / self.turn_rate)

    def _track(self, action: Action, pose: np.ndarray) -> _Linear:
        """One action's rows from the pusher's planned pose `pose` at its start."""
        p = action.params
        if action.type == "random":
            v = np.array([p["vx"], p["vy"]], float)
            speed = math.hypot(*v)
            if speed > self.speed:
                v *= self.speed / speed
            w = min(max(float(p["omega"]), -self.turn_rate), self.turn_rate)
            return _Linear(pose, np.array([v[0], v[1], w]), math.inf, action.steps, self.timestep)
        if action.type == "transit":
            goal = np.array(p["target"], float)
            delta = np.array([goal[0] - pose[0], goal[1] - pose[1], _wrap(float(goal[2] - pose[2]))])
            duration = self._line_time(pose, goal)
            rate = delta / duration if duration > 0 else np.zeros(3)
            return _Linear(pose, rate, duration, action.steps, self.timestep)
        if action.type == "push":
            begin = np.array(p["start"], float)
            begin[2] = pose[2] + _wrap(begin[2] - pose[2])  # keep the yaw joint continuous
            heading = float(begin[2])
            rate = self.speed * np.array([math.cos(heading), math.sin(heading), 0.0])
            return _Linear(begin, rate, float(p["distance"]) / self.speed, action.steps, self.timestep)
        raise ValueError(f"unknown action type {action.type!r}")


class _Linear:
    """Constant-rate motion from `pose` at `rate` (vx, vy, w) for `duration` s, then standing still; row j is
    the target at the end of step j."""

    def __init__(self, pose: np.ndarray, rate: np.ndarray, duration: float, steps: int, dt: float):
        self._pose, self._rate, self._duration, self.steps, self._dt = (
            np.asarray(pose, float),
            rate,
            duration,
            steps,
            dt,
        )

    def rows(self, begin: int, end: int) -> np.ndarray:
        t = (np.arange(begin, end) + 1.0) * self._dt
        moving = t <= self._duration
        elapsed = np.minimum(t, self._duration)
        out = np.empty((len(t), 6))
        out[:, :3] = self._pose + elapsed[:, None] * self._rate
        out[:, 3:] = np.where(moving[:, None], self._rate, 0.0)
        return out


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
