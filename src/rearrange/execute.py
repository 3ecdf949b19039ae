"""Closed-loop execution: plan, then carry the plan out edge by edge in a "true" perturbed world.

The true world is one world drawn from the scene's `Uncertainty` (`rearrange.ensemble`); the planner knows
only the nominal physics. Execution goes one edge of the plan at a time (the planner's unit: a random
action, a transit, or a transit and the push it leads to, each ending with the robot brought to rest while
the world settles), and after each edge the true state is observed: the robot's joints and every object's
pose.
The robot's controls for an edge are made from its observed pose, as in planning.

Without replanning the plan runs to its end whatever is observed (open loop, except that the robot knows
where it stands). With replanning, before each edge the observed state is compared with the state the plan
predicted there; if they differ by more than the tolerance (the largest distance of an object's centre, or
of the robot's trace point, from its predicted place), the rest of the plan is re-predicted from the
observed state in the nominal physics. If it still ends with every goal condition holding and every step
valid, the rest of the plan is kept (and the new prediction becomes the reference); if not, or if the plan
has run out with a goal condition not holding, the planner plans anew from the observed state
(`rearrange.pipeline.solve` with `start`; its tree starts with the rest of the old plan as far as that is
predicted valid, so the search can go on from where the plan breaks), and the new path replaces the rest of
the old one. If that replan finds nothing, the old plan goes on along the edges still predicted valid (their
prediction the new reference), and the next replan waits until the plan is predicted to fail at its very
next edge or has run out: replans are not spent edge after edge on a state the planner has just failed
from. When the plan has run out short of the goal there is nothing left to wait for: a replan that finds
nothing there is followed by another (each replan searches with a seed of its own) while replans are left.
An edge that is invalid in the true world (the robot touches an obstacle, is blocked, ...) ends the
execution as failed. An edge predicted invalid from the observed state is never run to its failure: when no
replan replaced it, it runs only up to the physics' back-off before its predicted first invalid step, as a
truncated candidate ends in planning (a stop, "predicted invalid"), and the rest of the plan is checked
again from there; one predicted invalid too soon to stop short of it is not run, and the execution stops.
(A failure predicted in the settle after an edge's actions, later than the back-off, cannot be stopped
short of: that edge runs as before.)

With replanning and a `stop_margin`, each edge is also checked before it runs and watched while it runs
(`rearrange.watch`): it is first predicted in the nominal physics from the observed state (if that
prediction is invalid, the rest of the plan is checked and replanned as for a drift, before the edge runs),
and if an object or the robot strays more than the margin from the track that prediction gave it, the robot
stops there and is held while the world settles, and the planner replans from the state observed then
(unless the rest of the plan, without the rest of the stopped edge, still reaches the goal). Without replans
left, edges run unwatched.

With replanning and `stop_blocked` (the default), an edge on which the robot is blocked in the true world
(it lags its commands by more than its tracking tolerance, which it senses in its own joints) stops the
physics' `backoff_time` before that step, as a truncated candidate ends in planning, is held while the
world settles, and the planner replans from there, instead of the execution failing; while replans are
left.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Protocol

import numpy as np

from rearrange.ensemble import Draw, Ensemble, nominal_draw
from rearrange.options import PlannerOptions
from rearrange.path import Replay, path_document
from rearrange.pipeline import Solution, solve
from rearrange.planner import Edge, truncate
from rearrange.robots import Action, Robot, make_robot
from rearrange.robustness import Condition, goal_conditions
from rearrange.scene import Scene
from rearrange.watch import TrackWatch, stop_cause
from rearrange.world import PhysicsOptions, physics_for

__all__ = ["FORMAT", "Execution", "Planner", "execute"]

FORMAT = "rearrange-execution/1"


class Planner(Protocol):
    """Plans a scene from a start configuration (None: the scene's), its tree starting with the edges of
    `warm_start` from there as far as they run valid (`pipeline.solve`)."""

    def __call__(
        self,
        scene: Scene,
        options: PlannerOptions,
        physics: PhysicsOptions,
        start: np.ndarray | None,
        warm_start: Sequence[Sequence[Action]] = (),
    ) -> Solution: ...


def _default_planner(
    scene: Scene, options: PlannerOptions, physics: PhysicsOptions, start, warm_start: Sequence[Sequence[Action]] = ()
) -> Solution:
    return solve(scene, options, physics, start=start, warm_start=warm_start)


@dataclass
class Execution:
    """What happened: the edges executed in the true world, every replan, and whether every goal condition
    holds at the end. `document` is the JSON that `rearrange execute` writes (a path document of the
    executed trajectory, so `rearrange render` draws it, with the execution's own keys added; each plan
    followed, the first and every replan's, keeps its actions and predicted trajectory under `path`, so that
    `rearrange view` draws them beside the executed one)."""

    goal_reached: bool
    failure: str
    document: dict
    replans: list[dict] = field(default_factory=list)
    stops: list[dict] = field(default_factory=list)


@dataclass(frozen=True)
class _Settings:
    """How an execution watches and replans (`execute`'s keyword arguments of the same names)."""

    replan: bool
    tolerance: float
    max_replans: int
    replan_time_limit: float | None
    stop_margin: float | None
    stop_blocked: bool
    warm_replans: bool


@dataclass
class _Trace:
    """The executed trajectory as it grows: its configurations in pieces, the action each step belongs to,
    the step after each action's last, and the edges as the true world ran them."""

    pieces: list[np.ndarray]
    owner: list[np.ndarray]
    ends: list[int] = field(default_factory=list)
    edges: list[Edge] = field(default_factory=list)
    actions: int = 0
    steps: int = 0

    def add(self, actions: list[Action], qpos: np.ndarray, end: np.ndarray) -> None:
        """One executed edge: its actions and the configuration after each of its steps."""
        if not actions or not len(qpos):
            return
        mark = np.empty(len(qpos), int)
        pos = 0
        for a in actions:
            mark[pos : pos + a.steps] = self.actions
            pos += a.steps
            self.ends.append(self.steps + min(pos, len(qpos)))
            self.actions += 1
        mark[pos:] = self.actions - 1
        self.ends[-1] = self.steps + len(qpos)
        self.pieces.append(qpos)
        self.owner.append(mark)
        self.steps += len(qpos)
        self.edges.append(Edge(tuple(actions), end.copy()))


class _Execution:
    """One execution in progress: the true world, the nominal model, the plan's rest and what it predicts,
    what has been executed, every replan and stop, and the failure once there is one."""

    def __init__(
        self,
        scene: Scene,
        options: PlannerOptions,
        physics: PhysicsOptions,
        planner: Planner,
        settings: _Settings,
        robot: Robot,
        first: Solution,
        truth: Ensemble,
        model: Ensemble,
        say: Callable[[str], None],
    ):
        self.scene, self.options, self.physics, self.planner = scene, options, physics, planner
        self.settings, self.robot, self.truth, self.model, self.say = settings, robot, truth, model, say
        self.layout = truth.layout
        self.start_problem = truth.start_problems[0]
        self.names = [o.name for o in scene.objects]
        self.plan_seconds = first.stats.plan_time
        self.replans: list[dict] = []
        self.stops: list[dict] = []
        self.observed = truth.starts[0].copy()
        self.trace = _Trace([self.observed[None]], [np.array([0])])
        self.failure = ""
        self.goal_reached = False
        if self.start_problem:
            self.failure = f"the true world's start is impossible: {self.start_problem}"
        elif not first.solved:
            self.failure = "no plan was found"
        self.remaining = _steps_of(first) if not self.failure else []
        # the state the plan expects now, and after each of its remaining edges
        self.expected = np.asarray(first.result.start, float)
        self.predicted = [e.config for e in first.result.edges]
        self.stopped = False  # the last edge was stopped part-way
        self.check_next = False  # check the rest of the plan before the next edge
        self.recheck_in = 0  # edges until a deferred replan is due (0: none is)
        # the next edge's predicted first invalid step and its check, when no replan replaced that edge
        self.next_failure: tuple[int, str] | None = None

    @property
    def replans_left(self) -> bool:
        """Whether another replan may be made."""
        return len(self.replans) < self.settings.max_replans

    def run(self) -> None:
        """Execute edge by edge until the plan is done, the goal holds, or an edge fails."""
        s = self.settings
        while not self.failure:
            drift = _drift(self.robot, self.layout, self.observed, self.expected)
            checked = s.replan and (drift > s.tolerance or not self.remaining or self.stopped or self.check_next)
            if checked and self._check(drift):
                return  # every goal condition holds
            self.stopped = self.check_next = False
            if not self.remaining:
                if s.replan and self.replans_left and self.replans and not self.replans[-1]["solved"]:
                    continue  # run out short of the goal, and the replan found nothing: another, with its own seed
                return
            self._next_edge(checked)

    def finish(self) -> list[Condition]:
        """Judge the end: every goal condition's state at the observed end, and the failure if one does not
        hold."""
        conditions = goal_conditions(self.scene, self.layout, self.observed)
        self.goal_reached = not self.failure and all(c.holds for c in conditions)
        if not self.failure and not self.goal_reached:
            failed = ", ".join(c.name for c in conditions if not c.holds)
            self.failure = "a goal condition does not hold at the end: " + failed
        return conditions

    def _check(self, drift: float) -> bool:
        """Predict the rest of the plan from the observed state; keep it, defer, or replan. True when the plan
        is done and every goal condition holds."""
        reaches, forecast, problem, failing = _predict(self.model, self.observed, self.remaining)
        if reaches and not self.remaining:
            return True
        edge = len(self.trace.edges)
        # after a failed replan, the next waits until the plan fails at its next edge or is done
        urgent = not self.replans or self.replans[-1]["solved"] or not forecast or not self.remaining
        self.next_failure = failing if not forecast and self.remaining else None  # it fails at its first edge
        if reaches:
            self.expected, self.predicted, self.recheck_in = self.observed, forecast, 0
            self.say(f"edge {edge}: drift {drift:.3f} m; the rest of the plan still reaches the goal")
        elif not urgent:
            self.expected, self.predicted, self.recheck_in = self.observed, forecast, len(forecast)
            self.say(f"edge {edge}: {problem}; the next replan waits for its {len(forecast)} valid edges")
        elif self.replans_left:
            self._replan(drift, problem, forecast)
        return False

    def _replan(self, drift: float, problem: str, forecast: list[np.ndarray]) -> None:
        """Plan anew from the observed state; the new plan replaces the rest of the old one if it is found."""
        s, edge = self.settings, len(self.trace.edges)
        why = problem if self.remaining else "the plan is done but a goal condition does not hold"
        after_stop = self.stops[-1] if self.stopped and self.stops else None
        if after_stop:
            why = f"edge {after_stop['edge']} stopped, {stop_cause(after_stop)}; {why}"
        seed = self.options.seed + 1000 * (len(self.replans) + 1)
        limit = s.replan_time_limit or self.options.time_limit
        warm = [actions for actions, _ in self.remaining[: len(forecast)]] if s.warm_replans else []
        options = replace(self.options, seed=seed, time_limit=limit)
        new = self.planner(self.scene, options, self.physics, self.observed, warm)
        self.plan_seconds += new.stats.plan_time
        self.replans.append(_replan_record(self.scene, new, self.robot, edge, drift, why, seed, after_stop))
        self.say(f"edge {edge}: replan ({why}): {'solved' if new.solved else 'not solved'}")
        if new.solved:
            self.remaining = _steps_of(new)
            self.expected, self.predicted, self.recheck_in = self.observed, [e.config for e in new.result.edges], 0
            self.next_failure = None
        else:  # the old plan goes on along its edges predicted valid
            self.expected, self.predicted, self.recheck_in = self.observed, forecast, len(forecast)

    def _next_edge(self, checked: bool) -> None:
        """Run the plan's next edge in the true world (watched, and stopped where the robot is blocked, as
        asked), unless it is predicted invalid and the rest of the plan has not been checked yet."""
        s = self.settings
        actions, planned = self.remaining[0]
        watch = None
        if s.replan and s.stop_margin and self.replans_left:
            watch, valid = _watch_edge(self.model, self.observed, actions, planned, s.stop_margin, self.names)
            if not valid and not checked:  # it would fail as predicted: check the rest, replan first
                self.check_next = True
                return
        cut = self._cut_short_of(*self.next_failure) if self.next_failure else None
        if cut is not None and cut.step < 0:  # invalid from its first steps: nothing of it can run
            self.failure = (
                f"stopped before edge {len(self.trace.edges)}: {cut.problem}, too soon to stop short of it, "
                "and no replan found another way"
            )
            return
        self.next_failure = None
        self.remaining.pop(0)
        halting = ("robot",) if s.replan and s.stop_blocked and self.replans_left else ()
        out = self.truth.run(
            np.array([0]),
            self.observed[None],
            actions,
            self.trace.actions,
            record=True,
            planned=planned,
            stop=_first_stop(watch.first_stray if watch else None, cut),
            stop_invalid=halting,
        )
        assert out.qpos is not None  # asked for with record=True
        qpos = out.qpos[0]
        actions = out.actions[0]  # as the true world ran them (re-timed to the robot's pose and speed)
        self.stopped = bool(out.stopped[0] >= 0)
        if self.stopped:
            at = int(out.stopped[0])
            actions = list(truncate(actions, at + 1))
            self._record_stop(at, bool(out.reason[0]), watch, cut if cut is not None and at == cut.step else None)
        if not out.ok[0]:
            self.failure = (
                f"edge {len(self.trace.edges)} is invalid in the true world at step {int(out.step[0])} "
                f"({self.truth.reason_names[int(out.reason[0])]}, in its action {int(out.action[0])})"
            )
            actions = list(truncate(actions, len(qpos)))
        self.trace.add(actions, qpos, out.end[0])
        self.observed = out.end[0].copy()
        self.expected = self.predicted.pop(0) if self.predicted else self.observed
        if self.recheck_in:
            self.recheck_in -= 1
            self.check_next = self.recheck_in == 0  # the edge predicted to fail is next

    def _cut_short_of(self, invalid: int, check: str) -> _StopAt:
        """Where to stop an edge predicted invalid at its step `invalid` (failing `check`): as a truncated
        candidate ends in planning, the physics' back-off before that step."""
        problem = f"it is predicted invalid at its step {invalid} ({check})"
        return _StopAt(self.physics.kept_before(invalid) - 1, problem)

    def _record_stop(self, step: int, blocked: bool, watch: TrackWatch | None, cut: _StopAt | None) -> None:
        """The record of an edge stopped at `step`: the robot blocked, short of a predicted failure (`cut`), or
        a body off its predicted track."""
        edge = len(self.trace.edges)
        if blocked:
            stop = {"edge": edge, "step": step, "cause": "blocked"}
        elif cut is not None:
            stop = {"edge": edge, "step": step, "cause": "predicted invalid", "problem": cut.problem}
        else:
            assert watch is not None and watch.stray is not None  # only the watch's rule stops otherwise
            stray = watch.stray
            stop = {"edge": edge, "step": stray.step, "cause": "off track"}
            stop |= {"body": stray.body, "distance": stray.distance}
        self.stops.append(stop)
        extra = f" by {stop['distance']:.3f} m" if "distance" in stop else ""
        self.say(f"edge {edge}: stopped at step {stop['step']}: {stop_cause(stop)}{extra}")


class _StopAt:
    """An `Ensemble.run` stop rule that stops an edge at its step `step` (counted from its start), and why."""

    def __init__(self, step: int, problem: str):
        self.step, self.problem = step, problem
        self._seen = 0

    def __call__(self, world: int, configs: np.ndarray) -> int:
        first = self.step - self._seen
        self._seen += len(configs)
        return first if 0 <= first < len(configs) else -1


def _first_stop(*rules: Callable[[int, np.ndarray], int] | None) -> Callable[[int, np.ndarray], int] | None:
    """One stop rule that stops where the first of `rules` (None: no rule) does; each sees every chunk."""
    given = [r for r in rules if r is not None]
    if len(given) < 2:
        return given[0] if given else None

    def first(world: int, configs: np.ndarray) -> int:
        stops = [i for i in (r(world, configs) for r in given) if i >= 0]
        return min(stops) if stops else -1

    return first


def execute(
    scene: Scene,
    options: PlannerOptions,
    draw: Draw,
    *,
    replan: bool = False,
    tolerance: float = 0.02,
    max_replans: int = 10,
    replan_time_limit: float | None = None,
    stop_margin: float | None = None,
    stop_blocked: bool = True,
    warm_replans: bool = True,
    physics: PhysicsOptions | None = None,
    planner: Planner | None = None,
    log: Callable[[str], None] | None = None,
) -> Execution:
    """Plan `scene` with `options` from its start, then execute the plan in the world `draw` (see the
    module's docstring), replanning if `replan` when the observed state drifts more than `tolerance` metres
    from the prediction and the rest of the plan no longer reaches the goal, at most `max_replans` times,
    each with `replan_time_limit` seconds (default: the options' time limit); with `stop_margin` (m) and
    replanning, an edge stops where a body strays that far from its predicted track; with `stop_blocked` and
    replanning, an edge stops where the robot is blocked, and is replanned from. With `warm_replans`, a
    replan's tree starts with the rest of the plan as far as it is predicted valid. `planner` plans from a
    start (default `pipeline.solve`); `log` receives a line per event."""
    physics = physics or physics_for(scene)
    planner = planner or _default_planner
    settings = _Settings(replan, tolerance, max_replans, replan_time_limit, stop_margin, stop_blocked, warm_replans)
    robot = make_robot(scene, physics.timestep)
    t0 = time.perf_counter()
    first = planner(scene, options, physics, None)
    with (
        Ensemble(scene, robot, [draw], physics.physical()) as truth,
        Ensemble(scene, robot, [nominal_draw(scene)], physics) as model,
    ):
        say = log or (lambda line: None)
        run = _Execution(scene, options, physics, planner, settings, robot, first, truth, model, say)
        run.run()
    conditions = run.finish()
    document = _document(scene, options, physics, settings, draw, first, run, conditions, t0)
    return Execution(run.goal_reached, run.failure, document, run.replans, run.stops)


def _document(
    scene: Scene,
    options: PlannerOptions,
    physics: PhysicsOptions,
    settings: _Settings,
    draw: Draw,
    first: Solution,
    run: _Execution,
    conditions: list[Condition],
    t0: float,
) -> dict:
    """The execution document: a path document of the executed trajectory with the execution's own keys."""
    robot, trace, reached = run.robot, run.trace, run.goal_reached
    replay = Replay(
        not run.failure.startswith("edge"),  # every executed step valid
        reached,
        run.failure,
        np.concatenate(trace.pieces),
        np.concatenate(trace.owner),
        trace.ends,
        [e.config for e in trace.edges],
        physics.timestep,
        run.layout,
    )
    planner_doc = options.to_json() | {"physics": asdict(physics)}
    stats = first.stats.to_json()
    document = path_document(scene, planner_doc, stats, reached, trace.edges, replay if trace.edges else None, robot)
    document["format"] = FORMAT
    document["execution"] = {
        "world": {
            "seed": draw.seed,
            "index": draw.index,
            "start_problem": run.start_problem,
            "object_offsets": draw.offsets.tolist(),
            "mass_scale": draw.mass_scale.tolist(),
            "resistance_scale": draw.resistance_scale.tolist(),
            "speed_factors": [draw.actuation_factor(j) for j in range(trace.actions)],
        },
        "uncertainty": asdict(scene.uncertainty),
        "replan": settings.replan,
        "tolerance": settings.tolerance,
        "max_replans": settings.max_replans,
        "stop_margin": settings.stop_margin,
        "stop_blocked": settings.replan and settings.stop_blocked,  # it acts on replans only
        "warm_replans": settings.warm_replans,
        "stops": run.stops,
        "initial_plan": {
            "solved": first.solved,
            "plan_time": first.stats.plan_time,
            "edges": len(first.result.edges),
            "path": _plan_path(scene, first, robot),
        },
        "replans": run.replans,
        "plan_time": run.plan_seconds,
        "wall_time": time.perf_counter() - t0,
        "edges_executed": len(trace.edges),
        "goal_reached": reached,
        "failure": run.failure,
        "conditions": [asdict(c) for c in conditions],
    }
    return document


def _replan_record(
    scene: Scene, new: Solution, robot, before_edge: int, drift: float, why: str, seed: int, stop: dict | None
) -> dict:
    """What the execution document keeps of a replan: when and why (`stop`: the stop it follows, if any), its
    outcome, and the plan it made."""
    return {
        "before_edge": before_edge,
        "drift": drift,
        "reason": why,
        "stop": stop,
        "solved": new.solved,
        "plan_time": new.stats.plan_time,
        "seed": seed,
        "edges": len(new.result.edges) if new.solved else 0,
        "path": _plan_path(scene, new, robot),
    }


def _plan_path(scene: Scene, solution: Solution, robot) -> dict:
    """A plan as the viewer draws it: its actions and the trajectory it predicts (its nominal replay from where
    it started, times from 0), as in a path document; empty when the plan was not found."""
    if not solution.solved or solution.replay is None:
        return {"actions": [], "trajectory": []}
    doc = path_document(scene, {}, {}, True, list(solution.result.edges), solution.replay, robot)
    return {"actions": doc["actions"], "trajectory": doc["trajectory"]}


def _watch_edge(
    model: Ensemble, observed: np.ndarray, actions: list[Action], planned: np.ndarray, margin: float, names: list[str]
) -> tuple[TrackWatch, bool]:
    """A watch over the tracks of an edge predicted in the nominal physics from `observed`, and whether that
    prediction is valid (if not, its tracks end at its last valid step, so the watch stops the edge soon
    after the true world passes that point)."""
    preview = model.run(np.array([0]), observed[None], actions, 0, record=True, planned=planned)
    assert preview.qpos is not None  # asked for with record=True
    watch = TrackWatch(model.robot, model.layout, np.vstack([observed, preview.qpos[0]]), margin, names)
    return watch, bool(preview.ok[0])


def _steps_of(solution: Solution) -> list[tuple[list[Action], np.ndarray]]:
    """A plan's edges, each with the configuration the plan expects at its start."""
    edges = solution.result.edges
    starts = [np.asarray(solution.result.start, float)] + [e.config for e in edges[:-1]]
    return [(list(e.actions), s) for e, s in zip(edges, starts)]


def _predict(
    model: Ensemble, config: np.ndarray, edges: list[tuple[list[Action], np.ndarray]]
) -> tuple[bool, list[np.ndarray], str, tuple[int, str] | None]:
    """The rest of a plan simulated from `config` in the nominal physics: whether every edge is valid and
    every goal condition holds at the end, the configuration after each edge (as far as valid), the problem
    if not, and for an invalid edge its first invalid step and the check that step fails."""
    states: list[np.ndarray] = []
    current = np.asarray(config, float)
    for e, (actions, planned) in enumerate(edges):
        out = model.run(np.array([0]), current[None], actions, 0, planned=planned)
        if not out.ok[0]:
            check = model.reason_names[out.reason[0]]
            return (
                False,
                states,
                f"the rest of the plan is invalid in its edge {e} ({check})",
                (int(out.step[0]), check),
            )
        current = out.end[0]
        states.append(current.copy())
    failed = [c.name for c in goal_conditions(model.scene, model.layout, current) if not c.holds]
    if failed:
        return False, states, "the rest of the plan no longer reaches " + ", ".join(failed), None
    return True, states, "", None


def _drift(robot, layout, observed: np.ndarray, predicted: np.ndarray) -> float:
    """The largest distance (m) of an object's centre or the robot's trace point from its predicted place."""
    objects = layout.objects(observed)[:, :2] - layout.objects(predicted)[:, :2]
    worst = float(np.hypot(objects[:, 0], objects[:, 1]).max(initial=0.0))
    a, b = robot.trace_point(observed), robot.trace_point(predicted)
    return max(worst, float(np.hypot(a[0] - b[0], a[1] - b[1])))
