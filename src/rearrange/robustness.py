"""Open-loop robustness of a path: its success rate over worlds drawn from the scene's `Uncertainty`.

`evaluate` replays a path's actions, unchanged, in N perturbed worlds (`rearrange.ensemble`), all worlds of a
group in the same batched roll-outs, and says in how many every step stays valid and every goal condition
holds at the end, with a 95% Wilson interval. A world whose drawn start is itself impossible (an object
pushed into an obstacle, say) cannot reach the goal whatever the plan: it is counted apart, in
`invalid_starts`, and left out of the rate. For each failed world it records what failed (an invalid step and
why, or which goal condition does not hold) and where (the action, the time into the path, the robot's
position).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from scipy.stats import binomtest

from rearrange.ensemble import Ensemble, draw_worlds
from rearrange.goals import GoalTest, describe_condition
from rearrange.path import replay
from rearrange.robots import Action, Robot, make_robot, start_configuration
from rearrange.scene import Goal, Scene, Uncertainty
from rearrange.state import StateLayout
from rearrange.world import PhysicsOptions, physics_for

__all__ = [
    "FORMAT",
    "Condition",
    "RobustnessReport",
    "WorldOutcome",
    "count_successes",
    "evaluate",
    "goal_conditions",
    "path_outcomes",
    "success_interval",
]

FORMAT = "rearrange-robustness/1"
GROUP = 100  # worlds rolled out together; bounds the memory of one group's controls and states


@dataclass(frozen=True)
class Condition:
    """One goal condition in one configuration: its description, whether it holds, and how far it is from
    holding (m; 0 when it holds)."""

    name: str
    holds: bool
    gap: float


def goal_conditions(scene: Scene, layout: StateLayout, config: np.ndarray) -> list[Condition]:
    """Every goal condition of the scene evaluated in `config`: its name, whether it holds, and how far the
    configuration is from meeting it (`GoalTest.gap` of that condition alone)."""
    test = GoalTest(scene, layout)
    held = test.per_condition(np.asarray(config, float))
    out = []
    for c, h in zip(test.conditions, held):
        alone = (
            replace(scene, goals=(c,), keep_clear=())
            if isinstance(c, Goal)
            else replace(scene, goals=(), keep_clear=(c,))
        )
        out.append(Condition(describe_condition(c), bool(h), GoalTest(alone, layout).gap(config)))
    return out


def success_interval(successes: int, trials: int) -> tuple[float, float]:
    """The 95% Wilson score interval of a success rate ([0, 1] with no trials)."""
    if trials == 0:
        return 0.0, 1.0
    ci = binomtest(successes, trials).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


@dataclass
class WorldOutcome:
    """What happened in one drawn world. `failure` is "" on success, else "start" (an impossible start),
    "invalid" (a step; `reason` names why) or "goal" (`condition` names the first that does not hold)."""

    world: int
    success: bool
    failure: str = ""
    reason: str = ""
    condition: str = ""
    gap: float = 0.0  # m the failed goal condition is from holding
    action: int | None = None  # index of the action where the path failed (None for start and goal)
    action_type: str = ""
    time: float | None = None  # s into the path of the invalid step
    where: tuple[float, float] | None = None  # the robot's trace point there
    start_problem: str = ""
    objects: dict[str, list[float]] = field(default_factory=dict)  # where the objects ended (x, y, yaw)


@dataclass
class RobustnessReport:
    """The outcome over all drawn worlds (`to_json` is the JSON that `rearrange robustness` writes)."""

    scene: Scene
    uncertainty: Uncertainty
    seed: int
    trials: int
    invalid_starts: int
    successes: int
    nominal_success: bool
    nominal_problem: str
    worlds: list[WorldOutcome]
    seconds: float
    steps_simulated: int

    @property
    def valid_worlds(self) -> int:
        """Worlds whose start is possible: the denominator of the success rate."""
        return self.trials - self.invalid_starts

    @property
    def success_rate(self) -> float:
        """Successes over the worlds with a possible start (0 if there are none)."""
        return self.successes / self.valid_worlds if self.valid_worlds else 0.0

    @property
    def interval(self) -> tuple[float, float]:
        return success_interval(self.successes, self.valid_worlds)

    def failure_counts(self) -> dict[str, dict[str, int]]:
        """Failed worlds counted by what failed (reason or condition) and by the action where they failed."""
        what: Counter[str] = Counter()
        where: Counter[str] = Counter()
        for w in self.worlds:
            if w.success or w.failure == "start":
                continue
            what[f"invalid: {w.reason}" if w.failure == "invalid" else f"goal: {w.condition}"] += 1
            if w.action is not None:
                where[f"action {w.action} ({w.action_type})"] += 1
            else:
                where["at the end"] += 1
        return {"by_what": dict(what.most_common()), "by_action": dict(where.most_common())}

    def to_json(self) -> dict:
        low, high = self.interval
        return {
            "format": FORMAT,
            "scene": {"name": self.scene.name, "path": self.scene.source, "sha256": self.scene.sha256},
            "uncertainty": asdict(self.uncertainty),
            "seed": self.seed,
            "trials": self.trials,
            "invalid_starts": self.invalid_starts,
            "valid_worlds": self.valid_worlds,
            "successes": self.successes,
            "success_rate": self.success_rate,
            "interval": [low, high],
            "interval_method": "wilson, 95%",
            "success_rate_all_worlds": self.successes / self.trials if self.trials else 0.0,
            "nominal": {"success": self.nominal_success, "problem": self.nominal_problem},
            "failures": self.failure_counts(),
            "seconds": self.seconds,
            "steps_simulated": self.steps_simulated,
            "worlds": [_world_json(w) for w in self.worlds],
        }

    def summary(self) -> str:
        """One paragraph for the terminal."""
        low, high = self.interval
        lines = [
            f"{self.scene.name}: {self.successes}/{self.valid_worlds} perturbed worlds reach the goal "
            f"({100 * self.success_rate:.1f}%, 95% interval {100 * low:.1f}-{100 * high:.1f}%); "
            f"{self.invalid_starts} of {self.trials} drawn starts impossible; nominal world: "
            f"{'reaches the goal' if self.nominal_success else self.nominal_problem} ({self.seconds:.1f} s)"
        ]
        counts = self.failure_counts()
        if counts["by_what"]:
            lines.append("  failed: " + ", ".join(f"{k} x{v}" for k, v in counts["by_what"].items()))
            lines.append("  where: " + ", ".join(f"{k} x{v}" for k, v in list(counts["by_action"].items())[:6]))
        return "\n".join(lines)


def _world_json(w: WorldOutcome) -> dict:
    out: dict[str, object] = {"world": w.world, "success": w.success}
    if w.failure:
        out["failure"] = w.failure
    for key in ("reason", "condition", "action_type", "start_problem"):
        if getattr(w, key):
            out[key] = getattr(w, key)
    if w.failure == "goal":
        out["gap"] = w.gap
    for key in ("action", "time"):
        if getattr(w, key) is not None:
            out[key] = getattr(w, key)
    if w.where is not None:
        out["where"] = list(w.where)
    if w.objects:
        out["objects"] = w.objects
    return out


def evaluate(
    scene: Scene,
    edges: list[list[Action]],
    trials: int,
    seed: int = 0,
    uncertainty: Uncertainty | None = None,
    physics: PhysicsOptions | None = None,
    robot: Robot | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RobustnessReport:
    """Replay `edges` open-loop from each of `trials` worlds drawn from `uncertainty` (default: the scene's)
    with `seed`. Every step is checked as in planning, but with no clearance margin (a margin is a planning
    choice, not part of the world). `progress(done, total)` is called as worlds finish."""
    uncertainty = uncertainty if uncertainty is not None else scene.uncertainty
    physics = (physics or physics_for(scene)).physical()
    robot = robot or make_robot(scene, physics.timestep)
    layout = StateLayout(robot.dof, len(scene.objects))
    t0 = time.perf_counter()
    start = start_configuration(scene, robot)
    nominal = replay(scene, start, edges, physics, robot)
    planned_starts = [start, *nominal.edge_ends]  # the nominal world's edge starts (as far as it is valid)
    outcomes: list[WorldOutcome] = []
    steps = 0
    for first in range(0, trials, GROUP):
        draws = draw_worlds(scene, uncertainty, min(GROUP, trials - first), seed, first)
        with Ensemble(scene, robot, draws, physics) as ensemble:
            group, group_steps = _evaluate_group(ensemble, edges, layout, planned_starts)
        outcomes += group
        steps += group_steps
        if progress is not None:
            progress(len(outcomes), trials)
    return RobustnessReport(
        scene=scene,
        uncertainty=uncertainty,
        seed=seed,
        trials=trials,
        invalid_starts=sum(o.failure == "start" for o in outcomes),
        successes=sum(o.success for o in outcomes),
        nominal_success=nominal.reached_goal,
        nominal_problem=nominal.problem,
        worlds=outcomes,
        seconds=time.perf_counter() - t0,
        steps_simulated=steps,
    )


def path_outcomes(
    ensemble: Ensemble, edges: list[list[Action]], planned_starts: list[np.ndarray]
) -> list[WorldOutcome]:
    """The path's outcome in each of the ensemble's worlds; `planned_starts[e]` is where the plan expected
    edge e to start."""
    outcomes, _ = _evaluate_group(ensemble, edges, ensemble.layout, planned_starts)
    return outcomes


def count_successes(ensemble: Ensemble, edges: list[list[Action]], planned_starts: list[np.ndarray]) -> int:
    """In how many of the ensemble's worlds the path succeeds (an impossible start counts as a failure)."""
    return sum(o.success for o in path_outcomes(ensemble, edges, planned_starts))


def _evaluate_group(
    ensemble: Ensemble, edges: list[list[Action]], layout: StateLayout, planned_starts: list[np.ndarray]
) -> tuple[list[WorldOutcome], int]:
    """The outcomes of one group of worlds (one batched roll-out per edge and chunk of steps);
    `planned_starts[e]` is where the plan expected edge e to start (`Ensemble.run`'s `planned`)."""
    scene, robot = ensemble.scene, ensemble.robot
    dt = ensemble.physics.timestep
    n = len(ensemble)
    outcomes: list[WorldOutcome | None] = [None] * n
    for k, problem in enumerate(ensemble.start_problems):
        if problem:
            outcomes[k] = WorldOutcome(ensemble.draws[k].index, False, "start", start_problem=problem)
    configs = ensemble.starts.copy()
    alive = np.array([o is None for o in outcomes])
    elapsed = np.zeros(n)  # s into the path at each world's current edge start
    first_action = 0
    steps = 0
    for e, actions in enumerate(edges):
        worlds = np.flatnonzero(alive)
        if len(worlds) == 0:
            break
        planned = planned_starts[e] if e < len(planned_starts) else None
        out = ensemble.run(worlds, configs[worlds], actions, first_action, planned=planned)
        steps += out.steps_simulated
        for j, k in enumerate(worlds.tolist()):
            if out.ok[j]:
                configs[k] = out.end[j]
                continue
            alive[k] = False
            a = int(out.action[j])
            outcomes[k] = WorldOutcome(
                ensemble.draws[k].index,
                False,
                "invalid",
                reason=ensemble.reason_names[int(out.reason[j])],
                action=first_action + a,
                action_type=_describe(actions[a]),
                time=float(elapsed[k] + out.step[j] * dt),
                where=_point(robot.trace_point(out.end[j])),
                objects=_objects(scene, layout, out.end[j]),
            )
        elapsed[worlds] += [(sum(a.steps for a in q) + ensemble.physics.settle_steps) * dt for q in out.actions]
        first_action += len(actions)
    for k in np.flatnonzero(alive).tolist():
        failed = [c for c in goal_conditions(scene, layout, configs[k]) if not c.holds]
        if failed:
            outcomes[k] = WorldOutcome(
                ensemble.draws[k].index,
                False,
                "goal",
                condition=failed[0].name,
                gap=failed[0].gap,
                objects=_objects(scene, layout, configs[k]),
            )
        else:
            outcomes[k] = WorldOutcome(ensemble.draws[k].index, True, objects=_objects(scene, layout, configs[k]))
    return [o for o in outcomes if o is not None], steps


def _point(p: tuple[float, float]) -> tuple[float, float]:
    return float(p[0]), float(p[1])


def _describe(action: Action) -> str:
    return f"{action.type} {action.object}" if action.object else action.type


def _objects(scene: Scene, layout: StateLayout, config: np.ndarray) -> dict[str, list[float]]:
    return {o.name: [float(v) for v in layout.object_pose(config, i)] for i, o in enumerate(scene.objects)}
