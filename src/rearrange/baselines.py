"""Peer baselines: OMPL's kinodynamic planners (`ompl.control.RRT`, `KPIECE1`, `EST`) on our physics.

`plan_baseline` runs one of them through `ompl.control.SimpleSetup` and returns a `PlanResult` like
`plan_with`, so `solve`'s verification by replay, the path JSON and the renderer work unchanged. They only
ever propagate random robot controls: they are robot-centric planners with OMPL's own tree, sampling and
(for KPIECE1) cell-based exploration, and no object-centric primitives.

How our model maps onto OMPL's:

* State space: a compound space of the robot (SE2 for a planar base, bounds = the scene bounds; otherwise a
  RealVectorStateSpace of its dof with the bounds of the robot's optional `config_bounds()` hook), then one
  SE2 per object. OMPL holds headings wrapped to [-pi, pi) for its metric; the exact configuration each
  state stands for (our joints are continuous, yaw may wind past pi) is kept in a table keyed by the OMPL
  state's values, so every roll-out starts from exactly the configuration the replay will reach.
* Control space: the robot's random action, (params..., duration in seconds), with the box of the robot's
  `random_action_bounds()` hook; OMPL's uniform control sampler then draws the same distribution as
  `robot.random_actions` (a uniform box; the duration becomes round(d / timestep) steps the same way).
  The bindings offer no Python `ControlSampler`, which is why the duration is a control dimension.
* Duration: OMPL propagates a control in steps of the propagation step size, calling the propagator once
  per step. Cutting an action into 0.1 s pieces would roll each piece out and settle it on its own (a
  stop-and-go car, and nothing our replay reproduces), so one OMPL step is one whole action: step size
  1, min = max control duration 1 step, and the propagator rolls the action out for its sampled duration.
  OMPL's control durations of a solution are therefore meaningless (all 1); the actions carry the time.
* Validity and truncation: the propagator rolls the action out through `World.simulate`, which checks
  every physics step, truncates at the first invalid one (minus the back-off) and settles, exactly as for
  our planner. A truncated roll-out is a valid motion that ends early: OMPL gets its settled end state,
  and the edge records the truncated action. A discarded roll-out (invalid at once, or unstable while
  settling) writes NaN into the result state; the validity checker accepts only states our propagator
  produced (and the start), so OMPL's `propagateWhileValid` reports 0 steps and the motion is dropped.
* Goal: a `GoalSampleableRegion` whose distanceGoal is our planner's gap to the goal conditions
  (`GoalTest.gap`: for one disk goal, max(0, |centre - goal| - r)). OMPL tests `distanceGoal < threshold`,
  so the threshold is the smallest positive double: satisfied exactly when every condition holds. The goal is tested at the end states of motions only
  (our planner also cuts a candidate where it passes through the goal). RRT's goal bias samples this
  region like our planner's goal bias: everything uniform, the goal's object uniform in the goal disk.
* Metric (RRT's nearest neighbour): OMPL's compound distance, a weighted sum of per-body SE2 distances,
  with `MetricWeights` as the weights (robot, target, other objects; headings relative to positions).
* KPIECE1 and EST projection: the goal's object (x, y) and, for a planar base, the robot (x, y); 0.5 m
  cells. EST grows from the motions of the least crowded cells of this grid. The goal bias of KPIECE1 and
  EST (0.05 each) is not reachable from the Python bindings.
* Determinism: `ompl.util.RNG.setSeed(seed + 1)` (OMPL ignores 0) right before any OMPL object of the run
  is made, and our Generator (goal samples) from `seed`. The planners are single-threaded and the
  physics is deterministic, so a run that ends on a solution or on `max_iterations` is reproducible bit
  for bit; a run ended by the time limit stops after a machine-dependent number of iterations.
* Statistics: one OMPL iteration of each planner propagates one control, so `iterations` = `candidates`
  = propagations; `nodes` = vertices of OMPL's planner data at the end. KPIECE1 keeps a motion only if it
  ends in a sparsely covered cell (or by a 5% chance), so its `nodes` is well below its propagations;
  live progress reports the states propagated so far as nodes (the tree is not readable mid-solve).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from ompl import base as ob
from ompl import control as oc
from ompl import util as ou

from rearrange.goals import GoalTest
from rearrange.planner import Edge, PlannerOptions, PlanResult, PlanStats, Progress, Propagator, sample_configuration
from rearrange.robots import Action, Robot
from rearrange.scene import Scene
from rearrange.state import StateLayout

__all__ = ["BASELINES", "control_ranges", "ompl_seed", "plan_baseline"]

# Planner name -> OMPL control planner class name. OMPL's SST and PDST cannot be driven from Python: its
# bindings (2.0.1) export `ompl.control.SST` and `ompl.control.PDST` without a constructor, and planners
# have no allocator by name.
BASELINES = {"ompl-rrt": "RRT", "ompl-kpiece": "KPIECE1", "ompl-est": "EST"}

PROJECTION_CELL = 0.5  # m, KPIECE1 grid cell per projected coordinate
_EXACT = ob.PlannerStatus.EXACT_SOLUTION
_NAN = float("nan")


def ompl_seed(seed: int) -> int:
    """OMPL's seed for our seed: a positive 32-bit value (OMPL ignores a seed of 0)."""
    return seed % (2**32 - 1) + 1


