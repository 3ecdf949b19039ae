"""MuJoCo physics for one scene: the compiled model (its MJCF from `rearrange.mjcf`), batched roll-outs and validity.

This is the only module that imports `mujoco`. The planner's state is a configuration vector (the robot's
joints followed by x, y, yaw of every object), which is exactly the model's `qpos`: every object body sits
at the origin with planar joints, so a slide joint's value is the absolute coordinate.

A candidate is an open-loop array of per-step controls. `World.simulate` hands a batch of candidates to its
roll-out threads, each with its own `MjData` and `mujoco.rollout.Rollout`. A thread rolls one candidate
out at a time in growing chunks, so an invalid candidate stops at the end of its chunk, and while one
thread is between chunks (making controls, checking validity, in Python) the other keeps stepping: in
lock-step batches, every thread waited for the batch's slowest candidate and for the Python between
chunks. Each surviving candidate then settles with the robot brought to rest (`stop_time`), and its end
configuration is stored with velocities zero.
"""

from __future__ import annotations

import copy
import functools
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import mujoco
import mujoco.rollout
import numpy as np

from rearrange.mjcf import build_mjcf
from rearrange.robots import Robot, default_stop_time, default_timestep, settle_controls, start_configuration
from rearrange.scene import Scene
from rearrange.state import StateLayout
from rearrange.validity import INVALID_REASONS, StepChecks, compile_checks, first_invalid_steps

__all__ = [
    "CLUTTER_OBJECTS",
    "INVALID_REASONS",
    "PhysicsOptions",
    "Rollouts",
    "World",
    "perturbed_model",
    "physics_for",
]


@dataclass(frozen=True)
class PhysicsOptions:
    """Simulation settings (see the physics notes in the README for how they were measured)."""

    timestep: float = 0.01
    settle_time: float = 0.15  # the robot at rest after each candidate so objects come to rest
    # Roll-out granularity: a candidate that fails stops costing steps at the end of its chunk. Chunks double
    # from the first to the last length, since most failures come early (a transit from near a wall);
    # BENCHMARKS.md, "Roll-out chunks and the end of a candidate", compares schedules.
    first_chunk_steps: int = 25
    chunk_steps: int = 200
    backoff_time: float = 0.05  # a truncated candidate ends this long before its first invalid step
    # ... and also gives up this share of the steps it took before it (a robust plan's margin for a robot that
    # runs faster than commanded: its overshoot grows with the distance travelled)
    backoff_share: float = 0.0
    max_penetration: float = 0.02  # m; deeper contact is physically infeasible
    # m; a robot closer than this to a static obstacle counts as touching it, and a footprint closer than this
    # to the world bounds as leaving them (a planning margin for robust plans; 0 is the physical rule)
    clearance: float = 0.0
    # m; the same margin to the robot's own static obstacles (HERB's table), apart from `clearance` since an
    # arm that pushes along a table stands close to it by design
    surface_clearance: float = 0.0
    # share of the robot's tracking tolerance a step may use before the robot counts as blocked (a robust
    # plan's margin for objects heavier than believed; 1 is the physical rule)
    tracking_share: float = 1.0
    nthread: int = 2
    # MuJoCo's island sleeping: bodies at rest stop being simulated until something touches them, which makes
    # a step in resting clutter cheaper; it changes the dynamics a little, so a path replays with the setting it
    # was planned with (the path file records it)
    sleep: bool = False
    solver_iterations: int = 20
    ls_iterations: int = 10
    # s; after its actions the robot comes to rest along its last command over this time, instead of being
    # held at once where it stands (`robots.settle_controls`)
    stop_time: float = 0.0

    def physical(self) -> PhysicsOptions:
        """These options without the planning margins in the validity check (the physical rule)."""
        return replace(self, clearance=0.0, surface_clearance=0.0, tracking_share=1.0)

    @property
    def settle_steps(self) -> int:
        return max(1, round(self.settle_time / self.timestep))

    @property
    def stop_steps(self) -> int:
        return max(0, round(self.stop_time / self.timestep))

    @property
    def backoff_steps(self) -> int:
        # at most one chunk back, as it was when a roll-out kept only its last chunk
        return min(self.first_chunk_steps, self.chunk_steps, max(0, round(self.backoff_time / self.timestep)))

    def kept_before(self, invalid: int) -> int:
        """How many steps a candidate whose first invalid step is `invalid` keeps: those up to `backoff_steps`
        before it, less `backoff_share` of them (at least none)."""
        return max(0, invalid - self.backoff_steps - round(self.backoff_share * invalid))


