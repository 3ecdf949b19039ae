"""HERB, the household manipulator of the paper's section IV.B: a 7-DOF Barrett WAM pushing on a table.

Configuration: the 7 joint angles (rad). The arm stands beside the table (its base pose `base` = x, y, yaw
of the arm base frame; the shoulder is `SHOULDER_HEIGHT` above the table top). The end-effector (EE, the
tool frame 0.06 m beyond j7, carrying a small paddle) is confined to the plane `plane_height` above the
table, held level: tool z horizontal (the paddle faces along tool z, the push direction), tool x pointing
down. What is left free is the EE's planar pose (x, y, yaw = heading of tool z) and the elbow's swivel.

Controls are joint velocities (the paper's control space). A random action samples a joint velocity within
the velocity limits and a duration (0.5–5 s); at every control node (every `CONTROL_EVERY` physics steps)
the velocity is projected onto the null space of the EE Jacobian's out-of-plane rows (z, roll and pitch
rates) and scaled back into the velocity limits; the drift this first-order step leaves is corrected at the
next node by one Gauss-Newton step back onto the plane. The primitives are resolved-rate IK (damped least squares) along straight EE lines in the plane: transit moves
the EE to a target planar pose; push moves it behind the object on the ray toward the object's target,
palm facing the ray (that transit is its own action), then straight along the ray.

Everything is computed from the kinematics alone (forward kinematics and Jacobian from the joint table in
`JOINTS`, compiled with numba in `wam_ik`, as are the per-node loops), open loop, at the control rate, and
interpolated per physics step with cubic Hermite splines; the arm tracks it with per-joint position
(kp 5e3) and velocity (kv 5e2) actuators, so contact with objects does not stop it. An action stops at the first node where the plan leaves the joint limits,
needs more than a joint velocity limit, or cannot keep the EE on its plane or its line (the action then
has fewer control rows than its nominal steps, and the planner keeps the valid prefix; zero rows when it
fails at once).

Transit targets: the planner passes the robot part of a sampled configuration (7 joints, uniform within
the limits); its EE's planar pose (the tool position's x, y and the heading of tool z, by forward
kinematics) is the transit target. Samples the EE cannot reach level at the plane height end the transit
where the IK fails, i.e. the EE moves along the line toward them as far as it can.

Writing a scene: `joints` must put the EE on the plane, level; `level_joints(ee_pose, base, ...)` finds
such joints for an EE planar pose by IK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rearrange.robots import (
    Action,
    Outline,
    PrimitiveNoise,
    RobotLimits,
    SensorBand,
    finite_number,
    params_have,
    push_geometry,
    wam_ik,
)
from rearrange.robots.wam_kinematics import (
    DEFAULT_PLANE_HEIGHT,
    DEFAULT_TABLE_HEIGHT,
    JOINT_LIMITS,
    JOINTS,
    SHOULDER_HEIGHT,
    TOOL_OFFSET,
    arm_kinematics,
    arm_points,
    base_frame,
    ee_pose,
    forward_kinematics,
    level_joints,
    plane_errors,
    rpy_matrix,
    wrap,
)
from rearrange.scene import Bounds, Checker, RigidBody, Scene

__all__ = [
    "DEFAULT_PLANE_HEIGHT",
    "DEFAULT_TABLE_HEIGHT",
    "JOINTS",
    "JOINT_LIMITS",
    "SHOULDER_HEIGHT",
    "VELOCITY_LIMITS",
    "Herb",
    "HerbSpec",
    "arm_points",
    "ee_pose",
    "forward_kinematics",
    "level_joints",
    "plane_errors",
]

VELOCITY_LIMITS = np.array([0.75, 0.75, 2.0, 2.0, 2.5, 2.5, 2.5])  # rad/s
LINK_MASSES = (9.971, 10.768, 3.875, 1.802, 2.400, 0.124, 0.418, 0.069)  # base, link1 .. link7 (kg)
PADDLE_HALF = (0.03, 0.05, 0.01)  # m, half sizes along tool x (down), y (across), z (push direction)
PADDLE_FRONT = 2 * PADDLE_HALF[2]  # m, from the EE point (tool frame) to the paddle's front face
PADDLE_MASS = 0.3
ARM_FRICTION = 0.5

KP, KV = 5e3, 5e2  # stiff enough that the arm tracks its plan within milliradians while pushing (physics notes)
CONTROL_EVERY = 20  # physics steps per control node (0.1 s at dt 0.005); Hermite-interpolated in between
EE_SPEED = 0.15  # m/s along primitive lines
EE_YAW_RATE = 0.6  # rad/s of EE heading change on a transit
RAMP_TIME = 0.2  # s to reach (and to leave) the cruise speed on a line
RANDOM_DURATION = (0.5, 5.0)  # s, as for KRex (the paper's range)
RANDOM_SPEED_SHARE = 0.9  # a projected random velocity is scaled into this share of the velocity limits
DLS_DAMPING = 1e-2  # damped least squares lambda
CENTERING_GAIN = 0.3  # 1/s, null-space pull of a primitive toward mid-range joints (elbow swivel)
# A node is predicted by an Euler step and projected back by one Gauss-Newton step; if the prediction is off
# by more than this the linearisation has failed (singular, or beyond reach) and the plan stops. The projected
# nodes and the Hermite curve between them stay within ~0.2 mm / 2 mrad of the plane.
PLANE_TOLERANCE = 0.01  # m
TILT_TOLERANCE = 0.05  # rad, the EE's roll / pitch
LINE_TOLERANCE = 0.01  # m (and 0.05 rad heading): a primitive that cannot stay on its line has failed
LIMIT_MARGIN = 1e-3  # rad: plans stop this far inside the joint limits
JAM_TOLERANCE = 0.01  # m: a simulated EE this far off its plane means the arm is blocked (invalid)

_KEYS = ("type", "joints", "base", "table_height", "plane_height")
START_PLANE_TOLERANCE = 5e-3  # m (and rad of tilt): how far off its plane the start EE may be


@dataclass(frozen=True)
class HerbSpec:
    """The arm's `[robot]` table: start joints (rad), the base pose (x, y, yaw) and the table and hand-plane
    heights (m)."""

    joints: tuple[float, ...]
    base: tuple[float, float, float] = (0.0, 0.0, 0.0)
    table_height: float = DEFAULT_TABLE_HEIGHT
    plane_height: float = DEFAULT_PLANE_HEIGHT
    type: str = "herb"

    def summary(self) -> str:
        return f"joints {[round(j, 4) for j in self.joints]}, base at {list(self.base)}"


_MID = JOINT_LIMITS.mean(axis=1)
_HALF_RANGE = (JOINT_LIMITS[:, 1] - JOINT_LIMITS[:, 0]) / 2


# -- the robot ---------------------------------------------------------------------------------------------


class Herb:
    """HERB's arm beside a table. Controls per step: 7 joint position targets, then 7 joint velocity targets."""

    type = "herb"
    default_timestep = 0.005
    default_stop_time = 0.05  # s: its velocity targets ramp down, as a trajectory controller stops (README)
    dof = 7
    root_body = "robot"
    object_half_height = 0.05
    angle_dims = ()  # the joints are limited, they do not wrap
    planar_base = False
    tracking_tolerance = 0.05  # rad; the arm follows its joint plan within ~3 mrad while pushing

    # -- scene file ----------------------------------------------------------------------------------
    @classmethod
    def parse_spec(cls, check: Checker, table: dict) -> HerbSpec:
        """7 start `joints` within the WAM's limits; optional `base` pose and positive `table_height` and
        `plane_height`."""
        check.keys("robot", table, _KEYS, ("type", "joints"))
        joints = check.numbers("robot.joints", table["joints"], 7, "[j1, ..., j7] (rad)")
        for i, (v, (lo, hi)) in enumerate(zip(joints, JOINT_LIMITS)):
            if not lo <= v <= hi:
                check.fail(f"robot.joints[{i}]", f"j{i + 1} = {v!r} is outside its limits [{lo:g}, {hi:g}] rad")
        x, y, yaw = check.numbers("robot.base", table["base"], 3, "[x, y, yaw]") if "base" in table else (0.0,) * 3
        height = check.number("robot.table_height", table.get("table_height", DEFAULT_TABLE_HEIGHT), positive=True)
        plane = check.number("robot.plane_height", table.get("plane_height", DEFAULT_PLANE_HEIGHT), positive=True)
        return HerbSpec(joints=joints, base=(x, y, yaw), table_height=height, plane_height=plane)

    @classmethod
    def start_footprint(cls, spec: HerbSpec) -> RigidBody | None:
        """None: the arm stands beside the table, with no footprint in the bounds."""
        return None

    @classmethod
    def check_start(cls, check: Checker, spec: HerbSpec, bounds: Bounds) -> None:
        """The start must put the end-effector level at its plane height (within 5 mm / 5 mrad).

        Contacts of the arm's links with the table, objects and obstacles are not checked here (that needs
        the physics model); such a start makes every candidate invalid at its first step. (No joint can be
        below the table top when the end-effector is level above it: the shoulder's reach down is limited by
        j2.)
        """
        height, tilt = plane_errors(spec.joints, spec.base, spec.table_height, spec.plane_height)
        if abs(height) > START_PLANE_TOLERANCE:
            check.fail(
                "robot.joints",
                f"the end-effector is {1000 * float(height):+.1f} mm off its plane "
                f"({spec.plane_height:g} m above the table) at the start",
            )
        if tilt > START_PLANE_TOLERANCE:
            check.fail("robot.joints", f"the end-effector is tilted {float(tilt):.3f} rad from level at the start")

    def __init__(self, scene: Scene, timestep: float):
        spec: HerbSpec = scene.robot  # type: ignore[assignment]
        self.spec = spec
        self.timestep = timestep
        self.bounds = scene.bounds
        self.objects = scene.objects
        self.base = tuple(spec.base)
        self.table_height = float(spec.table_height)
        self.plane_height = float(spec.plane_height)
        self.surface_height = self.table_height
        self.kin = arm_kinematics(self.base, self.table_height, self.plane_height)
        wam_ik.compile_loops()
        self._h = CONTROL_EVERY * timestep  # control interval (s)
        self._lo = JOINT_LIMITS[:, 0] + LIMIT_MARGIN
        self._hi = JOINT_LIMITS[:, 1] - LIMIT_MARGIN

    # -- configuration -------------------------------------------------------------------------------
    def start_config(self, scene: Scene) -> np.ndarray:
        return np.array(self.spec.joints, float)

    def sample_config(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform within the joint limits."""
        return rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1], (n, 7))

    def limits(self) -> RobotLimits:
        """Every joint within its limits, and the EE (the `tool_position` sensor) within `JAM_TOLERANCE` of its
        plane: the plan keeps it there to a fraction of a millimetre, so far off means the arm is blocked, e.g.
        pressing an object onto the table from above. The arm stands beside the table: it has no footprint
        in the bounds (its contacts are checked by the world)."""
        return RobotLimits(
            JOINT_LIMITS[:, 0].copy(),
            JOINT_LIMITS[:, 1].copy(),
            band=SensorBand("tool_position", 2, self.kin.plane_z, JAM_TOLERANCE),
        )

    def ee_pose(self, q: np.ndarray) -> np.ndarray:
        """(x, y, z, yaw) of the EE for joints `q` (..., 7)."""
        q = np.asarray(q, float)
        return self.kin.tool_pose(q) if q.ndim == 1 else ee_pose(q, self.base, self.table_height)

    def outline(self, config: np.ndarray) -> Outline:
        """The arm projected onto the table: the polyline through base, shoulder, elbow, wrist and EE (its
        joints marked), and the paddle as a bar across the EE."""
        q = [float(v) for v in config[:7]]
        points = arm_points(q, self.base, self.table_height)[:, :2]
        x, y, _, yaw = ee_pose(q, self.base, self.table_height)
        half = PADDLE_HALF[1]
        c, s = math.cos(yaw), math.sin(yaw)
        paddle = np.array([(x - s * half, y + c * half), (x + s * half, y - c * half)])
        return Outline(polylines=(np.array(points),), bars=(paddle,), joints=True)

    def trace_point(self, config: np.ndarray) -> tuple[float, float]:
        """The end-effector's position on the table."""
        x, y, _, _ = ee_pose([float(v) for v in config[:7]], self.base, self.table_height)
        return float(x), float(y)

    def trace_points(self, configs: np.ndarray) -> np.ndarray:
        """The end-effector's position on the table for each configuration, (n, 2)."""
        return ee_pose(np.asarray(configs, float)[:, :7], self.base, self.table_height)[:, :2]

    # -- model ---------------------------------------------------------------------------------------
    def mjcf_body(self, scene: Scene) -> str:
        """The arm: a fixed base body, then link1..link7 (the WAM joint table) and the paddle on link7.

        Arm geoms have contype 2 / conaffinity 1: they collide with objects and obstacles (type 1) and with
        the table (conaffinity 2), not with each other; objects (type 1) do not collide with the table.
        Their friction (0.5, priority over the objects' default 1.0) is that of a hand on a box; with 1.0 a
        pushed box crept sideways along the paddle by a third of the push distance.
        """
        R0, p0 = base_frame(self.base, self.table_height)
        contact = f'contype="2" conaffinity="1" priority="1" friction="{ARM_FRICTION!r} 0.005 0.0001"'
        arm = f'{contact} rgba="0.75 0.75 0.8 1"'
        hand = f'{contact} rgba="0.9 0.5 0.1 1"'
        m = LINK_MASSES
        # collision primitives (m) in each link's frame, masses split over a link's geoms by volume
        links = [
            [f'<geom type="box" size="0.144 0.177 0.144" pos="0 0 -0.046" mass="{m[1]!r}" {arm}/>'],
            [f'<geom type="box" size="0.066 0.088 0.0625" pos="0 -0.022 0" mass="{m[2]!r}" {arm}/>'],
            [
                f'<geom type="cylinder" size="0.023 0.124" pos="0 0 0.245" mass="{0.25 * m[3]!r}" {arm}/>',
                f'<geom type="box" size="0.076 0.0505 0.0505" pos="0.027 0 0.52" euler="0 -0.78 0" '
                f'mass="{0.75 * m[3]!r}" {arm}/>',
            ],
            [
                f'<geom type="box" size="0.046 0.1305 0.058" pos="-0.045 -0.15 0" mass="{0.97 * m[4]!r}" {arm}/>',
                f'<geom type="cylinder" size="0.0275 0.0165" mass="{0.03 * m[4]!r}" {arm}/>',
            ],
            [f'<geom type="cylinder" size="0.022 0.013" pos="0 0 0.298" mass="{m[5]!r}" {arm}/>'],
            [
                f'<geom type="cylinder" size="0.023 0.0215" mass="{0.9 * m[6]!r}" {arm}/>',
                f'<geom type="cylinder" size="0.01 0.015" mass="{0.1 * m[6]!r}" {arm}/>',
            ],
            [
                f'<geom type="cylinder" size="0.023 0.0075" pos="0 0 0.063" mass="{m[7]!r}" {arm}/>',
                f'<geom name="paddle" type="box" size="{PADDLE_HALF[0]!r} {PADDLE_HALF[1]!r} {PADDLE_HALF[2]!r}" '
                f'pos="0 0 {TOOL_OFFSET + PADDLE_HALF[2]!r}" mass="{PADDLE_MASS!r}" {hand}/>',
                f'<site name="tool" pos="0 0 {TOOL_OFFSET!r}" size="0.005"/>',
            ],
        ]
        lines = [
            f'    <body name="robot" pos="{_xyz(p0)}" quat="{_quat(R0)}">',
            f'      <geom name="base" type="box" size="0.186 0.146 0.084" pos="0.18 0.141 0.081" '
            f'mass="{m[0]!r}" {arm}/>',
        ]
        indent = "      "
        for i, ((xyz, rpy), geoms) in enumerate(zip(JOINTS, links), start=1):
            lines.append(
                f'{indent}<body name="link{i}" pos="{_xyz(xyz)}" quat="{_quat(rpy_matrix(*rpy))}" gravcomp="1">'
            )
            lines.append(f'{indent}  <joint name="robot_j{i}" type="hinge" axis="0 0 1"/>')
            lines += [f"{indent}  {g}" for g in geoms]
            indent += "  "
        for _ in range(7):
            indent = indent[:-2]
            lines.append(f"{indent}</body>")
        lines.append("    </body>")
        return "\n".join(lines)

    def mjcf_actuators(self, scene: Scene) -> str:
        pos = [f'    <position name="robot_j{i}_pos" joint="robot_j{i}" kp="{KP!r}"/>' for i in range(1, 8)]
        vel = [f'    <velocity name="robot_j{i}_vel" joint="robot_j{i}" kv="{KV!r}"/>' for i in range(1, 8)]
        return "\n".join(pos + vel)

    def mjcf_obstacle_geoms(self, scene: Scene) -> str:
        """The table: a box under the world bounds up to the table top. Only the arm collides with it."""
        b = self.bounds
        hx, hy, hz = (b.x[1] - b.x[0]) / 2, (b.y[1] - b.y[0]) / 2, self.table_height / 2
        return (
            f'      <geom name="table" type="box" size="{hx!r} {hy!r} {hz!r}" '
            f'pos="{(b.x[0] + b.x[1]) / 2!r} {(b.y[0] + b.y[1]) / 2!r} {hz!r}" contype="0" conaffinity="2" '
            f'rgba="0.55 0.4 0.25 1"/>'
        )

    def mjcf_sensors(self, scene: Scene) -> str:
        """The tool frame's world position, for the plane check of `limits`."""
        return '    <framepos name="tool_position" objtype="site" objname="tool"/>'

    def hold_control(self, config: np.ndarray) -> np.ndarray:
        """Hold the joints where they are, at zero velocity."""
        return np.concatenate([np.asarray(config, float)[:7], np.zeros(7)])

    # -- actions -------------------------------------------------------------------------------------
    def random_actions(self, rng: np.random.Generator, n: int) -> list[Action]:
        """Joint velocities uniform within the velocity limits, durations uniform in 0.5–5 s; the velocity is
        projected onto the in-plane motions when the controls are made, and ramps up and down in 0.2 s."""
        qdot = rng.uniform(-VELOCITY_LIMITS, VELOCITY_LIMITS, (n, 7))
        duration = rng.uniform(*RANDOM_DURATION, n)
        steps = np.maximum(1, np.round(duration / self.timestep)).astype(int)
        return [
            Action(
                "random",
                {"qdot": [float(v) for v in qdot[i]], "duration": float(steps[i] * self.timestep)},
                int(steps[i]),
            )
            for i in range(n)
        ]

    def random_action_bounds(self) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], tuple[float, float]]:
        """The box `random_actions` samples uniformly (per-joint velocity bounds) and the duration range in
        seconds. Optional hook, used by the OMPL baselines."""
        return {"qdot": (-VELOCITY_LIMITS, VELOCITY_LIMITS)}, RANDOM_DURATION

    def config_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint limits (low, high). Optional hook, used by the OMPL baselines for their state space."""
        return JOINT_LIMITS[:, 0].copy(), JOINT_LIMITS[:, 1].copy()

    def transit(self, rng, start, target, noise: PrimitiveNoise | None) -> list[Action]:
        """Move the EE along a straight line in its plane to the planar pose of the configuration `target`
        (7 joints; or an EE pose (x, y, yaw) if 3 values are given), jittered by `noise`."""
        target = np.asarray(target, float)
        goal = np.array(self.ee_pose(target)[[0, 1, 3]] if len(target) == 7 else target[:3])
        if noise is not None:
            goal[:2] += rng.normal(0.0, noise.target_position, 2)
            goal[2] += rng.normal(0.0, noise.target_yaw)
        goal[2] = wrap(goal[2])
        begin = self.ee_pose(start)[[0, 1, 3]]
        steps = self._transit_steps(begin, goal)
        if steps == 0:
            return []
        return [Action("transit", {"target": [float(g) for g in goal]}, steps)]

    def push(
        self, rng, start, object_index, object_pose, target_xy, noise: PrimitiveNoise | None, turn: float = 0.0
    ) -> list[Action]:
        """Transit to a pose behind the object on the ray toward `target_xy` (moved sideways by `turn`, see
        `push_geometry`), palm facing the ray, then move the EE straight along the ray."""
        body = self.objects[object_index]
        push = push_geometry(
            rng, body, object_pose, target_xy, noise, PADDLE_FRONT, turn=turn, pusher_half_width=PADDLE_HALF[1]
        )
        if push is None:
            return []
        steps = self._line_steps(push.drive / EE_SPEED)
        return self.transit(None, start, push.behind, None) + [push.push_action(steps, body.name)]

    def steer(self, start: np.ndarray, target: np.ndarray) -> list[list[Action]]:
        """Noise-free ways from joints `start` to the EE pose of `target` (7 joints, or an EE pose x, y, yaw):
        the straight-line transit in the plane. Used by the shortcutter (`rearrange.shortcut`)."""
        return [self.transit(None, start, target, None)]

    def controls(self, actions: list[Action], start: np.ndarray) -> np.ndarray:
        """Per-step controls (7 position targets, 7 velocity targets) of a sequence of actions from joints
        `start`. Stops at the first action whose plan fails (fewer rows than the actions' steps)."""
        lazy = self.lazy_controls(actions, start)
        return lazy.segment(0, lazy.steps)

    def lazy_controls(self, actions: list[Action], start: np.ndarray) -> ArmControls:
        """The same controls as `controls`, each action planned only when a roll-out reaches it."""
        return ArmControls(self, actions, start)

    def params_valid(self, action_type: str, params: dict) -> bool:
        """Whether `params` (from a path file) carry what `controls` needs for this action type (a random
        action's `duration`, where its speed ramps down to zero, is optional)."""
        if action_type == "random" and "duration" in params and not finite_number(params["duration"]):
            return False
        return params_have(
            params,
            {"random": {"qdot": 7}, "transit": {"target": 3}, "push": {"start": 3, "distance": 0}}.get(action_type),
        )

    # -- trajectories --------------------------------------------------------------------------------
    def plan(self, action: Action, start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-step joint positions and velocities (steps, 7) of one action from joints `start`; fewer than
        `action.steps` rows where the plan fails (joint limit, velocity limit, off the plane or line)."""
        if action.type == "random":
            duration = action.params.get("duration")
            nodes, rates = self._random_nodes(
                start,
                np.array(action.params["qdot"], float),
                action.steps,
                None if duration is None else float(duration),
            )
        elif action.type == "transit":
            begin = self.ee_pose(start)[[0, 1, 3]]
            goal = np.array(action.params["target"], float)
            nodes, rates = self._line_nodes(start, begin, goal, self._cruise_time(begin, goal), action.steps)
        elif action.type == "push":
            begin = np.array(action.params["start"], float)
            d = float(action.params["distance"])
            goal = begin + np.array([d * math.cos(begin[2]), d * math.sin(begin[2]), 0.0])
            nodes, rates = self._line_nodes(start, begin, goal, d / EE_SPEED, action.steps)
        else:
            raise ValueError(f"unknown action type {action.type!r}")
        return self._interpolate(nodes, rates, action.steps)

    def _transit_steps(self, begin: np.ndarray, goal: np.ndarray) -> int:
        return self._line_steps(self._cruise_time(begin, goal))

    def _line_steps(self, cruise: float) -> int:
        """Steps of a line whose cruise takes `cruise` s (plus the time the ramps add)."""
        return int(math.ceil((cruise + min(RAMP_TIME, cruise)) / self.timestep - 1e-9))

    @staticmethod
    def _cruise_time(begin: np.ndarray, goal: np.ndarray) -> float:
        """Time of a line at the EE's cruise speed and heading rate, whichever is slower."""
        length = float(np.hypot(goal[0] - begin[0], goal[1] - begin[1]))
        turn = abs(wrap(float(goal[2] - begin[2])))
        return max(length / EE_SPEED, turn / EE_YAW_RATE)

    def _nodes_needed(self, steps: int) -> int:
        return (steps - 1) // CONTROL_EVERY + 2 if steps > 0 else 0  # the last row's time needs the node after

    def _random_nodes(
        self, q: np.ndarray, u: np.ndarray, steps: int, duration: float | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Control nodes of a random action: the joint velocity `u` projected onto the null space of the
        out-of-plane Jacobian rows and scaled into `RANDOM_SPEED_SHARE` of the limits. Each node after the
        first is first predicted (Euler) and then projected back onto the plane by one Gauss-Newton step (the
        drift correction). The speed ramps up over `RAMP_TIME` from the start and, if the nominal `duration`
        is known, down to zero at its end (the profile depends on the params only, so a truncated action is a
        prefix). Compiled: `wam_ik.random_nodes`."""
        nodes, rates, count = wam_ik.random_nodes(
            np.array(q, float),
            np.ascontiguousarray(u, float),
            self._nodes_needed(steps),
            math.nan if duration is None else duration,
            self._h,
            RAMP_TIME,
            RANDOM_SPEED_SHARE,
            PLANE_TOLERANCE,
            TILT_TOLERANCE,
            self._lo,
            self._hi,
            VELOCITY_LIMITS,
            *self.kin.chain,
        )
        return nodes[:count], rates[:count]

    def _line_nodes(
        self, q: np.ndarray, begin: np.ndarray, goal: np.ndarray, cruise: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Control nodes of a straight EE line from planar pose `begin` to `goal`, by resolved-rate damped
        least squares with joint centering in the null space. The reference moves with a trapezoidal speed
        profile: `cruise` s at full speed, ramps of `RAMP_TIME` up and down (a sudden stop kicks a pushed
        box away). Each node after the first is predicted (Euler) and then corrected onto the reference pose
        by one DLS step. Compiled: `wam_ik.line_nodes`."""
        delta = np.array([goal[0] - begin[0], goal[1] - begin[1], wrap(float(goal[2] - begin[2]))])
        nodes, rates, count = wam_ik.line_nodes(
            np.array(q, float),
            np.ascontiguousarray(begin, float),
            delta,
            float(cruise),
            self._nodes_needed(steps),
            self._h,
            RAMP_TIME,
            DLS_DAMPING,
            CENTERING_GAIN,
            _MID,
            _HALF_RANGE,
            PLANE_TOLERANCE,
            TILT_TOLERANCE,
            LINE_TOLERANCE,
            self._lo,
            self._hi,
            VELOCITY_LIMITS,
            *self.kin.chain,
        )
        return nodes[:count], rates[:count]

    def _interpolate(self, nodes: np.ndarray, rates: np.ndarray, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Cubic Hermite interpolation of the nodes (positions and rates) for physics steps 1..steps.

        Row j targets the plan at time (j - 1) dt, the start of its step: position actuators pull toward the
        target during the step, so the arm arrives at the plan's pose for time j dt (targets for the end of
        the step would make the arm run one step ahead of its plan). Rows reach as far as the nodes do, and
        stop before the first one whose velocity would exceed a limit.
        """
        return wam_ik.hermite(
            np.ascontiguousarray(nodes), np.ascontiguousarray(rates), steps, CONTROL_EVERY, self._h, VELOCITY_LIMITS
        )


class ArmControls:
    """Per-step controls of a sequence of arm actions from joints `start`, each action planned (`Herb.plan`)
    only when a roll-out first asks for its rows: a push whose transit meets an obstacle is never planned,
    and the roll-out threads plan while the others step. `steps` is the actions' nominal length; where an
    action's plan fails the sequence ends, and `segment` returns fewer rows than asked from there on."""

    def __init__(self, arm: Herb, actions: list[Action], start: np.ndarray):
        self._arm = arm
        self._actions = list(actions)
        self.steps = sum(a.steps for a in self._actions)
        self._q = np.asarray(start, float)[:7]  # where the next action starts
        self._rows = np.empty((self.steps, 14))  # rows [0, self._made) are made
        self._made = 0
        self._planned = 0  # actions planned so far
        self._ended = False  # an action's plan failed: no rows after it

    def segment(self, begin: int, end: int) -> np.ndarray:
        """Rows [begin, end) of the controls, fewer where the sequence ends first."""
        while self._made < end and not self._ended and self._planned < len(self._actions):
            action = self._actions[self._planned]
            self._planned += 1
            pos, vel = self._arm.plan(action, self._q)
            if len(pos):
                self._rows[self._made : self._made + len(pos), :7] = pos
                self._rows[self._made : self._made + len(pos), 7:] = vel
                self._made += len(pos)
                self._q = pos[-1]
            self._ended = len(pos) < action.steps
        return self._rows[begin : min(end, self._made)]


def _xyz(v) -> str:
    return " ".join(repr(float(c)) for c in v)


def _quat(R: np.ndarray) -> str:
    """MuJoCo quaternion (w x y z) of a rotation matrix (Shepperd's method: stable for every rotation)."""
    t = np.trace(R)
    if t > max(R[0, 0], R[1, 1], R[2, 2]):
        w = math.sqrt(1.0 + t) / 2
        x, y, z = (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        v = np.empty(3)
        v[i] = math.sqrt(max(0.0, 1.0 + R[i, i] - R[j, j] - R[k, k])) / 2
        w = (R[k, j] - R[j, k]) / (4 * v[i])
        v[j] = (R[j, i] + R[i, j]) / (4 * v[i])
        v[k] = (R[k, i] + R[i, k]) / (4 * v[i])
        x, y, z = v
    return " ".join(repr(round(float(c), 15)) for c in (w, x, y, z))