def control_ranges(robot: Robot) -> tuple[dict[str, tuple], tuple[float, float]]:
    """The uniform box of the robot's random actions: (low, high) per parameter (numbers, or equal-length
    sequences for a vector parameter such as joint velocities), and the duration range in seconds."""
    hook = getattr(robot, "random_action_bounds", None)
    if hook is None:
        raise ValueError(f"robot {robot.type!r} has no random_action_bounds(): the OMPL baselines need it")
    params, duration = hook()
    return dict(params), (float(duration[0]), float(duration[1]))


class _Controls:
    """OMPL control vectors <-> our random actions: the parameters flattened, then the duration (s)."""

    def __init__(self, robot: Robot):
        params, self.duration = control_ranges(robot)
        self.dt = robot.timestep
        self.slots: list[tuple[str, int, int | None]] = []  # name, first index, length (None: a number)
        self.low: list[float] = []
        self.high: list[float] = []
        for name, (low, high) in params.items():
            low, high = np.atleast_1d(np.asarray(low, float)), np.atleast_1d(np.asarray(high, float))
            vector = np.ndim(params[name][0]) > 0
            self.slots.append((name, len(self.low), len(low) if vector else None))
            self.low += low.tolist()
            self.high += high.tolist()
        self.n = len(self.low)

    def space(self, state_space) -> oc.RealVectorControlSpace:
        bounds = ob.RealVectorBounds(self.n + 1)
        for i, (low, high) in enumerate(zip(self.low + [self.duration[0]], self.high + [self.duration[1]])):
            bounds.setLow(i, low)
            bounds.setHigh(i, high)
        space = oc.RealVectorControlSpace(state_space, self.n + 1)
        space.setBounds(bounds)
        return space

    def action(self, control) -> Action:
        values = [float(control[i]) for i in range(self.n + 1)]
        params = {name: (values[k] if size is None else values[k : k + size]) for name, k, size in self.slots}
        # the duration becomes steps exactly as random_actions rounds it
        return Action("random", params, max(1, int(np.round(values[self.n] / self.dt))))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class _Layout:
    """Our configuration vector <-> OMPL compound states (robot first, then one SE2 per object)."""

    def __init__(self, scene: Scene, robot: Robot):
        self.dof = robot.dof
        self.n_objects = len(scene.objects)
        self.state = StateLayout(robot.dof, self.n_objects)
        self.planar = bool(robot.planar_base)
        if not self.planar and not hasattr(robot, "config_bounds"):
            raise ValueError(
                f"robot {robot.type!r} is not a planar base and has no config_bounds(): "
                "the OMPL baselines need its joint bounds"
            )
        self.angles = {self.state.yaw_column(i) for i in range(self.n_objects)}
        if self.planar:
            self.angles.add(2)

    def values(self, config: np.ndarray) -> tuple[float, ...]:
        """The OMPL state values of a configuration (headings wrapped): also the state's table key."""
        return tuple(_wrap(float(v)) if i in self.angles else float(v) for i, v in enumerate(config))

    def read(self, state) -> tuple[float, ...]:
        out = []
        robot = state[0]
        if self.planar:
            out += [robot.getX(), robot.getY(), robot.getYaw()]
        else:
            out += [robot[j] for j in range(self.dof)]
        for i in range(self.n_objects):
            s = state[1 + i]
            out += [s.getX(), s.getY(), s.getYaw()]
        return tuple(out)

    def write(self, state, values) -> None:
        robot = state[0]
        if self.planar:
            robot.setXY(values[0], values[1])
            robot.setYaw(values[2])
        else:
            for j in range(self.dof):
                robot[j] = values[j]
        for i in range(self.n_objects):
            s, k = state[1 + i], self.state.object_columns(i).start
            s.setXY(values[k], values[k + 1])
            s.setYaw(values[k + 2])

    def invalidate(self, state) -> None:
        if self.planar:
            state[0].setX(_NAN)
        else:
            state[0][0] = _NAN


