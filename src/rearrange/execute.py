"""Closed-loop execution: plan, then carry the plan out edge by edge in a "true" perturbed world.

The true world is one world drawn from the scene's `Uncertainty` (`rearrange.ensemble`); the planner knows
only the nominal physics. Execution goes one edge of the plan at a time (the planner's unit: a random
action, a transit, or a transit and the push it leads to, each ending with the robot held still while the
world settles), and after each edge the true state is observed: the robot's joints and every object's pose.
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
from. An edge that is invalid in the true world (the robot touches an obstacle, is blocked, ...) ends the
execution as failed.

With replanning and a `stop_margin`, each edge is also checked before it runs and watched while it runs
(`rearrange.watch`): it is first predicted in the nominal physics from the observed state (if that
prediction is invalid, the rest of the plan is checked and replanned as for a drift, before the edge runs),
and if an object or the robot strays more than the margin from the track that prediction gave it, the robot
stops there and is held while the world settles, and the planner replans from the state observed then
(unless the rest of the plan, without the rest of the stopped edge, still reaches the goal). Without replans
left, edges run unwatched.

With replanning and `stop_blocked`, an edge on which the robot is blocked in the true world (it lags its
commands by more than its tracking tolerance, which it senses in its own joints) stops the physics'
`backoff_time` before that step, as a truncated candidate ends in planning, is held while the world
settles, and the planner replans from there, instead of the execution failing; while replans are left.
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
from rearrange.robots import Action, make_robot
from rearrange.robustness import goal_conditions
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


def execute(
    scene: Scene,
    options: PlannerOptions,
    draw: Draw,
    *,
    replan: bool = False,
    tolerance: float = 0.02,
    max_replans: int = 5,
    replan_time_limit: float | None = None,
    stop_margin: float | None = None,
    stop_blocked: bool = False,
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
    say = log or (lambda line: None)
    robot = make_robot(scene, physics.timestep)
    t0 = time.perf_counter()
    first = planner(scene, options, physics, None)
    plan_seconds = first.stats.plan_time
    replans: list[dict] = []
    stops: list[dict] = []
    executed: list[Edge] = []
    pieces: list[np.ndarray] = []
    owner: list[np.ndarray] = []
    ends: list[int] = []
    failure = ""
    with (
        Ensemble(scene, robot, [draw], physics.physical()) as truth,
        Ensemble(scene, robot, [nominal_draw(scene)], physics) as model,
    ):
        layout = truth.layout
        start_problem = truth.start_problems[0]
        observed = truth.starts[0].copy()
        pieces.append(observed[None])
        owner.append(np.array([0]))
        if start_problem:
            failure = f"the true world's start is impossible: {start_problem}"
        elif not first.solved:
            failure = "no plan was found"
        remaining = _steps_of(first) if not failure else []
        # the state the plan expects now, and after each of its remaining edges
        expected = np.asarray(first.result.start, float)
        predicted = [e.config for e in first.result.edges]
        action_count = 0
        steps_done = 0
        stopped = False  # the last edge was stopped part-way
        check_next = False  # check the rest of the plan before the next edge
        recheck_in = 0  # edges until a deferred replan is due (0: none is)
        names = [o.name for o in scene.objects]
        while not failure:
            drift = _drift(robot, layout, observed, expected)
            checked = replan and (drift > tolerance or not remaining or stopped or check_next)
            if checked:
                reaches, forecast, problem = _predict(model, observed, remaining)
                if reaches and not remaining:
                    break  # every goal condition holds
                # after a failed replan, the next waits until the plan fails at its next edge or is done
                urgent = not replans or replans[-1]["solved"] or not forecast or not remaining
                if reaches:
                    expected, predicted, recheck_in = observed, forecast, 0
                    say(f"edge {len(executed)}: drift {drift:.3f} m; the rest of the plan still reaches the goal")
                elif not urgent:
                    expected, predicted, recheck_in = observed, forecast, len(forecast)
                    say(f"edge {len(executed)}: {problem}; the next replan waits for its {len(forecast)} valid edges")
                elif len(replans) < max_replans:
                    why = problem if remaining else "the plan is done but a goal condition does not hold"
                    after_stop = stops[-1] if stopped and stops else None
                    if after_stop:
                        why = f"edge {after_stop['edge']} stopped, {stop_cause(after_stop)}; {why}"
                    seed = options.seed + 1000 * (len(replans) + 1)
                    limit = replan_time_limit or options.time_limit
                    warm = [actions for actions, _ in remaining[: len(forecast)]] if warm_replans else []
                    new = planner(scene, replace(options, seed=seed, time_limit=limit), physics, observed, warm)
                    plan_seconds += new.stats.plan_time
                    replans.append(_replan_record(scene, new, robot, len(executed), drift, why, seed, after_stop))
                    say(f"edge {len(executed)}: replan ({why}): {'solved' if new.solved else 'not solved'}")
                    if new.solved:
                        remaining = _steps_of(new)
                        expected, predicted, recheck_in = observed, [e.config for e in new.result.edges], 0
                    else:  # the old plan goes on along its edges predicted valid
                        expected, predicted, recheck_in = observed, forecast, len(forecast)
            stopped = check_next = False
            if not remaining:
                break
            actions, planned = remaining[0]
            watch = None
            if replan and stop_margin and len(replans) < max_replans:
                watch, valid = _watch_edge(model, observed, actions, planned, stop_margin, names)
                if not valid and not checked:  # it would fail as predicted: check the rest, replan first
                    check_next = True
                    continue
            remaining.pop(0)
            rule = watch.first_stray if watch else None
            halting = ("robot",) if replan and stop_blocked and len(replans) < max_replans else ()
            out = truth.run(
                np.array([0]),
                observed[None],
                actions,
                action_count,
                record=True,
                planned=planned,
                stop=rule,
                stop_invalid=halting,
            )
            assert out.qpos is not None  # asked for with record=True
            qpos = out.qpos[0]
            actions = out.actions[0]  # as the true world ran them (re-timed to the robot's pose and speed)
            stopped = bool(out.stopped[0] >= 0)
            if stopped:
                actions = list(truncate(actions, int(out.stopped[0]) + 1))
                if out.reason[0]:  # the robot was blocked
                    stop = {"edge": len(executed), "step": int(out.stopped[0]), "cause": "blocked"}
                else:
                    assert watch is not None and watch.stray is not None  # only the watch's rule stops otherwise
                    stray = watch.stray
                    stop = {"edge": len(executed), "step": stray.step, "cause": "off track"}
                    stop |= {"body": stray.body, "distance": stray.distance}
                stops.append(stop)
                extra = f" by {stop['distance']:.3f} m" if "distance" in stop else ""
                say(f"edge {len(executed)}: stopped at step {stop['step']}: {stop_cause(stop)}{extra}")
            if not out.ok[0]:
                failure = (
                    f"edge {len(executed)} is invalid in the true world at step {int(out.step[0])} "
                    f"({truth.reason_names[int(out.reason[0])]}, in its action {int(out.action[0])})"
                )
                actions = list(truncate(actions, len(qpos)))
            if actions and len(qpos):
                mark = np.empty(len(qpos), int)
                pos = 0
                for a in actions:
                    mark[pos : pos + a.steps] = action_count
                    pos += a.steps
                    ends.append(steps_done + min(pos, len(qpos)))
                    action_count += 1
                mark[pos:] = action_count - 1
                ends[-1] = steps_done + len(qpos)
                pieces.append(qpos)
                owner.append(mark)
                steps_done += len(qpos)
                executed.append(Edge(tuple(actions), out.end[0].copy()))
            observed = out.end[0].copy()
            expected = predicted.pop(0) if predicted else observed
            if recheck_in:
                recheck_in -= 1
                check_next = recheck_in == 0  # the edge predicted to fail is next
    conditions = goal_conditions(scene, layout, observed)
    reached = not failure and all(c.holds for c in conditions)
    if not failure and not reached:
        failure = "a goal condition does not hold at the end: " + ", ".join(c.name for c in conditions if not c.holds)
    configs = np.concatenate(pieces)
    trace = Replay(
        not failure.startswith("edge"),  # every executed step valid
        reached,
        failure,
        configs,
        np.concatenate(owner),
        ends,
        [e.config for e in executed],
        physics.timestep,
        layout,
    )
    planner_doc = options.to_json() | {"physics": asdict(physics)}
    stats = first.stats.to_json()
    document = path_document(scene, planner_doc, stats, reached, executed, trace if executed else None, robot)
    document["format"] = FORMAT
    document["execution"] = {
        "world": {
            "seed": draw.seed,
            "index": draw.index,
            "start_problem": start_problem,
            "object_offsets": draw.offsets.tolist(),
            "mass_scale": draw.mass_scale.tolist(),
            "resistance_scale": draw.resistance_scale.tolist(),
            "speed_factors": [draw.actuation_factor(j) for j in range(action_count)],
        },
        "uncertainty": asdict(scene.uncertainty),
        "replan": replan,
        "tolerance": tolerance,
        "stop_margin": stop_margin,
        "stop_blocked": stop_blocked,
        "warm_replans": warm_replans,
        "stops": stops,
        "initial_plan": {
            "solved": first.solved,
            "plan_time": first.stats.plan_time,
            "edges": len(first.result.edges),
            "path": _plan_path(scene, first, robot),
        },
        "replans": replans,
        "plan_time": plan_seconds,
        "wall_time": time.perf_counter() - t0,
        "edges_executed": len(executed),
        "goal_reached": reached,
        "failure": failure,
        "conditions": [asdict(c) for c in conditions],
    }
    return Execution(reached, failure, document, replans, stops)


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
) -> tuple[bool, list[np.ndarray], str]:
    """The rest of a plan simulated from `config` in the nominal physics: whether every edge is valid and
    every goal condition holds at the end, the configuration after each edge (as far as valid), and the
    problem if not."""
    states: list[np.ndarray] = []
    current = np.asarray(config, float)
    for e, (actions, planned) in enumerate(edges):
        out = model.run(np.array([0]), current[None], actions, 0, planned=planned)
        if not out.ok[0]:
            return (
                False,
                states,
                f"the rest of the plan is invalid in its edge {e} ({model.reason_names[out.reason[0]]})",
            )
        current = out.end[0]
        states.append(current.copy())
    failed = [c.name for c in goal_conditions(model.scene, model.layout, current) if not c.holds]
    if failed:
        return False, states, "the rest of the plan no longer reaches " + ", ".join(failed)
    return True, states, ""


def _drift(robot, layout, observed: np.ndarray, predicted: np.ndarray) -> float:
    """The largest distance (m) of an object's centre or the robot's trace point from its predicted place."""
    objects = layout.objects(observed)[:, :2] - layout.objects(predicted)[:, :2]
    worst = float(np.hypot(objects[:, 0], objects[:, 1]).max(initial=0.0))
    a, b = robot.trace_point(observed), robot.trace_point(predicted)
    return max(worst, float(np.hypot(a[0] - b[0], a[1] - b[1])))
