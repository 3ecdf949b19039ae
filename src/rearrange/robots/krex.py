"""KRex, the steered car of the paper's mobile-manipulation study (section IV.A).

Configuration (x, y, yaw). A control is u = (v, steer) held for a duration d; the car follows the exact
bicycle-model arc. The car is driven kinematically: per joint a stiff position actuator plus a velocity
actuator track the arc's pose and velocity every step, so contact with boxes does not slow it.

Primitives (forward only, as in the paper): transit = the shortest Dubins path (OMPL's
`DubinsStateSpace`, turning radius wheelbase / tan(max_steer)); push = transit to a pose behind the
object on the ray from the object through its target, then drive straight along the ray.
"""

from __future__ import annotations

import math

import numpy as np
from ompl import base as ob

from rearrange.robots import Action, PrimitiveNoise, RobotLimits, params_have, push_geometry
from rearrange.scene import Scene

__all__ = ["KRex"]

CAR_MASS = 200.0
KP, KV = 2e5, 2e4  # measured in the physics notes: ~5 mm tracking error while pushing
DUBINS_SAMPLE_SPACING = 0.05  # m; the arc between samples deviates < 0.3 mm from its chord


class KRex:
    """The steered car. Its primitives and random actions become per-step controls (x, y, yaw, vx, vy, w)."""

    type = "krex"
    dof = 3
    root_body = "robot"
    surface_height = 0.0
    object_half_height = 0.25
    angle_dims = (2,)
    tracking_tolerance = 0.05  # m / rad; the car lags its arc by ~5 mm while pushing

    def __init__(self, scene: Scene, timestep: float):
        spec = scene.robot
        self.spec = spec
        self.timestep = timestep
        self.bounds = scene.bounds
        self.objects = scene.objects
        self.speed = spec.max_speed
        self.turning_radius = spec.turning_radius
        self._dubins = ob.DubinsStateSpace(self.turning_radius)
        self._a, self._b, self._c = (self._dubins.allocState() for _ in range(3))
        self._half = (spec.length / 2, spec.width / 2)

    # -- configuration -------------------------------------------------------------------------------
    def start_config(self, scene: Scene) -> np.ndarray:
        return np.array(scene.robot.pose, float)

    def sample_config(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform poses over the bounds (position) and the circle (heading)."""
        b = self.bounds
        return np.column_stack([rng.uniform(*b.x, n), rng.uniform(*b.y, n), rng.uniform(-math.pi, math.pi, n)])

    def limits(self) -> RobotLimits:
        """The car's rectangle must stay inside the world bounds; its joints are free."""
        return RobotLimits(np.full(3, -np.inf), np.full(3, np.inf), footprint=self._half)

    # -- model ---------------------------------------------------------------------------------------
    def mjcf_body(self, scene: Scene) -> str:
        hl, hw = self._half
        hh = self.object_half_height
        joints = "\n".join(
            f'      <joint name="robot_{n}" type="{t}" axis="{a}"/>'
            for n, t, a in (("x", "slide", "1 0 0"), ("y", "slide", "0 1 0"), ("yaw", "hinge", "0 0 1"))
        )
        return (
            f'    <body name="robot" pos="0 0 {hh!r}">\n{joints}\n'
            f'      <geom name="car" type="box" size="{hl!r} {hw!r} {hh!r}" mass="{CAR_MASS!r}" rgba="0.9 0.5 0.1 1"/>\n'
            f'      <geom name="car_front" type="box" size="0.05 {hw * 0.6!r} 0.02" pos="{hl - 0.05!r} 0 {hh + 0.02!r}" '
            f'contype="0" conaffinity="0" mass="0.1" rgba="0.2 0.2 0.2 1"/>\n'
            f"    </body>"
        )

    def mjcf_actuators(self, scene: Scene) -> str:
        names = ("x", "y", "yaw")
        pos = [f'    <position name="robot_{n}_pos" joint="robot_{n}" kp="{KP!r}"/>' for n in names]
        vel = [f'    <velocity name="robot_{n}_vel" joint="robot_{n}" kv="{KV!r}"/>' for n in names]
        return "\n".join(pos + vel)

    def mjcf_obstacle_geoms(self, scene: Scene) -> str:
        return ""

    def mjcf_sensors(self, scene: Scene) -> str:
        return ""

    def hold_control(self, config: np.ndarray) -> np.ndarray:
        """Controls that keep the car still where it is."""
        return np.array([config[0], config[1], config[2], 0.0, 0.0, 0.0])

    # -- actions -------------------------------------------------------------------------------------
    def random_actions(self, rng: np.random.Generator, n: int) -> list[Action]:
        """Uniform controls: v in [-0.5, 0.5] m/s (scaled to max_speed), steer within the Dubins limits,
        duration in [0.5, 5] s (the paper's ranges)."""
        box, durations = self.random_action_bounds()
        v = rng.uniform(*box["v"], n)
        steer = rng.uniform(*box["steer"], n)
        duration = rng.uniform(*durations, n)
        steps = np.maximum(1, np.round(duration / self.timestep)).astype(int)
        return [
            Action("random", {"v": float(v[i]), "steer": float(steer[i])}, int(steps[i])) for i in range(n)
        ]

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

    def push(self, rng, start, object_index, object_pose, target_xy, noise: PrimitiveNoise | None) -> list[Action]:
        """Transit to a pose behind the object on the ray toward `target_xy`, then drive along the ray."""
        body = self.objects[object_index]
        push = push_geometry(rng, body, object_pose, target_xy, noise, pusher_reach=self._half[0])
        if push is None:
            return []
        steps = int(math.ceil(push.drive / self.speed / self.timestep))
        return self.transit(None, start, push.behind, None) + [push.push_action(steps, body.name)]

    def controls(self, actions: list[Action], start: np.ndarray) -> np.ndarray:
        """Per-step controls of a sequence of actions from the car's configuration `start`."""
        pose = np.asarray(start, float)
        parts = []
        for action in actions:
            if action.type == "random":
                poses, vel = self._arc(pose, action.params["v"], action.params["steer"], action.steps)
            elif action.type == "transit":
                poses, vel = self._dubins_track(pose, np.array(action.params["target"]), action.steps)
            elif action.type == "push":
                begin = np.array(action.params["start"], float)
                begin[2] = pose[2] + _wrap(begin[2] - pose[2])  # keep the yaw joint continuous
                poses, vel = self._straight(begin, action.params["distance"], action.steps)
            else:
                raise ValueError(f"unknown action type {action.type!r}")
            parts.append(np.hstack([poses, vel]))
            pose = poses[-1]
        if not parts:
            return np.empty((0, 6))
        return np.concatenate(parts)

    def params_valid(self, action_type: str, params: dict) -> bool:
        """Whether `params` (from a path file) carry what `controls` needs for this action type."""
        return params_have(params, {"random": {"v": 0, "steer": 0}, "transit": {"target": 3}, "push": {"start": 3, "distance": 0}}.get(action_type))

    # -- trajectories --------------------------------------------------------------------------------
    def _arc(self, pose: np.ndarray, v: float, steer: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
        t = (np.arange(steps) + 1) * self.timestep
        omega = v * math.tan(steer) / self.spec.wheelbase
        yaw = pose[2] + omega * t
        if abs(omega) > 1e-9:
            x = pose[0] + v / omega * (np.sin(yaw) - math.sin(pose[2]))
            y = pose[1] - v / omega * (np.cos(yaw) - math.cos(pose[2]))
        else:
            x = pose[0] + v * t * math.cos(pose[2])
            y = pose[1] + v * t * math.sin(pose[2])
        vel = np.column_stack([v * np.cos(yaw), v * np.sin(yaw), np.full(steps, omega)])
        return np.column_stack([x, y, yaw]), vel

    def _straight(self, pose: np.ndarray, distance: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
        s = np.minimum((np.arange(steps) + 1) * self.timestep * self.speed, distance)
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        poses = np.column_stack([pose[0] + s * c, pose[1] + s * sn, np.full(steps, pose[2])])
        vel = np.column_stack([np.full(steps, self.speed * c), np.full(steps, self.speed * sn), np.zeros(steps)])
        return poses, vel

    def _set(self, state, pose) -> None:
        state.setXY(float(pose[0]), float(pose[1]))
        state.setYaw(float(pose[2]))

    def _dubins_length(self, start: np.ndarray, goal: np.ndarray) -> float:
        self._set(self._a, start)
        self._set(self._b, goal)
        return self._dubins.distance(self._a, self._b)

    def _dubins_track(self, start: np.ndarray, goal: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Sample OMPL's Dubins curve and time it at constant speed, the yaw continuous from `start`.

        The whole transit is timed and then cut to `steps`, so a truncated transit's controls are exactly
        the first rows of the full one's (the heading rate is a finite difference along the whole path).
        """
        length = self._dubins_length(start, goal)
        planned = max(steps, int(math.ceil(length / self.speed / self.timestep)))
        n = max(2, int(math.ceil(length / DUBINS_SAMPLE_SPACING)) + 1)
        interpolate, sample = self._dubins.interpolate, self._c
        rows = []  # a list, then one array: numpy row writes cost as much as OMPL's interpolation
        for j in range(n):
            interpolate(self._a, self._b, j / (n - 1), sample)
            rows.append((sample.getX(), sample.getY(), sample.getYaw()))
        samples = np.array(rows)
        samples[:, 2] = np.unwrap(samples[:, 2])
        samples[:, 2] += start[2] - samples[0, 2]
        arc = np.linspace(0.0, length, n)
        s = np.minimum((np.arange(planned) + 1) * self.timestep * self.speed, length)
        poses = np.column_stack([np.interp(s, arc, samples[:, k]) for k in range(3)])
        heading_rate = np.gradient(poses[:, 2], self.timestep) if planned > 1 else np.zeros(planned)
        moving = s < length
        speed = np.where(moving, self.speed, 0.0)
        vel = np.column_stack([speed * np.cos(poses[:, 2]), speed * np.sin(poses[:, 2]), heading_rate * moving])
        return poses[:steps], vel[:steps]


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi
