"""Perturbed worlds: copies of a scene's physics drawn from its `Uncertainty`, rolled out together.

With `rearrange.world` this is the only module that imports `mujoco`. A drawn world differs from the
nominal one in its objects' start poses (x, y and yaw offsets), each object's mass and sliding resistance
(`world.perturbed_model`), and the robot's speed in each action. `Ensemble` holds one MjModel per world and
rolls an action sequence out in all of them with one `mujoco.rollout` call per chunk of steps, checking every
step with the planner's own validity check (`rearrange.validity`).

Actuation noise, exactly: action j of world w runs at `f = factor(w, j)` times its commanded speed. The
robot follows the action's geometric path (its per-step position targets), but its progress along it
advances `f` rows per step instead of one, and its velocity targets are scaled by `f`. A primitive (a
transit or a push, truncated or not) is a path, and the robot tracks it to its end: it arrives `1/f` times as
late. A random action is a velocity held for its duration: it runs its commanded steps and so ends `f` times
as far along, past its last row along that row's velocity targets (the car goes on straight, an arm whose
random motion has ramped down to rest stays where it stopped). The robot knows its own pose: each sequence's controls are made from where it actually stands, as
`rearrange.path.replay` makes them, and a sequence's first action, if it is a transit that the plan ran to
its target, is re-timed to the length of the transit from there (`adapt_to_pose`); it does not see the
objects.

Draws are reproducible: world i of seed s is the same whatever the number of worlds drawn with it.
"""

from __future__ import annotations

from collections.abc import Callable, Collection
from dataclasses import dataclass, field, replace

import mujoco
import mujoco.rollout
import numpy as np

from rearrange.robots import Action, Robot, robot_class, settle_controls, start_configuration
from rearrange.scene import Scene, Uncertainty, footprint_inside, footprints_overlap
from rearrange.state import StateLayout
from rearrange.validity import first_invalid_steps
from rearrange.world import PhysicsOptions, World, perturbed_model, physics_for

__all__ = [
    "Draw",
    "Ensemble",
    "EnsembleStep",
    "adapt_to_pose",
    "draw_worlds",
    "nominal_draw",
    "retime",
    "start_problem",
]


@dataclass
class Draw:
    """One perturbed world: `offsets` (n_objects, 3) added to each object's start x, y, yaw, each object's
    `mass_scale` and `resistance_scale`, and the robot's speed factor per action (`actuation_factor`)."""

    seed: int
    index: int
    offsets: np.ndarray
    mass_scale: np.ndarray
    resistance_scale: np.ndarray
    actuation: float  # the relative spread the factors are drawn with
    _factors: np.ndarray = field(default_factory=lambda: np.empty(0), repr=False)

    def actuation_factor(self, action: int) -> float:
        """The speed factor of the world's `action`-th action (counted from 0 over the whole execution)."""
        if self.actuation == 0.0:
            return 1.0
        if action >= len(self._factors):  # a prefix of one stream: the same factors however many are asked for
            count = max(64, 2 * (action + 1))
            u = np.random.default_rng([self.seed, self.index, 1]).random(count)
            self._factors = 1.0 + self.actuation * (2.0 * u - 1.0)
        return float(self._factors[action])


def draw_worlds(scene: Scene, uncertainty: Uncertainty, n: int, seed: int, first: int = 0) -> list[Draw]:
    """Worlds `first` .. `first + n - 1` of `seed`, drawn from `uncertainty`; world i depends on (seed, i) only."""
    k = len(scene.objects)
    draws = []
    for i in range(first, first + n):
        rng = np.random.default_rng([seed, i, 0])
        offsets = np.zeros((k, 3))
        offsets[:, :2] = rng.normal(0.0, uncertainty.object_position, (k, 2))
        offsets[:, 2] = rng.normal(0.0, uncertainty.object_yaw, k)
        mass = rng.uniform(1.0 - uncertainty.mass, 1.0 + uncertainty.mass, k)
        resistance = rng.uniform(1.0 - uncertainty.friction, 1.0 + uncertainty.friction, k)
        draws.append(Draw(seed, i, offsets, mass, resistance, float(uncertainty.actuation)))
    return draws