# From this many objects on, island sleeping is on by default: in resting clutter a step costs less with it,
# while with a few objects it costs as much or more (BENCHMARKS.md, "Physics in clutter")
CLUTTER_OBJECTS = 7


def physics_for(scene: Scene, *, sleep: bool | None = None, stop_time: float | None = None) -> PhysicsOptions:
    """Default physics settings for the scene: its robot's measured time step and stop time (unless
    `stop_time` is given), and island sleeping when `sleep` is None and the scene has `CLUTTER_OBJECTS`
    objects or more (True or False decides it)."""
    if sleep is None:
        sleep = len(scene.objects) >= CLUTTER_OBJECTS
    kind = scene.robot.type
    stop = default_stop_time(kind) if stop_time is None else stop_time
    return PhysicsOptions(timestep=default_timestep(kind), sleep=sleep, stop_time=stop)


@dataclass
class Rollouts:
    """Outcome of one batch. Entry i belongs to the i-th candidate.

    `valid_steps[i]` is how many steps the candidate keeps: all of them, or, when a step is invalid, those
    up to `backoff_time` before the first invalid one; 0 means it is discarded. `ok[i]` is False for
    discarded candidates (invalid at once, or unstable while settling). `end[i]` is the settled end
    configuration (velocities zero) and `qpos[i]` the configuration after every valid step (valid_steps[i]
    rows), then, if ok, after every settle step: all nq columns, or those `simulate` was asked to record.

    `steps_simulated` counts the physics steps taken. On the wall clock, `physics_seconds` is the wall time
    during which some roll-out thread was inside MuJoCo, and `thread_seconds` adds up each thread's own wall
    time there (it is `physics_seconds` on one thread, and less than threads x wall time when threads wait or
    run Python). On the CPU clock both are the CPU time the roll-out threads spent inside MuJoCo, added up
    over the threads as the process's CPU time adds them, so that it is a share of the plan's CPU time.
    """

    valid_steps: np.ndarray
    reason: np.ndarray
    ok: np.ndarray
    end: np.ndarray
    qpos: list[np.ndarray]
    steps_simulated: int
    physics_seconds: float
    thread_seconds: float
    expired: bool = False  # the deadline passed before the batch was done


