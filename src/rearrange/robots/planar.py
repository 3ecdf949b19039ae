"""What the planar-base robots (the car, the pusher) share: a body on two slide joints (x, y) and a hinge (yaw),
driven kinematically by a stiff position actuator plus a velocity actuator per joint, so contact does not slow
it. Its configuration is (x, y, yaw); its per-step controls are the position targets, then the velocities.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from rearrange.robots import Action, ChainedControls, Track
from rearrange.scene import Bounds, Checker, RigidBody, Scene

__all__ = ["KP", "KV", "PlanarBase", "PlanarSpec", "planar_body_mjcf"]

KP, KV = 2e5, 2e4  # stiff enough that the base tracks its motion within millimetres while pushing (physics notes)
_JOINTS = "\n".join(
    f'      <joint name="robot_{n}" type="{t}" axis="{a}"/>'
    for n, t, a in (("x", "slide", "1 0 0"), ("y", "slide", "0 1 0"), ("yaw", "hinge", "0 0 1"))
)
_NAMES = ("x", "y", "yaw")


class PlanarSpec(Protocol):
    """A planar base's `[robot]` table: at least its start pose (x, y, yaw) and its footprint there."""

    @property
    def pose(self) -> tuple[float, float, float]: ...

    def footprint(self) -> RigidBody: ...


def planar_body_mjcf(half_height: float, geoms: str) -> str:
    """The MJCF body "robot" standing `half_height` above the floor on the planar joints, holding `geoms`
    (MJCF lines, each ending in a newline)."""
    return f'    <body name="robot" pos="0 0 {half_height!r}">\n{_JOINTS}\n{geoms}    </body>'


class PlanarBase:
    """The parts of a planar-base robot that do not depend on its shape or its motions. A subclass sets
    `spec` and `bounds` and makes one action's control rows in `_track`."""

    default_timestep = 0.01
    default_stop_time = 0.0  # held at once: a heavy base braked by stiff actuators
    dof = 3
    root_body = "robot"
    surface_height = 0.0
    angle_dims = (2,)
    planar_base = True
    spec: PlanarSpec
    bounds: Bounds

    @classmethod
    def start_footprint(cls, spec: PlanarSpec) -> RigidBody:
        """The base's footprint at its start pose."""
        return spec.footprint()

    @classmethod
    def check_start(cls, check: Checker, spec: PlanarSpec, bounds: Bounds) -> None:
        """Nothing beyond the footprint checks."""

    def start_config(self, scene: Scene) -> np.ndarray:
        """The start pose (x, y, yaw)."""
        return np.array(self.spec.pose, float)

    def sample_config(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform poses over the bounds (position) and the circle (heading)."""
        b = self.bounds
        return np.column_stack([rng.uniform(*b.x, n), rng.uniform(*b.y, n), rng.uniform(-math.pi, math.pi, n)])

    def trace_point(self, config: np.ndarray) -> tuple[float, float]:
        """The base's centre."""
        return float(config[0]), float(config[1])

    def trace_points(self, configs: np.ndarray) -> np.ndarray:
        """The base's centre for each configuration, (n, 2)."""
        return np.asarray(configs, float)[:, :2].copy()

    def mjcf_actuators(self, scene: Scene) -> str:
        """A stiff position actuator per planar joint, then a velocity actuator per joint."""
        pos = [f'    <position name="robot_{n}_pos" joint="robot_{n}" kp="{KP!r}"/>' for n in _NAMES]
        vel = [f'    <velocity name="robot_{n}_vel" joint="robot_{n}" kv="{KV!r}"/>' for n in _NAMES]
        return "\n".join(pos + vel)

    def mjcf_obstacle_geoms(self, scene: Scene) -> str:
        """None: a planar base brings no obstacles of its own."""
        return ""

    def mjcf_sensors(self, scene: Scene) -> str:
        """None: a planar base's checks need no sensors."""
        return ""

    def hold_control(self, config: np.ndarray) -> np.ndarray:
        """Controls that keep the base still where it is."""
        return np.array([config[0], config[1], config[2], 0.0, 0.0, 0.0])

    def controls(self, actions: list[Action], start: np.ndarray) -> np.ndarray:
        """Per-step controls of a sequence of actions from the pose `start`."""
        lazy = self.lazy_controls(actions, start)
        return lazy.segment(0, lazy.steps)

    def lazy_controls(self, actions: list[Action], start: np.ndarray) -> ChainedControls:
        """The same controls as `controls`, made only as far as a roll-out asks for them (in a cluttered scene
        most candidates stop in their first chunk of steps)."""
        return ChainedControls(self._track, actions, start, 6)

    def _track(self, action: Action, pose: np.ndarray) -> Track:
        """One action's control rows from the base's planned pose `pose` at its start."""
        raise NotImplementedError