def start_problem(scene: Scene, config: np.ndarray, layout: StateLayout) -> str:
    """Why the objects' poses in `config` make an impossible start ("" if none): a footprint outside the
    bounds, or overlapping an obstacle, another object or the robot's own footprint at its scene start."""
    poses = [layout.object_pose(config, i) for i in range(len(scene.objects))]
    bodies = [replace(o, pose=(float(p[0]), float(p[1]), float(p[2]))) for o, p in zip(scene.objects, poses)]
    robot = robot_class(scene.robot.type).start_footprint(scene.robot)
    for i, body in enumerate(bodies):
        if not footprint_inside(scene.bounds, body):
            return f"{body.name} starts outside the bounds"
        for other in [*bodies[i + 1 :], *scene.obstacles]:
            if footprints_overlap(body, other):
                return f"{body.name} starts overlapping {other.name}"
        if robot is not None and footprints_overlap(body, robot):
            return f"{body.name} starts overlapping the robot"
    return ""


def adapt_to_pose(robot: Robot, actions: list[Action], actual: np.ndarray, planned: np.ndarray | None) -> list[Action]:
    """A plan's action sequence for a robot that stands at `actual` (its joints) where the plan had it at
    `planned`: a first action that is a transit run to its target (its steps those of the transit from
    `planned`) gets the steps of the transit from `actual`, so it still ends at its target; a truncated
    transit, and every other action, keeps its extent."""
    if planned is None or not actions or actions[0].type != "transit" or np.array_equal(actual, planned):
        return list(actions)
    first = actions[0]
    target = np.array(first.params["target"], float)
    whole = robot.transit(None, np.asarray(planned, float), target, None)
    if not whole or whole[0].steps != first.steps:
        return list(actions)
    again = robot.transit(None, np.asarray(actual, float), target, None)
    if not again:  # already at the target
        return list(actions[1:])
    return [Action(first.type, first.params, again[0].steps, first.object), *actions[1:]]


def retime(
    rows: np.ndarray,
    start: np.ndarray,
    lengths: list[int],
    factors: list[float],
    complete: list[bool],
    dof: int,
    dt: float,
) -> tuple[np.ndarray, list[int]]:
    """Per-step controls of a sequence whose action j (its `lengths[j]` rows) runs at `factors[j]` times its
    commanded speed, and the actions' new lengths.

    The position targets (the first `dof` columns) are read off the nominal `rows` at a progress that
    advances `factors[j]` rows per step, linearly interpolated (from `start`, the robot's joints, before the
    first row); the velocity targets (the next `dof` columns, if there are) are those at that progress,
    scaled by the factor. An action that is `complete` (it runs to the end of its path) is followed to its
    last row, however many steps that takes; any other runs its commanded steps and so ends `factor` times as
    far along, past its last row along that row's velocity targets.
    """
    n = len(rows)
    if n == 0 or all(f == 1.0 for f in factors):
        return rows, list(lengths)
    starts = np.minimum(np.concatenate([[0], np.cumsum(lengths)]), n).astype(int)
    progress, owner, new_lengths = [], [], []
    for j, f in enumerate(factors):
        a, b = int(starts[j]), int(starts[j + 1])
        if b <= a:
            new_lengths.append(0)
            continue
        m = int(np.ceil((b - a) / f - 1e-9)) if complete[j] else b - a
        p = a + f * np.arange(1, m + 1)
        if complete[j]:
            p = np.minimum(p, b)
        progress.append(p)
        owner.append(np.full(m, j))
        new_lengths.append(m)
    at = np.concatenate(progress)  # rows reached after each step, counted from 1 (0 is the start)
    which = np.concatenate(owner)
    first = np.concatenate([np.asarray(start, float)[:dof], rows[0, dof:]])[None]
    table = np.concatenate([first, rows])  # table[i + 1] is nominal row i; table[0] the start
    end = starts[which + 1]  # each step's action's last row, counted from 1
    inside = np.minimum(at, end)
    lo = np.floor(inside).astype(int)
    hi = np.minimum(lo + 1, n)
    w = (inside - lo)[:, None]
    out = (1.0 - w) * table[lo] + w * table[hi]
    if rows.shape[1] >= 2 * dof:
        beyond = (at - inside)[:, None]  # past the action's last row: on along its velocity targets
        out[:, :dof] += beyond * dt * table[end, dof : 2 * dof]
        out[:, dof : 2 * dof] = np.where(beyond > 0, table[end, dof : 2 * dof], out[:, dof : 2 * dof])
        out[:, dof : 2 * dof] *= np.asarray(factors, float)[which][:, None]
    return out, new_lengths