def _se2(bounds, heading_weight: float) -> ob.SE2StateSpace:
    space = ob.SE2StateSpace()
    b = ob.RealVectorBounds(2)
    b.setLow(0, bounds.x[0])
    b.setHigh(0, bounds.x[1])
    b.setLow(1, bounds.y[0])
    b.setHigh(1, bounds.y[1])
    space.setBounds(b)
    space.setSubspaceWeight(1, heading_weight)  # SO2 relative to the R2 part (weight 1)
    return space


def _state_space(scene: Scene, robot: Robot, layout: _Layout, options: PlannerOptions) -> ob.CompoundStateSpace:
    w = options.weights
    space = ob.CompoundStateSpace()
    if layout.planar:
        space.addSubspace(_se2(scene.bounds, w.robot_heading / w.robot), w.robot)
    else:
        low, high = (np.asarray(v, float) for v in robot.config_bounds())  # type: ignore[attr-defined]
        joints = ob.RealVectorStateSpace(layout.dof)
        b = ob.RealVectorBounds(layout.dof)
        for j in range(layout.dof):
            b.setLow(j, float(low[j]))
            b.setHigh(j, float(high[j]))
        joints.setBounds(b)
        space.addSubspace(joints, w.robot)
    named = set(GoalTest(scene, layout.state).condition_objects)
    for i in range(layout.n_objects):
        weight = w.target if i in named else w.objects
        space.addSubspace(_se2(scene.bounds, w.object_heading / weight), weight)
    return space


class _TargetProjection(ob.ProjectionEvaluator):
    """KPIECE1's projection: the goal's object (x, y), then the robot's (x, y): a planar base's position, or
    an arm's end effector (its optional `ee_pose(q)` hook); the object alone if neither is known."""

    def __init__(self, space, target: int, layout: _Layout, robot: Robot):
        super().__init__(space)
        self._target = 1 + target
        self._planar = layout.planar
        self._dof = layout.dof
        self._ee = None if layout.planar else getattr(robot, "ee_pose", None)

    def getDimension(self) -> int:
        return 4 if self._planar or self._ee is not None else 2

    def project(self, state, projection) -> None:
        t = state[self._target]
        projection[0] = t.getX()
        projection[1] = t.getY()
        if self._planar:
            r = state[0]
            projection[2] = r.getX()
            projection[3] = r.getY()
        elif self._ee is not None:
            q = state[0]
            ee = self._ee(np.array([q[j] for j in range(self._dof)]))
            projection[2] = float(ee[0])
            projection[3] = float(ee[1])


class _GoalRegion(ob.GoalSampleableRegion):
    """Every goal condition met (`gap` of a state is 0); samples like our planner's goal bias."""

    def __init__(self, si, gap: Callable, sample: Callable, write: Callable):
        super().__init__(si)
        self.setThreshold(math.ulp(0.0))  # satisfied iff distanceGoal == 0 (OMPL tests d < threshold)
        self._gap, self._sample, self._write = gap, sample, write

    def distanceGoal(self, state) -> float:
        return self._gap(state)

    def sampleGoal(self, state) -> None:
        self._write(state, self._sample())

    def maxSampleCount(self) -> int:
        return 1 << 30