class World:
    """One scene's MuJoCo model and a pool of roll-out threads. Use as a context manager (or close())."""

    reason_names: tuple[str, ...] = INVALID_REASONS

    def __init__(self, scene: Scene, robot: Robot, options: PhysicsOptions | None = None):
        self.scene = scene
        self.robot = robot
        self.options = options or PhysicsOptions()
        self.xml = build_mjcf(scene, robot, self.options)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.nq = self.model.nq
        self.nu = self.model.nu
        self.n_objects = len(scene.objects)
        self.robot_dof = robot.dof
        self.layout = StateLayout(robot.dof, self.n_objects)
        assert self.nq == self.layout.size, "model layout differs from the state layout"
        # One lane per roll-out thread: its own MjData and a pool-less Rollout, which steps on the calling
        # thread with the GIL released. The calling thread is the first lane; helpers run the others.
        self._lanes = [
            _Lane(mujoco.MjData(self.model), mujoco.rollout.Rollout(nthread=0))
            for _ in range(max(1, self.options.nthread))
        ]
        self._helpers = (
            ThreadPoolExecutor(len(self._lanes) - 1, thread_name_prefix="rearrange-rollout")
            if len(self._lanes) > 1
            else None
        )
        _route_mujoco_warnings()
        self._nstate = mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        self._template = np.zeros(self._nstate)
        mujoco.mj_getState(self.model, self._lanes[0].data, self._template, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)
        # FULLPHYSICS layout: time, qpos, qvel, act, ...; we rely on qpos following time.
        self._qpos_slice = slice(1, 1 + self.nq)
        self._qvel_slice = slice(1 + self.nq, 1 + self.nq + self.model.nv)
        self._template[0] = 0.0  # time
        self._template[self._qvel_slice] = 0.0
        self._checks = self._step_checks()
        compile_checks()

    # -- lifetime ------------------------------------------------------------------------------------
    def close(self) -> None:
        """Stop the roll-out threads."""
        if self._helpers is not None:
            self._helpers.shutdown()
        for lane in self._lanes:
            lane.pool.close()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- state ---------------------------------------------------------------------------------------
    def start_config(self) -> np.ndarray:
        """The scene's start configuration: robot joints, then x, y, yaw of every object."""
        return start_configuration(self.scene, self.robot)

    def object_poses(self, config: np.ndarray) -> np.ndarray:
        """View of the objects' (x, y, yaw) rows of one or many configurations."""
        return self.layout.objects(config)

    def _full_states(self, configs: np.ndarray) -> np.ndarray:
        """Full-physics states at rest at time 0 in the given configurations."""
        states = np.repeat(self._template[None], len(configs), axis=0)  # half the time of np.tile
        states[:, self._qpos_slice] = configs
        return states

    # -- for roll-outs of other models of the same layout (rearrange.ensemble) ----------------------
    @property
    def checks(self) -> StepChecks:
        """The validity check's constants for this model (`rearrange.validity.first_invalid_steps`)."""
        return self._checks

    @property
    def nstate(self) -> int:
        """Length of a full-physics state vector (time, qpos, qvel, ...)."""
        return self._nstate

    def rest_states(self, configs: np.ndarray) -> np.ndarray:
        """Full-physics states (n, nstate) at rest at time 0 in the configurations `configs` (n, nq), the
        states every candidate starts from."""
        return self._full_states(np.atleast_2d(configs))

    def configs_of(self, states: np.ndarray) -> np.ndarray:
        """The configurations (qpos) inside full-physics states (..., nstate)."""
        return states[..., self._qpos_slice]

    def render_frames(self, configs: np.ndarray, width: int = 640, height: int = 480) -> list[np.ndarray]:
        """RGB images of the given configurations from MuJoCo's own renderer, looking down on the bounds at
        an angle. Needs an OpenGL backend (MUJOCO_GL=egl or osmesa); raises RuntimeError without one."""
        try:
            renderer = mujoco.Renderer(self.model, height, width)
        except Exception as exc:  # no display, no EGL/OSMesa: say so rather than crash
            raise RuntimeError(
                f"no OpenGL backend for MuJoCo's renderer ({type(exc).__name__}: {exc}); "
                "install EGL or OSMesa and set MUJOCO_GL=egl or MUJOCO_GL=osmesa"
            ) from None
        b = self.scene.bounds
        camera = mujoco.MjvCamera()
        camera.lookat[:] = (sum(b.x) / 2, sum(b.y) / 2, self.robot.surface_height)
        camera.distance = 1.1 * max(b.x[1] - b.x[0], b.y[1] - b.y[0]) + 0.5
        camera.elevation = -55.0
        camera.azimuth = 90.0
        data = mujoco.MjData(self.model)
        frames = []
        try:
            for config in np.atleast_2d(configs):
                data.qpos[:] = config
                mujoco.mj_forward(self.model, data)
                renderer.update_scene(data, camera)
                frames.append(renderer.render().copy())
        finally:
            renderer.close()
        return frames

    # -- roll-out ------------------------------------------------------------------------------------
    def simulate(
        self,
        starts: np.ndarray,
        controls: list,
        deadline: float | None = None,
        clock: Callable[[], float] = time.perf_counter,
        *,
        columns: Sequence[int] | np.ndarray | None = None,
    ) -> Rollouts:
        """Roll out candidate i's per-step `controls[i]` (shape (n_i, nu)) from config `starts[i]`. A
        candidate's controls may also be lazy: an object with `steps` (its length) and `segment(begin, end)`
        (its rows begin..end-1), asked only for the rows the roll-out reaches; fewer rows than asked end the
        candidate there.

        Every step of every candidate is checked (`rearrange.validity`); a candidate ends at its first
        invalid step, then settles with the robot brought to rest (`stop_time`). Each candidate is rolled out in
        chunks (`first_chunk_steps`, doubling up to `chunk_steps`) by one of the world's `nthread` roll-out
        threads, which take the candidates longest first; the outcome does not depend on the thread or the
        batch. If `clock()` (the wall clock unless given) passes `deadline` between chunks, the batch is
        abandoned: `expired` is set and every candidate discarded. `columns` (configuration indices) chooses
        what `qpos` records of each step: those columns only (a planner's goal test reads a few objects'
        poses), or the whole configuration when None.
        """
        batch = len(controls)
        starts = np.atleast_2d(np.asarray(starts, float))
        if len(starts) == 1 and batch > 1:
            starts = np.repeat(starts, batch, axis=0)
        sources = [c if hasattr(c, "segment") else _ArrayControls(c) for c in controls]
        record = self._qpos_slice if columns is None else self._qpos_slice.start + np.asarray(columns, int)
        width = self.nq if columns is None else len(columns)
        lengths = [c.steps for c in sources]
        # Longest first: a long candidate taken last would run alone after the others end.
        order = sorted((i for i in range(batch) if lengths[i] > 0), key=lambda i: -lengths[i])

        def roll_out(lane: _Lane, i: int) -> _Outcome | None:
            return self._roll_out_one(lane, starts[i], sources[i], record, deadline, clock)

        on_cpu_clock = clock is time.process_time
        lanes = self._lanes[: max(1, min(len(self._lanes), len(order)))]
        outcomes = self._run_on_lanes(lanes, order, roll_out, on_cpu_clock)
        spans = [span for lane in lanes for span in lane.spans]
        thread_seconds = sum(end - begin for begin, end in spans)
        physics_seconds = thread_seconds if on_cpu_clock else _covered_seconds(spans)
        steps_simulated = sum(lane.steps for lane in lanes)
        if outcomes is None:
            return Rollouts(
                np.zeros(batch, dtype=int),
                np.zeros(batch, dtype=int),
                np.zeros(batch, dtype=bool),
                np.array(starts),
                [np.empty((0, width))] * batch,
                steps_simulated,
                physics_seconds,
                thread_seconds,
                expired=True,
            )
        empty = _Outcome(0, 0, False, None, np.empty((0, width)))
        done = [outcomes.get(i, empty) for i in range(batch)]
        end = np.array(starts, copy=True)
        for i, o in enumerate(done):
            if o.ok:
                end[i] = o.end
        return Rollouts(
            np.array([o.valid_steps for o in done], dtype=int),
            np.array([o.reason for o in done], dtype=int),
            np.array([o.ok for o in done], bool),
            end,
            [o.qpos for o in done],
            steps_simulated,
            physics_seconds,
            thread_seconds,
        )

    def _run_on_lanes(
        self,
        lanes: list[_Lane],
        order: list[int],
        roll_out: Callable[[_Lane, int], _Outcome | None],
        on_cpu_clock: bool,
    ) -> dict[int, _Outcome] | None:
        """Roll out the candidates `order` on the lanes' threads, each taking the next when it is free;
        returns each candidate's outcome, or None when one of them met the deadline (the batch expired)."""
        outcomes: dict[int, _Outcome] = {}
        queue = iter(order)  # shared by the threads; taking the next index holds the GIL, so none is taken twice
        stop = threading.Event()  # the deadline passed, or a thread failed: the others take no more
        expired = False

        def work(lane: _Lane) -> None:
            nonlocal expired
            try:
                for i in queue:
                    if stop.is_set():
                        return
                    outcome = roll_out(lane, i)
                    if outcome is None:
                        expired = True
                        stop.set()
                        return
                    outcomes[i] = outcome
            except BaseException:
                stop.set()
                raise

        for lane in lanes:
            lane.spans, lane.steps = [], 0
            lane.clock = time.thread_time if on_cpu_clock else time.perf_counter
        helpers = [self._helpers.submit(work, lane) for lane in lanes[1:]] if self._helpers is not None else []
        try:
            work(lanes[0])
        finally:
            for helper in helpers:
                helper.result()  # waits for it, and raises what it raised
        return None if expired else outcomes

    def _roll_out_one(
        self,
        lane: _Lane,
        start: np.ndarray,
        source,
        record: slice | np.ndarray,
        deadline: float | None,
        clock: Callable[[], float],
    ) -> _Outcome | None:
        """One candidate's roll-out on one thread: chunks until its end or its first invalid step, then the
        settle, recording columns `record` of each step's state row. None if the deadline passed between
        chunks."""
        opts = self.options
        if opts.sleep:  # which bodies sleep is not part of a state: every roll-out starts with all awake
            mujoco.mj_resetData(self.model, lane.data)
        length = source.steps
        state = self._full_states(start[None])
        last_valid = state[0]
        # (first step, full states) of the chunks a back-off may return into: the last ones, or all of them
        # when the back-off takes a share of the whole roll-out
        history: list[tuple[int, np.ndarray]] = []
        pieces: list[np.ndarray] = []
        valid_steps, reason = None, 0
        ended_early = False
        offset, chunk = 0, opts.first_chunk_steps
        while offset < length:
            if deadline is not None and clock() >= deadline:
                return None
            n = min(chunk, length - offset)
            chunk = min(2 * chunk, opts.chunk_steps)
            ctrl = np.ascontiguousarray(source.segment(offset, offset + n), float)[None]
            if ctrl.shape[1] < n:  # the controls end early (an arm's plan that fails part-way)
                n = ctrl.shape[1]
                length = offset + n
                ended_early = True
                if n == 0:
                    break
            out_state, out_sensor = self._rollout(lane, state, ctrl)
            first, why = first_invalid_steps(
                self._checks, state[:, 0], out_state, out_sensor, ctrl, np.array([n], np.int64)
            )
            out = out_state[0]
            if first[0] >= 0:
                # Truncate a little before the first invalid step, so the robot has room to stop while
                # settling without touching what it was about to hit.
                pieces.append(out[: first[0], record])
                invalid = offset + int(first[0])
                valid_steps = opts.kept_before(invalid)
                reason = int(why[0])
                if valid_steps > 0:
                    history.append((offset, out))
                    last_valid = _state_at(history, valid_steps - 1)
                break
            pieces.append(out[:, record])
            history.append((offset, out))
            last_valid = out[n - 1]
            state = last_valid[None]
            offset += n
            if opts.backoff_share == 0:
                # a cut at a later step backs off at most `backoff_steps`: older chunks are never read again
                oldest = offset - opts.backoff_steps - 1
                history = [(first, states) for first, states in history if first + len(states) > oldest]
        if valid_steps is None:  # no invalid step: all of them are kept
            valid_steps = offset
            if ended_early and opts.backoff_share > 0 and offset > 0:
                # the plan ended at the edge of what it can do: give up the share there too
                valid_steps = max(0, offset - round(opts.backoff_share * offset))
                if valid_steps > 0:
                    last_valid = _state_at(history, valid_steps - 1)
        qpos = np.concatenate(pieces)[:valid_steps] if pieces else state[:0, record]
        if valid_steps == 0:
            return _Outcome(0, reason, False, None, qpos)
        last_control = source.segment(valid_steps - 1, valid_steps)[0] if opts.stop_steps else None
        kept = _Outcome(valid_steps, reason, False, None, qpos)
        return self._settle(lane, last_valid, last_control, kept, record)

    def _settle(
        self,
        lane: _Lane,
        last_valid: np.ndarray,
        last_control: np.ndarray | None,
        kept: _Outcome,
        record: slice | np.ndarray,
    ) -> _Outcome:
        """Settle a candidate from its last kept full state `last_valid`, the robot coming to rest after the
        control row `last_control` of its last kept step (`robots.settle_controls`): `kept` (its kept steps)
        made whole with the settle's end state and steps, or discarded (not ok, the settle's reason) when the
        world does not come to rest validly."""
        settle = self.options.settle_steps
        if self.options.sleep:  # all awake again: a replay of only the kept steps settles from there as this does
            mujoco.mj_resetData(self.model, lane.data)
        config = last_valid[self._qpos_slice][: self.robot_dof]
        rows = settle_controls(self.robot, config, last_control, settle, self.options.stop_steps)
        ctrl = np.ascontiguousarray(rows[None])
        out_state, out_sensor = self._rollout(lane, last_valid[None], ctrl)
        first, why = first_invalid_steps(
            self._checks, last_valid[None, 0], out_state, out_sensor, ctrl, np.array([settle], np.int64)
        )
        if first[0] >= 0:
            return _Outcome(kept.valid_steps, int(why[0]), False, None, kept.qpos)
        out = out_state[0]
        qpos = np.concatenate([kept.qpos, out[:, record]])
        return _Outcome(kept.valid_steps, kept.reason, True, out[-1, self._qpos_slice], qpos)

    def _rollout(self, lane: _Lane, initial: np.ndarray, ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One roll-out on `lane`'s thread of full-physics states `initial` (batch, nstate) under per-step
        controls `ctrl` (batch, steps, nu), from a cold solver warm-start; the states and sensor values after
        every step. Records its span of time (on the lane's clock) and its steps on the lane."""
        batch, steps = ctrl.shape[:2]
        state = np.empty((batch, steps, self._nstate))
        sensordata = np.empty((batch, steps, self.model.nsensordata))
        t0 = lane.clock()
        # shapes are right by construction, so skip the wrapper's checks (a tenth of a millisecond a call)
        lane.pool.rollout(
            [self.model] * batch,
            [lane.data],
            np.ascontiguousarray(initial),
            ctrl,
            skip_checks=True,
            nstep=steps,
            control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
            initial_warmstart=np.zeros((batch, self.model.nv)),
            state=state,
            sensordata=sensordata,
        )
        lane.spans.append((t0, lane.clock()))
        lane.steps += batch * steps
        return state, sensordata

    def _step_checks(self) -> StepChecks:
        """The validity check's constants for this model: sensor addresses, bounds, every footprint that must
        stay inside the bounds (each object's, and the robot's if it has one) and the robot's limits."""
        limits = self.robot.limits()
        columns = [self.layout.object_columns(i).start for i in range(self.n_objects)]
        sizes = [(*o.half_extents(0.0), float(o.shape == "cylinder")) for o in self.scene.objects]
        if limits.footprint is not None:
            columns.append(0)
            sizes.append((limits.footprint[0], limits.footprint[1], float(limits.footprint_round)))
        band_sensor, band_center, band_tolerance = -1, 0.0, 0.0
        if limits.band is not None:
            band = limits.band
            band_sensor = int(self.model.sensor(band.sensor).adr[0]) + band.component
            band_center, band_tolerance = band.center, band.tolerance
        b = self.scene.bounds
        c = self.options.clearance
        return StepChecks(
            timestep=self.options.timestep,
            dof=self.robot_dof,
            nq=self.nq,
            obstacle_sensor=int(self.model.sensor("robot_obstacle").adr[0]),
            distance_sensor=int(self.model.sensor("min_distance").adr[0]),
            max_penetration=self.options.max_penetration,
            bounds=np.array([b.x[0] + c, b.x[1] - c, b.y[0] + c, b.y[1] - c], float),
            footprint_columns=np.array(columns, np.int64),
            footprint_sizes=np.array(sizes, float).reshape(-1, 3),
            joint_low=np.asarray(limits.joint_low, float),
            joint_high=np.asarray(limits.joint_high, float),
            tracking_tolerance=self.robot.tracking_tolerance * self.options.tracking_share,
            band_sensor=band_sensor,
            band_center=float(band_center),
            band_tolerance=float(band_tolerance),
        )


@dataclass
class _Lane:
    """A roll-out thread's own MuJoCo data and roll-out object, and its spans of time inside MuJoCo and its
    steps in the current batch. `clock` times the spans: the wall clock, or this thread's CPU time."""

    data: mujoco.MjData
    pool: mujoco.rollout.Rollout
    spans: list[tuple[float, float]] = field(default_factory=list)
    steps: int = 0
    clock: Callable[[], float] = time.perf_counter


def _state_at(history: list[tuple[int, np.ndarray]], step: int) -> np.ndarray:
    """The full state after step `step` of a roll-out, from its chunks (first step, states)."""
    for first, states in reversed(history):
        if first <= step:
            return states[step - first]
    raise IndexError(step)


def _covered_seconds(spans: list[tuple[float, float]]) -> float:
    """The length of the union of time spans (begin, end)."""
    covered, reach = 0.0, -math.inf
    for begin, end in sorted(spans):
        if end > reach:
            covered += end - max(begin, reach)
            reach = end
    return covered


@dataclass(frozen=True)
class _Outcome:
    """One candidate's part of `Rollouts` (`end` is None unless `ok`)."""

    valid_steps: int
    reason: int
    ok: bool
    end: np.ndarray | None
    qpos: np.ndarray


class _ArrayControls:
    """Controls given as one array, behind the lazy controls' interface."""

    def __init__(self, rows: np.ndarray):
        self._rows = rows
        self.steps = len(rows)

    def segment(self, begin: int, end: int) -> np.ndarray:
        return self._rows[begin:end]


_log = logging.getLogger(__name__)


@functools.cache
def _route_mujoco_warnings() -> None:
    """Once per process: send MuJoCo's warnings to Python logging (or to a handler the user set before).
    MuJoCo's own default prints every warning and appends it to MUJOCO_LOG.TXT in the working directory."""
    previous = mujoco.get_mju_user_warning()

    def handle(message: str) -> None:
        if previous is not None:
            previous(message)
        else:
            _log.debug("MuJoCo: %s", message)

    mujoco.set_mju_user_warning(handle)


# -- model building ----------------------------------------------------------------------------------


def perturbed_model(
    model: mujoco.MjModel, scene: Scene, mass_scale: np.ndarray, resistance_scale: np.ndarray
) -> mujoco.MjModel:
    """A copy of a scene's model (from `build_mjcf`) with object i's mass and inertia scaled by
    `mass_scale[i]` and the damping and dry friction of its planar joints by `mass_scale[i] *
    resistance_scale[i]`: they are proportional to the mass in `build_mjcf`, and the second factor spreads
    the sliding resistance itself. The model's derived constants are recomputed. Scales of exactly 1 give a
    model equal to `model` in every field."""
    out = copy.deepcopy(model)
    for i in range(len(scene.objects)):
        body = out.body(f"object_{i}").id
        out.body_mass[body] *= mass_scale[i]
        out.body_inertia[body] *= mass_scale[i]
        for axis in ("x", "y", "yaw"):
            dof = out.joint(f"object_{i}_{axis}").dofadr[0]
            out.dof_damping[dof] *= mass_scale[i] * resistance_scale[i]
            out.dof_frictionloss[dof] *= mass_scale[i] * resistance_scale[i]
    mujoco.mj_setConst(out, mujoco.MjData(out))
    return out