@dataclass
class EnsembleStep:
    """Outcome of one action sequence in some worlds (entry k belongs to `worlds[k]`).

    `ok[k]`: every step and the settle valid. `stopped[k]` is the step at which the run's `stop` rule, or one
    of its `stop_invalid` checks, ended world k's actions early (then it settled from there), -1 if nothing
    did; for a world stopped by a check, `reason[k]` is that check's code (0 for the rule). If not ok, `step[k]` is the
    first invalid step (counted from the sequence's start; the settle's steps follow the last row),
    `action[k]` the index in the sequence of the action it belongs to (the last one for the settle) and
    `reason[k]` its code (`World.reason_names`).
    `end[k]` is the settled configuration (the last valid one if not ok), `qpos[k]` the configuration
    after every step, the settle included, when asked for, and `actions[k]` the sequence as the world ran it
    (`adapt_to_pose`).
    """

    worlds: np.ndarray
    ok: np.ndarray
    step: np.ndarray
    action: np.ndarray
    reason: np.ndarray
    end: np.ndarray
    qpos: list[np.ndarray] | None
    steps_simulated: int
    actions: list[list[Action]]
    stopped: np.ndarray


@dataclass
class _RunState:
    """Where each world of one `Ensemble.run` stands (entry k belongs to its k-th world), as `EnsembleStep`
    reports it; `last` is each world's last valid full state, `pieces` its recorded configurations (None:
    not recorded)."""

    ok: np.ndarray
    step: np.ndarray
    action: np.ndarray
    reason: np.ndarray
    stopped: np.ndarray
    last: np.ndarray
    pieces: list[list[np.ndarray]] | None
    steps_simulated: int = 0

    @classmethod
    def start(cls, states: np.ndarray, record: bool) -> _RunState:
        """Every world valid, at its full state `states[k]`."""
        m = len(states)
        pieces: list[list[np.ndarray]] | None = [[] for _ in range(m)] if record else None
        unset = [np.full(m, -1, int) for _ in range(3)]
        return cls(np.ones(m, bool), unset[0], unset[1], np.zeros(m, int), unset[2], states.copy(), pieces)

    def fail(self, k: int, step: int, action: int, reason: int) -> None:
        """World k's first invalid step is `step`, in `action`, failing check `reason`."""
        self.ok[k] = False
        self.step[k], self.action[k], self.reason[k] = step, action, reason