class _Propagation:
    """OMPL's state propagator and validity checker: whole random actions rolled out through our World.

    `nodes` maps an OMPL state's values to (exact configuration, steps the action into it kept)."""

    def __init__(
        self, scene: Scene, robot: Robot, world: Propagator, layout: _Layout, controls: _Controls, start: np.ndarray
    ):
        self.robot, self.world, self.layout, self.controls = robot, world, layout, controls
        self.goal_test = GoalTest(scene, layout.state)
        self.nodes: dict[tuple[float, ...], tuple[np.ndarray, int]] = {layout.values(start): (start, 0)}
        self.best = self.goal_distance(start)
        self.stats = PlanStats(propagate_time=0.0)

    def goal_distance(self, config: np.ndarray) -> float:
        """How far a configuration is from meeting every goal condition (0 when it does)."""
        return self.goal_test.gap(config)

    def __call__(self, start, control, duration, result) -> None:
        t0 = time.perf_counter()
        st = self.stats
        config, _ = self.nodes[self.layout.read(start)]
        action = self.controls.action(control)
        per_step = self.robot.controls([action], self.layout.state.robot(config))
        out = self.world.simulate(config[None], [per_step])
        st.candidates += 1
        st.random_candidates += 1
        st.physics_steps += out.steps_simulated
        st.physics_time += out.physics_seconds
        st.physics_thread_time += out.thread_seconds
        if out.reason[0] > 0:
            st.count_invalid(self.world.reason_names[int(out.reason[0])])
        end = out.end[0].copy()
        values = self.layout.values(end)
        # A candidate that ends on a state the tree already holds adds nothing, and its entry would replace
        # that state's own (the steps of the action into it): e.g. an arm whose random action ramps up from
        # rest and is cut after its first step settles exactly where it started.
        if not out.ok[0] or values in self.nodes:
            st.discarded_candidates += 1
            st.failed_extensions += 1
            self.layout.invalidate(result)
        else:
            if out.valid_steps[0] < action.steps:
                st.truncated_candidates += 1
            self.layout.write(result, values)
            self.nodes[values] = (end, int(out.valid_steps[0]))
            self.best = min(self.best, self.goal_distance(end))
        st.propagate_time = (st.propagate_time or 0.0) + time.perf_counter() - t0

    def valid(self, state) -> bool:
        """Only the start and states our propagator produced are valid (a discarded one holds NaN)."""
        return self.layout.read(state) in self.nodes


