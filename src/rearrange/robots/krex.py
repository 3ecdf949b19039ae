"""KRex, the steered car of the paper's mobile-manipulation study (section IV.A).

Configuration (x, y, yaw). A control is u = (v, steer) held for a duration d; the car follows the exact
bicycle-model arc. The car is driven kinematically: per joint a stiff position actuator plus a velocity
actuator track the arc's pose and velocity every step, so contact with boxes does not slow it.

Primitives (forward only, as in the paper): transit = the shortest Dubins path (OMPL's
`DubinsStateSpace`, turning radius wheelbase / tan(max_steer)); push = transit to a pose behind the
object on the ray from the object through its target, then drive straight along the ray. The shortcutter's
`steer` may also reverse: the shortest Reeds–Shepp path (OMPL's `ReedsSheppStateSpace`), driven as constant
controls at full speed and full lock.

The planner asks for a candidate's controls chunk by chunk (`ChainedControls`), so a candidate that fails
early never pays for sampling the rest of its Dubins curve.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from ompl import base as ob

from rearrange.robots import (
    Action,
    Outline,
    PrimitiveNoise,
    RobotLimits,
    box_corners,
    params_have,
    push_geometry,
)
from rearrange.robots.krex_rows import arc_rows, compile_rows, straight_rows, transit_rows
from rearrange.robots.planar import PlanarBase, planar_body_mjcf
from rearrange.scene import Checker, RigidBody, Scene

__all__ = ["KRex", "KRexSpec"]

_KEYS = ("type", "pose", "length", "width", "wheelbase", "max_steer", "max_speed")
MAX_STEER_LIMIT = 1.5  # rad, exclusive; tan() blows up towards pi/2


@dataclass(frozen=True)
class KRexSpec:
    """The car's `[robot]` table: start pose (x, y, yaw) and dimensions (m, rad, m/s)."""

    pose: tuple[float, float, float]
    length: float = 1.2
    width: float = 0.8
    wheelbase: float = 0.8
    max_steer: float = 0.6
    max_speed: float = 0.5
    type: str = "krex"

    @property
    def turning_radius(self) -> float:
        """Minimum turning radius of the bicycle model, wheelbase / tan(max_steer)."""
        return self.wheelbase / math.tan(self.max_steer)

    def footprint(self) -> RigidBody:
        """The car's length x width box at its start pose."""
        return RigidBody(name="robot", shape="box", size=(self.length, self.width), pose=self.pose)

    def summary(self) -> str:
        return f"at {list(self.pose)}, {self.length:g} x {self.width:g} m, max speed {self.max_speed:g} m/s"


CAR_MASS = 200.0
DUBINS_SAMPLE_SPACING = 0.05  # m; the arc between samples deviates < 0.3 mm from its chord
# Reeds–Shepp segments are found from OMPL's samples: labels (direction, turn) every this many metres, each
# change of label located by bisection. A segment shorter than this may be missed; `steer` then checks where
# the controls end and drops the path if it is off by more than `STEER_TOLERANCE`.
RS_LABEL_SPACING = 0.02  # m
STEER_TOLERANCE = (0.02, 0.02)  # m, rad