class Ensemble:
    """Perturbed copies of one scene's physics (one model per `Draw`), rolled out together on the calling
    thread. `starts[i]` is world i's start configuration and `start_problems[i]` why it is impossible ("" if
    it is possible). Use as a context manager (or close())."""

    def __init__(self, scene: Scene, robot: Robot, draws: list[Draw], physics: PhysicsOptions | None = None):
        self.scene = scene
        self.robot = robot
        self.draws = list(draws)
        self.physics = replace(physics or physics_for(scene), nthread=1)
        self.world = World(scene, robot, self.physics)
        self.layout = self.world.layout
        self.reason_names = self.world.reason_names
        self.models = [perturbed_model(self.world.model, scene, d.mass_scale, d.resistance_scale) for d in self.draws]
        nominal = start_configuration(scene, robot)
        self.starts = np.repeat(nominal[None], len(self.draws), axis=0)
        for k, d in enumerate(self.draws):
            self.layout.objects(self.starts[k])[:] += d.offsets
        self.start_problems = [start_problem(scene, c, self.layout) for c in self.starts]
        self._data = mujoco.MjData(self.world.model)
        self._pool = mujoco.rollout.Rollout(nthread=0)
        # With island sleeping, which bodies sleep is not part of a state, so each world of a run steps its own
        # data, reset (every body awake) when the run and its settle start, as `World.simulate` does.
        self._sleep_data: list[mujoco.MjData] = []

    def close(self) -> None:
        """Release the nominal world's threads and the roll-out object."""
        self.world.close()
        self._pool.close()

    def __enter__(self) -> Ensemble:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __len__(self) -> int:
        return len(self.draws)

    def controls(
        self, world: int, actions: list[Action], config: np.ndarray, first_action: int
    ) -> tuple[np.ndarray, list[Action]]:
        """World `world`'s per-step controls of `actions` (already adapted to the robot's pose) from `config`,
        the robot's speed in action j scaled by the world's factor for action `first_action + j`, and the
        actions with the steps they take at that speed (`retime`: a primitive, a path, is followed to its end;
        a random action, a velocity held for a duration, runs its commanded steps)."""
        robot_config = self.layout.robot(config)
        rows = np.asarray(self.robot.controls(list(actions), robot_config), float)
        factors = [self.draws[world].actuation_factor(first_action + j) for j in range(len(actions))]
        if all(f == 1.0 for f in factors):
            return rows, list(actions)
        complete = [a.type != "random" for a in actions]  # a primitive is a path, tracked to its end
        out, lengths = retime(
            rows, robot_config, [a.steps for a in actions], factors, complete, self.robot.dof, self.physics.timestep
        )
        return out, [Action(a.type, a.params, m, a.object) for a, m in zip(actions, lengths) if m > 0]

    def run(
        self,
        worlds: np.ndarray,
        configs: np.ndarray,
        actions: list[Action],
        first_action: int = 0,
        record: bool = False,
        planned: np.ndarray | None = None,
        stop: Callable[[int, np.ndarray], int] | None = None,
        stop_invalid: Collection[str] = (),
    ) -> EnsembleStep:
        """Roll `actions` out in each of `worlds` from rest at `configs[k]`, then let it settle with the robot
        brought to rest, as `World.simulate` does (chunks of steps that double, each from a cold solver
        warm-start), but a world stops at its first invalid step. `planned` is the configuration the plan
        expected at the sequence's start (`adapt_to_pose`; None: the actions as they are). `first_action`
        numbers the first action in the worlds' actuation streams; `record` keeps every step's
        configuration. `stop(k, configs)`, given world `worlds[k]`'s configurations of the valid steps of one
        chunk, returns the first of them at which to stop its actions (-1: go on); a stopped world is valid
        up to there and settles from there, as it would at the end of its actions. A world whose first invalid
        step fails one of the checks named in `stop_invalid` (`World.reason_names`, e.g. "robot": the robot
        cannot follow its commands, which it senses itself) is stopped in the same way, instead of failing,
        `backoff_time` before that step as a truncated candidate ends (less when that would reach back past
        the start of the roll-out chunk the step falls in); not if it is the sequence's first step, nor in
        the settle."""
        worlds = np.asarray(worlds, int)
        configs = np.asarray(configs, float)
        expected = None if planned is None else self.layout.robot(np.asarray(planned, float))
        sequences = [adapt_to_pose(self.robot, actions, self.layout.robot(c), expected) for c in configs]
        skipped = [len(actions) - len(q) for q in sequences]  # a transit dropped as already done
        made = [
            self.controls(int(i), sequences[k], configs[k], first_action + skipped[k]) for k, i in enumerate(worlds)
        ]
        sequences = [q for _, q in made]
        if self.physics.sleep:
            self._sleep_data += [mujoco.MjData(self.world.model) for _ in range(len(worlds) - len(self._sleep_data))]
            for data in self._sleep_data[: len(worlds)]:
                mujoco.mj_resetData(self.world.model, data)
        run = _RunState.start(self.world.rest_states(configs), record)
        halting = [self.reason_names.index(name) for name in stop_invalid]
        controls = [c for c, _ in made]
        lengths = self._act(run, worlds, controls, sequences, skipped, stop, halting)
        self._settle(run, worlds, lengths, len(actions), controls)
        end = self.world.configs_of(run.last).copy()
        qpos = None
        if run.pieces is not None:
            qpos = [np.concatenate(p) if p else np.empty((0, self.world.nq)) for p in run.pieces]
        return EnsembleStep(
            worlds, run.ok, run.step, run.action, run.reason, end, qpos, run.steps_simulated, sequences, run.stopped
        )

    def _act(
        self,
        run: _RunState,
        worlds: np.ndarray,
        controls: list[np.ndarray],
        sequences: list[list[Action]],
        skipped: list[int],
        stop: Callable[[int, np.ndarray], int] | None,
        halting: list[int],
    ) -> np.ndarray:
        """Run world k's `controls[k]` (those of `sequences[k]`) in chunks from its state in `run.last`, until
        its first invalid step, its `stop` or its end; a failure names its action in the sequence as given,
        counting the `skipped[k]` actions `adapt_to_pose` dropped. Returns each world's number of rows."""
        opts, w = self.physics, self.world
        m = len(worlds)
        lengths = np.array([len(c) for c in controls], int)
        total = int(lengths.max(initial=0))
        padded = np.zeros((m, total, w.nu))
        for k, c in enumerate(controls):
            if len(c):
                padded[k, : len(c)] = c
                padded[k, len(c) :] = c[-1]  # never looked at: a world's roll-out ends with its rows
        state = run.last.copy()
        active = np.flatnonzero(lengths > 0)
        offset, chunk = 0, opts.first_chunk_steps
        while len(active) and offset < total:
            n = min(chunk, total - offset)
            chunk = min(2 * chunk, opts.chunk_steps)
            ctrl = np.ascontiguousarray(padded[active, offset : offset + n])
            ends = np.clip(lengths[active] - offset, 0, n).astype(np.int64)
            out_state, out_sensor = self._rollout(active, worlds, state[active], ctrl)
            run.steps_simulated += len(active) * n
            first, why = first_invalid_steps(w.checks, state[active, 0], out_state, out_sensor, ctrl, ends)
            keep = []
            for b, k in enumerate(active.tolist()):
                upto = int(ends[b]) if first[b] < 0 else int(first[b])
                valid = w.configs_of(out_state[b, :upto])
                halt = stop(k, valid) if stop is not None and upto else -1
                stopping = halt >= 0
                if not stopping and first[b] >= 0 and int(why[b]) in halting and offset + first[b] > 0:
                    # as a truncated candidate ends, but not before the chunk's start (-1: the last step of
                    # the chunk before) nor before the sequence's first step
                    earliest = -1 if offset else 0
                    halt, run.reason[k] = max(earliest, int(first[b]) - 1 - opts.backoff_steps), int(why[b])
                    stopping = True
                if stopping:  # stopped before its first invalid step: valid up to and including `halt`
                    upto = halt + 1
                    valid = valid[:upto]
                    first[b] = -1
                    run.stopped[k] = offset + halt
                if run.pieces is not None and upto:
                    run.pieces[k].append(valid)
                if stopping:
                    if halt >= 0:  # else the last valid state is the chunk before's, already in `last`
                        run.last[k] = out_state[b, halt]
                    continue
                if first[b] >= 0:
                    at = offset + int(first[b])
                    run.fail(k, at, _action_of_step(sequences[k], at) + skipped[k], int(why[b]))
                    if first[b] > 0:
                        run.last[k] = out_state[b, first[b] - 1]
                    continue
                run.last[k] = out_state[b, ends[b] - 1]
                state[k] = out_state[b, n - 1]
                if offset + n < lengths[k]:
                    keep.append(k)
            active = np.array(keep, int)
            offset += n
        return lengths

    def _settle(
        self, run: _RunState, worlds: np.ndarray, lengths: np.ndarray, n_actions: int, controls: list[np.ndarray]
    ) -> None:
        """Let each world still valid that ran any step settle from `run.last`, the robot coming to rest after
        its last control row run (`robots.settle_controls`; `controls[k]`: world k's rows); a settle step that
        is invalid fails the world in the sequence's last action."""
        w = self.world
        settle = np.flatnonzero(run.ok & (lengths > 0))
        for world in settle.tolist() if self.physics.sleep else ():  # the settle starts all awake, as in `World`
            mujoco.mj_resetData(w.model, self._sleep_data[world])
        if not len(settle):
            return
        steps, stop_steps = self.physics.settle_steps, self.physics.stop_steps
        rows = []
        for k in settle.tolist():
            last = int(run.stopped[k]) if run.stopped[k] >= 0 else int(lengths[k]) - 1  # its last step run
            last_control = controls[k][last] if stop_steps else None
            config = self.layout.robot(w.configs_of(run.last[k]))
            rows.append(settle_controls(self.robot, config, last_control, steps, stop_steps))
        ctrl = np.ascontiguousarray(np.stack(rows))
        out_state, out_sensor = self._rollout(settle, worlds, run.last[settle], ctrl)
        run.steps_simulated += len(settle) * steps
        first, why = first_invalid_steps(
            w.checks, run.last[settle, 0], out_state, out_sensor, ctrl, np.full(len(settle), steps, np.int64)
        )
        for b, k in enumerate(settle.tolist()):
            upto = steps if first[b] < 0 else int(first[b])
            if run.pieces is not None and upto:
                run.pieces[k].append(w.configs_of(out_state[b, :upto]))
            if first[b] >= 0:
                run.fail(k, int(lengths[k]) + int(first[b]), n_actions - 1, int(why[b]))
                if first[b] > 0:
                    run.last[k] = out_state[b, first[b] - 1]
            else:
                run.last[k] = out_state[b, -1]

    def _rollout(
        self, rows: np.ndarray, worlds: np.ndarray, initial: np.ndarray, ctrl: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One roll-out of the worlds `worlds[rows]`, each in its own model, from full states `initial` under
        per-step controls `ctrl` (batch, steps, nu), from a cold solver warm-start."""
        batch, steps = ctrl.shape[:2]
        model = self.world.model
        state = np.empty((batch, steps, self.world.nstate))
        sensordata = np.empty((batch, steps, model.nsensordata))
        initial = np.ascontiguousarray(initial)
        groups = [(b, b + 1, [self._sleep_data[int(r)]]) for b, r in enumerate(rows)] if self.physics.sleep else []
        for begin, end, data in groups or [(0, batch, [self._data])]:
            self._pool.rollout(
                [self.models[int(worlds[r])] for r in rows[begin:end]],
                data,
                initial[begin:end],
                ctrl[begin:end],
                skip_checks=True,
                nstep=steps,
                control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
                initial_warmstart=np.zeros((end - begin, model.nv)),
                state=state[begin:end],
                sensordata=sensordata[begin:end],
            )
        return state, sensordata


def _action_of_step(actions: list[Action], step: int) -> int:
    """Index of the action that step `step` of the sequence belongs to (the last one past its end)."""
    ends = np.cumsum([a.steps for a in actions])
    return min(int(np.searchsorted(ends, step, side="right")), max(len(actions) - 1, 0))


def nominal_draw(scene: Scene, seed: int = 0) -> Draw:
    """The unperturbed world as a draw (every offset 0, every scale 1)."""
    return draw_worlds(scene, Uncertainty.none(), 1, seed)[0]