def plan_baseline(
    scene: Scene,
    robot: Robot,
    world: Propagator,
    start: np.ndarray,
    options: PlannerOptions,
    progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PlanResult:
    """Run the OMPL planner `BASELINES[options.name]` until an exact solution, the time limit,
    `max_iterations` propagations or `should_stop()` (OMPL checks these once per iteration)."""
    if options.name not in BASELINES:
        raise ValueError(f"unknown baseline {options.name!r} (known: {', '.join(BASELINES)})")
    now = options.now
    t_start = now()
    start = np.asarray(start, float)
    layout = _Layout(scene, robot)
    controls = _Controls(robot)
    prop = _Propagation(scene, robot, world, layout, controls, start)
    stats = prop.stats
    stats.ompl_planner = BASELINES[options.name]

    def finish(solved: bool, edges: list[Edge], nodes: int) -> PlanResult:
        stats.iterations = stats.candidates
        stats.nodes = nodes
        stats.best_distance = 0.0 if solved else prop.best
        stats.plan_time = now() - t_start
        if progress is not None:
            progress(Progress(stats.plan_time, stats.iterations, nodes, stats.best_distance))
        return PlanResult(solved, start, edges, stats)

    if prop.best == 0.0:  # the start is already a goal state
        stats.ompl_status = "Exact solution"
        return finish(True, [], 1)

    _seed_ompl(options.seed)
    problem = _OmplProblem.build(scene, robot, layout, controls, prop, start, options)
    last_report = [-1.0]

    def terminate() -> bool:
        elapsed = now() - t_start
        if progress is not None and elapsed - last_report[0] >= 0.25:
            last_report[0] = elapsed
            progress(Progress(elapsed, stats.candidates, len(prop.nodes), prop.best))
        return (
            elapsed >= options.time_limit
            or (options.max_iterations is not None and stats.candidates >= options.max_iterations)
            or (should_stop is not None and should_stop())
        )

    status = problem.solve(terminate)
    stats.ompl_status = status.asString()
    ss = problem.setup
    data = ob.PlannerData(ss.getSpaceInformation())
    ss.getPlannerData(data)
    solved = status.getStatus() == _EXACT and ss.haveExactSolutionPath()
    edges = _solution_edges(ss.getSolutionPath(), prop, layout, controls) if solved else []
    return finish(solved, edges, data.numVertices())


def _seed_ompl(seed: int) -> None:
    """Seed OMPL's global random number generator from the run's seed."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # setSeed complains when an earlier run in this process drew seeds
    try:
        ou.RNG.setSeed(ompl_seed(seed))
    finally:
        ou.setLogLevel(level)


@dataclass
class _OmplProblem:
    """The OMPL problem of one run, and every object it refers to: OMPL keeps raw pointers to the
    projection and the goal, so they must live as long as the setup."""

    setup: Any  # oc.SimpleSetup
    projection: _TargetProjection
    goal: _GoalRegion
    planner: Any
    start_state: Any

    @classmethod
    def build(
        cls,
        scene: Scene,
        robot: Robot,
        layout: _Layout,
        controls: _Controls,
        prop: _Propagation,
        start: np.ndarray,
        options: PlannerOptions,
    ) -> _OmplProblem:
        """State and control spaces, propagator, validity checker, start, goal region and planner."""
        rng = np.random.default_rng(options.seed)
        space = _state_space(scene, robot, layout, options)
        projection = _TargetProjection(space, scene.target_index, layout, robot)
        space.registerDefaultProjection(projection)
        ss = oc.SimpleSetup(controls.space(space))
        si = ss.getSpaceInformation()
        ss.setStatePropagator(prop)
        ss.setStateValidityChecker(prop.valid)
        si.setPropagationStepSize(1.0)  # one OMPL step = one whole action (see the module doc)
        si.setMinMaxControlDuration(1, 1)
        start_state = space.allocState()
        layout.write(start_state, layout.values(start))
        ss.setStartState(start_state)

        def sample_goal() -> tuple[float, ...]:
            return layout.values(sample_configuration(rng, robot, scene, 1.0, prop.goal_test))

        def gap(state) -> float:
            return prop.goal_test.gap(np.array(layout.read(state)))

        goal = _GoalRegion(si, gap, sample_goal, layout.write)
        ss.setGoal(goal)
        if options.name == "ompl-rrt":
            planner = oc.RRT(si)
            planner.setGoalBias(options.goal_bias)
        elif options.name == "ompl-est":
            planner = oc.EST(si)
        else:
            planner = oc.KPIECE1(si)
        ss.setPlanner(planner)
        return cls(ss, projection, goal, planner, start_state)

    def solve(self, terminate: Callable[[], bool]) -> Any:
        """Set up, then plan until `terminate()`; returns OMPL's planner status."""
        level = ou.getLogLevel()
        ou.setLogLevel(ou.LogLevel.LOG_WARN)  # no "Info:" lines on the console
        try:
            self.setup.setup()
            for d in range(self.projection.getDimension()):  # after setup, which infers default cell sizes
                self.projection.setCellSizes(d, PROJECTION_CELL)
            return self.setup.solve(ob.PlannerTerminationCondition(terminate))
        finally:
            ou.setLogLevel(level)


def _solution_edges(path: Any, prop: _Propagation, layout: _Layout, controls: _Controls) -> list[Edge]:
    """The solution path as edges: each control's action, truncated where its propagation was."""
    edges = []
    for control, state in zip(path.getControls(), path.getStates()[1:]):
        config, steps = prop.nodes[layout.read(state)]
        action = controls.action(control)
        edges.append(Edge((action.truncated(steps) if steps < action.steps else action,), config.copy()))
    return edges