class KRex(PlanarBase):
    """The steered car. Its primitives and random actions become per-step controls (x, y, yaw, vx, vy, w)."""

    type = "krex"
    object_half_height = 0.25
    tracking_tolerance = 0.05  # m / rad; the car lags its arc by ~5 mm while pushing

    # -- scene file ----------------------------------------------------------------------------------
    @classmethod
    def parse_spec(cls, check: Checker, table: dict) -> KRexSpec:
        """`pose` = [x, y, yaw]; optional positive `length`, `width`, `wheelbase`, `max_steer` (< 1.5 rad)
        and `max_speed`."""
        check.keys("robot", table, _KEYS, ("type", "pose"))
        x, y, yaw = check.numbers("robot.pose", table["pose"], 3, "[x, y, yaw]")
        dims: dict[str, Any] = {
            key: check.number(f"robot.{key}", table[key], positive=True)
            for key in ("length", "width", "wheelbase", "max_steer", "max_speed")
            if key in table
        }
        if dims.get("max_steer", 0.0) >= MAX_STEER_LIMIT:
            check.fail("robot.max_steer", f"must be in (0, {MAX_STEER_LIMIT:g}) rad, got {dims['max_steer']!r}")
        return replace(KRexSpec(pose=(x, y, yaw)), **dims)

    spec: KRexSpec

    def __init__(self, scene: Scene, timestep: float):
        spec: KRexSpec = scene.robot  # type: ignore[assignment]
        self.spec = spec
        self.timestep = timestep
        self.bounds = scene.bounds
        self.objects = scene.objects
        self.speed = spec.max_speed
        self.turning_radius = spec.turning_radius
        self._dubins = ob.DubinsStateSpace(self.turning_radius)
        self._reeds_shepp = ob.ReedsSheppStateSpace(self.turning_radius)
        self._scratch = threading.local()  # OMPL states per thread: roll-out threads make controls at once
        self._half = (spec.length / 2, spec.width / 2)
        compile_rows()

    # -- configuration -------------------------------------------------------------------------------
    def limits(self) -> RobotLimits:
        """The car's rectangle must stay inside the world bounds; its joints are free."""
        return RobotLimits(np.full(3, -np.inf), np.full(3, np.inf), footprint=self._half)

    def outline(self, config: np.ndarray) -> Outline:
        """The car's rectangle and a tick from its centre to its front bumper."""
        x, y, yaw = (float(v) for v in config[:3])
        front = (x + math.cos(yaw) * self._half[0], y + math.sin(yaw) * self._half[0])
        body = np.array(box_corners(x, y, yaw, 2 * self._half[0], 2 * self._half[1]))
        return Outline(polygons=(body,), polylines=(np.array([(x, y), front]),))

    # -- model ---------------------------------------------------------------------------------------
    def mjcf_body(self, scene: Scene) -> str:
        hl, hw = self._half
        hh = self.object_half_height
        return planar_body_mjcf(
            hh,
            f'      <geom name="car" type="box" size="{hl!r} {hw!r} {hh!r}" mass="{CAR_MASS!r}" rgba="0.9 0.5 0.1 1"/>\n'
            f'      <geom name="car_front" type="box" size="0.05 {hw * 0.6!r} 0.02" pos="{hl - 0.05!r} 0 {hh + 0.02!r}" '
            f'contype="0" conaffinity="0" mass="0.1" rgba="0.2 0.2 0.2 1"/>\n',
        )

    # -- actions -------------------------------------------------------------------------------------
    def random_actions(self, rng: np.random.Generator, n: int) -> list[Action]:
        """Uniform controls: v in [-0.5, 0.5] m/s (scaled to max_speed), steer within the Dubins limits,
        duration in [0.5, 5] s (the paper's ranges)."""
        box, durations = self.random_action_bounds()
        v = rng.uniform(*box["v"], n)
        steer = rng.uniform(*box["steer"], n)
        duration = rng.uniform(*durations, n)
        steps = np.maximum(1, np.round(duration / self.timestep)).astype(int)
        return [Action("random", {"v": float(v[i]), "steer": float(steer[i])}, int(steps[i])) for i in range(n)]

    def random_action_bounds(self) -> tuple[dict[str, tuple[float, float]], tuple[float, float]]:
        """The box `random_actions` samples uniformly: (low, high) per parameter, and the duration range in
        seconds. Optional hook, used by the OMPL baselines to build their control space."""
        return {"v": (-self.speed, self.speed), "steer": (-self.spec.max_steer, self.spec.max_steer)}, (0.5, 5.0)

    def transit(self, rng, start, target, noise: PrimitiveNoise | None) -> list[Action]:
        """Dubins transit from the car's pose `start` toward `target` (x, y, yaw), jittered by `noise`."""
        goal = np.array(target[:3], float)
        if noise is not None:
            goal[:2] += rng.normal(0.0, noise.target_position, 2)
            goal[2] += rng.normal(0.0, noise.target_yaw)
        goal[2] = _wrap(goal[2])
        length = self._dubins_length(start, goal)
        steps = int(math.ceil(length / self.speed / self.timestep))
        if steps == 0:
            return []
        return [Action("transit", {"target": [float(g) for g in goal]}, steps)]

    def push(
        self, rng, start, object_index, object_pose, target_xy, noise: PrimitiveNoise | None, turn: float = 0.0
    ) -> list[Action]:
        """Transit to a pose behind the object on the ray toward `target_xy` (moved sideways by `turn`, see
        `push_geometry`), then drive along the ray."""
        body = self.objects[object_index]
        push = push_geometry(
            rng, body, object_pose, target_xy, noise, self._half[0], turn=turn, pusher_half_width=self._half[1]
        )
        if push is None:
            return []
        steps = int(math.ceil(push.drive / self.speed / self.timestep))
        return self.transit(None, start, push.behind, None) + [push.push_action(steps, body.name)]

    def steer(self, start: np.ndarray, target: np.ndarray) -> list[list[Action]]:
        """Noise-free ways from pose `start` to `target` (x, y, yaw), shortest first: the Reeds–Shepp path
        (forward and reverse arcs at full lock and straight lines, each a constant control at full speed) and
        the forward Dubins transit. The Reeds–Shepp path is left out when it is no shorter than the transit
        or its controls would end off `target`. Used by the shortcutter (`rearrange.shortcut`)."""
        goal = np.array(target[:3], float)
        goal[2] = _wrap(goal[2])
        transit = self.transit(None, start, goal, None)
        ways = []
        arcs = self._reeds_shepp_actions(np.asarray(start, float), goal)
        if arcs is not None and sum(a.steps for a in arcs) < sum(a.steps for a in transit):
            ways.append(arcs)
        ways.append(transit)
        return ways

    def _reeds_shepp_actions(self, start: np.ndarray, goal: np.ndarray) -> list[Action] | None:
        """The Reeds–Shepp path from `start` to `goal` as constant controls, or None if they end off the goal."""
        max_steer = self.spec.max_steer
        actions = []
        for direction, turn, length in self._reeds_shepp_segments(start, goal):
            steps = int(round(length / self.speed / self.timestep))
            if steps > 0:
                params = {"v": float(direction * self.speed), "steer": float(turn * max_steer)}
                actions.append(Action("random", params, steps))
        if not actions:
            return None
        end = self.controls(actions, start)[-1, :3]
        if math.dist(end[:2], goal[:2]) > STEER_TOLERANCE[0] or abs(_wrap(end[2] - goal[2])) > STEER_TOLERANCE[1]:
            return None
        return actions

    def _reeds_shepp_segments(self, start: np.ndarray, goal: np.ndarray) -> list[tuple[int, int, float]]:
        """(direction +1/-1, turn +1 left / 0 straight / -1 right, length in m) of each segment of OMPL's
        shortest Reeds–Shepp path. OMPL's Python module gives the path's samples, not its segments, so the
        segments are read off the samples: the label of a point is the motion over the next 10 µm of path."""
        space = self._reeds_shepp
        a, b, sample = (space.allocState() for _ in range(3))
        for state, pose in ((a, start), (b, goal)):
            state.setXY(float(pose[0]), float(pose[1]))
            state.setYaw(_wrap(float(pose[2])))
        total = space.distance(a, b)
        if total < 1e-9:
            return []
        h = 1e-5 / total
        straight = 0.5 * 1e-5 / self.turning_radius  # half the heading change of 10 µm of a full-lock arc

        def label(t: float) -> tuple[int, int]:
            t = min(max(t, 0.0), 1.0 - h)
            space.interpolate(a, b, t, sample)
            x0, y0, w0 = sample.getX(), sample.getY(), sample.getYaw()
            space.interpolate(a, b, t + h, sample)
            x1, y1, w1 = sample.getX(), sample.getY(), sample.getYaw()
            direction = 1 if (x1 - x0) * math.cos(w0) + (y1 - y0) * math.sin(w0) >= 0.0 else -1
            dw = _wrap(w1 - w0)
            turn = 0 if abs(dw) < straight else (1 if dw * direction > 0 else -1)
            return direction, turn

        n = max(2, int(math.ceil(total / RS_LABEL_SPACING)))
        points = [(k + 0.5) / n for k in range(n)]
        labels = [label(t) for t in points]
        cuts = [0.0]
        kinds = [labels[0]]
        for k in range(1, n):
            if labels[k] == kinds[-1]:
                continue
            lo, hi = points[k - 1], points[k]
            for _ in range(40):  # bisect the change of label to well under a micrometre
                mid = (lo + hi) / 2
                if label(mid) == kinds[-1]:
                    lo = mid
                else:
                    hi = mid
            cuts.append((lo + hi) / 2)
            kinds.append(labels[k])
        cuts.append(1.0)
        return [(d, turn, (cuts[i + 1] - cuts[i]) * total) for i, (d, turn) in enumerate(kinds)]

    def _track(self, action: Action, pose: np.ndarray):
        """One action's rows from the car's pose `pose` at its start."""
        if action.type == "random":
            v, steer = action.params["v"], action.params["steer"]
            return _ClosedForm(lambda begin, end: self._arc(pose, v, steer, begin, end), action.steps)
        if action.type == "transit":
            return _DubinsTrack(self, pose, np.array(action.params["target"], float), action.steps)
        if action.type == "push":
            begin = np.array(action.params["start"], float)
            begin[2] = pose[2] + _wrap(begin[2] - pose[2])  # keep the yaw joint continuous
            distance = action.params["distance"]
            return _ClosedForm(lambda first, end: self._straight(begin, distance, first, end), action.steps)
        raise ValueError(f"unknown action type {action.type!r}")

    def params_valid(self, action_type: str, params: dict) -> bool:
        """Whether `params` (from a path file) carry what `controls` needs for this action type."""
        return params_have(
            params,
            {"random": {"v": 0, "steer": 0}, "transit": {"target": 3}, "push": {"start": 3, "distance": 0}}.get(
                action_type
            ),
        )

    # -- trajectories --------------------------------------------------------------------------------
    def _arc(self, pose: np.ndarray, v: float, steer: float, begin: int, end: int) -> np.ndarray:
        """Rows [begin, end) of the exact bicycle-model arc of control (v, steer) from `pose`."""
        omega = v * math.tan(steer) / self.spec.wheelbase
        return arc_rows(float(pose[0]), float(pose[1]), float(pose[2]), v, omega, self.timestep, begin, end)

    def _straight(self, pose: np.ndarray, distance: float, begin: int, end: int) -> np.ndarray:
        """Rows [begin, end) of driving `distance` straight ahead from `pose` at full speed, then standing."""
        return straight_rows(
            float(pose[0]), float(pose[1]), float(pose[2]), distance, self.speed, self.timestep, begin, end
        )

    def _states(self, start: np.ndarray, goal: np.ndarray) -> tuple:
        """This thread's three OMPL states, the first two set to `start` and `goal`."""
        scratch = self._scratch
        if not hasattr(scratch, "states"):
            scratch.states = tuple(self._dubins.allocState() for _ in range(3))
        for state, pose in zip(scratch.states, (start, goal)):
            state.setXY(float(pose[0]), float(pose[1]))
            state.setYaw(float(pose[2]))
        return scratch.states

    def _dubins_length(self, start: np.ndarray, goal: np.ndarray) -> float:
        a, b, _ = self._states(start, goal)
        return self._dubins.distance(a, b)

    def _dubins_samples(self, start: np.ndarray, goal: np.ndarray, first: int, stop: int, count: int) -> list:
        """Poses (x, y, yaw) on OMPL's Dubins curve from `start` to `goal` at fractions j / (count - 1) of its
        length, for j in [first, stop)."""
        a, b, sample = self._states(start, goal)
        interpolate = self._dubins.interpolate
        rows = []  # a list, then one array: numpy row writes cost as much as OMPL's interpolation
        for j in range(first, stop):
            interpolate(a, b, j / (count - 1), sample)
            rows.append((sample.getX(), sample.getY(), sample.getYaw()))
        return rows


class _ClosedForm:
    """An action whose rows are a closed form of the step index (an arc, a straight push)."""

    def __init__(self, rows, steps: int):
        self.rows, self.steps = rows, steps


class _DubinsTrack:
    """A transit: OMPL's Dubins curve sampled every `DUBINS_SAMPLE_SPACING`, timed at constant speed, the
    yaw continuous from the start. Samples are taken only as far as the rows asked for need them.

    The whole transit is timed and then cut to `steps`, so a truncated transit's controls are exactly the
    first rows of the full one's (the heading rate is a finite difference along the whole path). Row i's
    values depend only on samples up to its arc length and on its neighbours' poses, so any segment equals
    the same rows of the whole (numpy's unwrap is a running sum, its interp uses the bracketing samples,
    and the differences are numpy's own `gradient` formulas).
    """

    def __init__(self, car: KRex, start: np.ndarray, goal: np.ndarray, steps: int):
        self._car, self._start, self._goal, self.steps = car, np.array(start, float), goal, steps
        self._length = length = car._dubins_length(start, goal)
        self._planned = max(steps, int(math.ceil(length / car.speed / car.timestep)))
        self._count = max(2, int(math.ceil(length / DUBINS_SAMPLE_SPACING)) + 1)
        self._arc = np.linspace(0.0, length, self._count)
        self._samples = np.empty((self._count, 3))  # OMPL's samples [0, self._sampled) are taken
        self._sampled = 0

    def rows(self, begin: int, end: int) -> np.ndarray:
        car = self._car
        # samples up to the first at or past the last row's arc length (and its neighbour's), and one more
        last = min(min(end + 1, self._planned) * car.timestep * car.speed, self._length)
        need = min(self._count, int(np.searchsorted(self._arc, last)) + 2)
        if need > self._sampled:
            self._samples[self._sampled : need] = car._dubins_samples(
                self._start, self._goal, self._sampled, need, self._count
            )
            self._sampled = need
        return transit_rows(
            self._arc,
            self._samples[: self._sampled],
            float(self._start[2]),
            self._length,
            car.speed,
            car.timestep,
            self._planned,
            begin,
            end,
        )


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
