"""The hybrid kinodynamic RRT of King, Cognetti and Srinivasa (ICRA 2016), their Algorithm 3.

Every extension samples x_rand, finds the nearest tree node x_near, and draws k candidate action
sequences: with probability p_rand one random robot control, otherwise a noisy object-centric primitive
(a transit toward x_rand's robot pose, or a push of one object toward its pose in x_rand). All k are rolled
out in one batch by the propagator (truncated at their first invalid state), and the one ending nearest to
x_rand joins the tree. p_rand = 0 is the "object-centric" planner, 1 the "robot-centric" one. By default
the other valid candidates join the tree too (`PlannerOptions.keep`); `keep="nearest"` is the paper's rule.

`extend` is one such extension, the loop's whole body; `plan_with` repeats it until the goal, the time
limit or the iteration cap. The planner knows a propagator (`simulate(starts, controls)`) and a robot
(actions, controls, sampling); it never touches the physics engine itself.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from rearrange.goals import GoalTest
from rearrange.options import (
    GOAL_TESTS,
    KEEP,
    PLANNERS,
    PRESETS,
    MetricWeights,
    OptionsError,
    PlannerOptions,
    planner_options,
)
from rearrange.plan_stats import PlanStats, Progress
from rearrange.policy import ActionPolicy, FixedMix, build_candidate, candidate_rewards, choose_primitive, make_policy
from rearrange.robots import Action, Robot
from rearrange.routes import RouteGuide, route_guide
from rearrange.scene import Scene
from rearrange.state import StateLayout
from rearrange.tree import Tree, make_embedding

__all__ = [
    "GOAL_TESTS",
    "KEEP",
    "PLANNERS",
    "PRESETS",
    "Edge",
    "Extension",
    "MetricWeights",
    "OptionsError",
    "PlanResult",
    "PlanStats",
    "PlannerOptions",
    "Progress",
    "Propagator",
    "Search",
    "Tree",
    "closest_candidate",
    "draw_arms",
    "draw_candidates",
    "extend",
    "plan_with",
    "planner_options",
    "primitive_candidate",
    "sample_configuration",
    "truncate",
]


class Propagator(Protocol):
    """Rolls out candidates: see `rearrange.world.World.simulate` (each candidate's controls an array, or
    lazy controls with `steps` and `segment(begin, end)`; `columns`, the configuration columns to record
    at each step). `reason_names[code]` names why a candidate stopped early."""

    reason_names: tuple[str, ...]

    def simulate(
        self,
        starts: np.ndarray,
        controls: list,
        deadline: float | None = None,
        clock: Callable[[], float] = time.perf_counter,
        *,
        columns: Sequence[int] | np.ndarray | None = None,
    ) -> Any: ...


@dataclass(frozen=True)
class Edge:
    """The actions that lead from a node's parent to the node, and the node's configuration."""

    actions: tuple[Action, ...]
    config: np.ndarray


@dataclass
class PlanResult:
    """What the search found: `edges` from the start to the goal node (empty unless solved), the run's
    statistics, and the search itself (`tree`, and per extension its x_rand and the planning time at its
    end), for drawings of the tree."""

    solved: bool
    start: np.ndarray
    edges: list[Edge]
    stats: PlanStats
    tree: Tree | None = None
    samples: np.ndarray | None = None  # (extensions, nq): x_rand of each extension
    sample_times: np.ndarray | None = None  # (extensions,): s of planning when each extension ended


@dataclass
class Search:
    """Everything one search needs besides the tree: the problem, the robot, the propagator, the options,
    the metric, and the statistics it adds to. `deadline` is a value of the options' clock
    (`options.now()`) or None."""

    scene: Scene
    robot: Robot
    propagator: Propagator
    options: PlannerOptions
    deadline: float | None = None
    stats: PlanStats = field(default_factory=PlanStats)
    policy: ActionPolicy | None = None  # chooses each candidate's arm; None: `make_policy(options, ...)`

    def __post_init__(self) -> None:
        self.layout = StateLayout(self.robot.dof, len(self.scene.objects))
        self.goal_test = GoalTest(self.scene, self.layout)
        headings = [i for g, i in zip(self.goal_test.goals, self.goal_test.goal_objects) if g.yaw is not None]
        self.embed = make_embedding(
            self.robot, len(self.scene.objects), self.goal_test.condition_objects, self.options.weights, headings
        )
        # the conditions not met at the node nearest to meeting them all, and that node's object poses, for
        # goal-biased sampling
        self.unmet: np.ndarray | None = None
        self.anchor: np.ndarray | None = None
        if self.policy is None:
            self.policy = make_policy(self.options, len(self.scene.objects))
        # route-guided goal samples (`goal_route`): None when off, the scene has no single object goal, or its
        # goal object's way is no detour of at least `route_detour`
        self.route: RouteGuide | None = None
        if self.options.goal_route > 0 and self.goal_test.goal_objects:
            column = self.layout.xy_columns(self.goal_test.goal_objects[0]).start
            self.route = route_guide(self.scene, column, self.options.route_detour)
        if self.options.goal_route > 0:
            self.stats.route_guided = self.route is not None

    def new_tree(self, start: np.ndarray, warm_start: Sequence[Sequence[Action]] = ()) -> Tree:
        """A tree holding `start` and, after it, the chain of `warm_start`'s edges (the rest of an earlier plan,
        say) rolled out one after another for as long as each runs valid to its end (nodes of extension 0)."""
        tree = Tree(self.embed, self.layout.size)
        config = np.asarray(start, float)
        node = tree.add(config, -1, ())
        for actions in warm_start:
            out = self.roll_out(config, [list(actions)])
            if out.expired or not out.ok[0] or int(out.valid_steps[0]) < sum(a.steps for a in actions):
                break
            config = out.end[0].copy()
            node = tree.add(config, node, tuple(actions), 0)
        return tree

    def in_goal(self, configs: np.ndarray) -> np.ndarray:
        """Whether every goal condition holds, per configuration."""
        return self.goal_test.holds(configs)

    def goal_gap(self, config: np.ndarray) -> float:
        """How far `config` is from meeting every goal condition (0 when it does; `GoalTest.gap`)."""
        return self.goal_test.gap(config)

    def push_targets(self, x_near: np.ndarray) -> tuple[int, ...]:
        """The objects a push aimed at the goal may move from `x_near`: those of the conditions unmet there
        (all the conditions' objects if every one holds, every object if no condition names one)."""
        test = self.goal_test
        if len(test.conditions) == 1 and test.goal_objects:  # one object goal: its object, at no cost
            return test.goal_objects
        unmet = ~test.per_condition(x_near)
        objects = [i for c, i in zip(unmet[: len(test.goals)], test.goal_objects) if c]
        for c, clear in zip(unmet[len(test.goals) :], test.clears):
            if c:
                objects += [i for i in clear.objects if i not in objects]
        objects = sorted(set(objects)) or list(test.condition_objects)
        return tuple(objects) or tuple(range(len(self.scene.objects)))

    def roll_out(self, x_near: np.ndarray, candidates: list[list[Action]]) -> Any:
        """Roll the candidates out from `x_near` (controls made lazily where the robot can) and count it.
        Each step records only what the goal test reads (`GoalTest.track_columns`)."""
        make = getattr(self.robot, "lazy_controls", self.robot.controls)
        controls = [make(c, self.layout.robot(x_near)) for c in candidates]
        out = self.propagator.simulate(
            x_near[None], controls, self.deadline, clock=self.options.now, columns=self.goal_test.track_columns
        )
        self.stats.physics_steps += out.steps_simulated
        self.stats.physics_time += out.physics_seconds
        self.stats.physics_thread_time += out.thread_seconds
        return out


@dataclass
class Extension:
    """What one extension did: its sample and nearest node, the candidates and their roll-outs (whose `qpos`
    holds the goal test's track, `GoalTest.track_columns`), the chosen candidate (None when none was valid),
    the nodes it added, and the node in the goal if it reached it. `expired`: the deadline passed
    mid-extension, which then added nothing."""

    x_rand: np.ndarray
    near: int
    candidates: list[list[Action]]
    rollouts: Any
    chosen: int | None = None
    added: list[int] = field(default_factory=list)
    goal_node: int | None = None
    expired: bool = False


def extend(search: Search, tree: Tree, rng: np.random.Generator, *, x_rand: np.ndarray | None = None) -> Extension:
    """One extension of Algorithm 3: sample x_rand (unless given), find x_near, draw k candidates, roll them
    out (each truncated at its first invalid state), choose the valid one nearest x_rand (or, with
    `goal_test="all"`, one that reaches the goal), and add it, and with `keep="valid"` every other valid
    candidate, to the tree. A chosen candidate that passes through the goal is cut where it enters it."""
    options, stats = search.options, search.stats
    extension = stats.iterations
    stats.iterations += 1
    if x_rand is None:
        x_rand = sample_configuration(
            rng,
            search.robot,
            search.scene,
            options.goal_bias,
            goal_test=search.goal_test,
            unmet=search.unmet,
            anchor=search.anchor,
            route=search.route,
            goal_route=options.goal_route,
        )
    near = tree.nearest(x_rand)
    x_near = tree.configs[near].copy()
    targets = search.push_targets(x_near)
    policy = search.policy
    assert policy is not None
    candidates, arms = draw_arms(rng, search.robot, search.scene, x_near, x_rand, options, policy, targets)
    n_random = arms.count("random")
    stats.random_candidates += n_random
    stats.primitive_candidates += len(candidates) - n_random
    out = search.roll_out(x_near, candidates)
    result = Extension(x_rand, near, candidates, out)
    if out.expired:
        result.expired = True
        return result
    if policy.adaptive:  # the bandit learns what each arm achieved
        policy.update(arms, *candidate_rewards(search.embed, search.goal_gap, x_near, x_rand, out))
        stats.count_arms(arms)
    stats.candidates += len(candidates)
    for r in out.reason[out.reason > 0]:
        stats.count_invalid(search.propagator.reason_names[int(r)])
    ok = np.flatnonzero(out.ok)
    stats.discarded_candidates += len(candidates) - len(ok)
    chosen = closest_candidate(search.embed, out, x_rand)
    if chosen is None:
        stats.failed_extensions += 1
        return result
    if options.goal_test == "all":  # any candidate that reaches the goal wins over the nearest one
        reaching = [i for i in ok if search.goal_test.holds_along(out.qpos[i]).any()]
        if reaching:
            chosen = int(reaching[0])
    result.chosen = chosen
    actions, end = _chosen_edge(search, x_near, candidates[chosen], out, chosen, stats)
    node = tree.add(end, near, actions, extension)
    result.added.append(node)
    if search.goal_gap(end) == 0.0:
        result.goal_node = node
        return result
    if options.keep == "valid":
        for i in ok.tolist():
            if i != chosen and not np.array_equal(out.end[i], x_near):
                node = tree.add(out.end[i], near, truncate(candidates[i], int(out.valid_steps[i])), extension)
                result.added.append(node)
                if search.goal_gap(out.end[i]) == 0.0:  # only with goal_test "chosen" or "end"
                    result.goal_node = node
                    break
    return result


def _chosen_edge(
    search: Search, x_near: np.ndarray, candidate: list[Action], out: Any, i: int, stats: PlanStats
) -> tuple[tuple[Action, ...], np.ndarray]:
    """The chosen candidate's valid actions and end; with `goal_test` "all" or "chosen", cut where it first
    enters the goal (re-simulated, so the edge ends settled at rest)."""
    valid = int(out.valid_steps[i])
    if valid < sum(a.steps for a in candidate):
        stats.truncated_candidates += 1
    actions, end = truncate(candidate, valid), out.end[i]
    if search.options.goal_test == "end":
        return actions, end
    inside = np.flatnonzero(search.goal_test.holds_along(out.qpos[i]))
    if len(inside) and inside[0] < valid - 1 and not search.in_goal(end):
        cut = truncate(list(actions), int(inside[0]) + 1)
        cut_out = search.roll_out(x_near, [list(cut)])
        if cut_out.ok[0] and search.in_goal(cut_out.end[0]):
            return cut, cut_out.end[0]
    return actions, end


def plan_with(
    scene: Scene,
    robot: Robot,
    propagator: Propagator,
    start: np.ndarray,
    options: PlannerOptions,
    progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    warm_start: Sequence[Sequence[Action]] = (),
) -> PlanResult:
    """Grow the hybrid RRT from `start` until a node's goal object lies in the goal region, the time limit,
    `max_iterations`, or `should_stop()` (checked between extensions). With `warm_start`, the tree starts
    with those edges from `start` as far as they run valid (`Search.new_tree`)."""
    rng = np.random.default_rng(options.seed)
    now = options.now
    t_start = now()
    search = Search(scene, robot, propagator, options, deadline=t_start + options.time_limit)
    stats = search.stats
    start = np.asarray(start, float)
    tree = search.new_tree(start, warm_start)
    best = _BestNode(search, start)
    goal_node = 0 if best.gap == 0.0 else -1
    for node in range(1, tree.size):  # the warm start's chain
        if best.note(tree.configs[node]) == 0.0 and goal_node < 0:
            goal_node = node
    last_report = -1.0
    samples: list[np.ndarray] = []
    sample_times: list[float] = []
    arm_log = _ArmLog(search) if search.policy is not None and search.policy.adaptive else None
    while goal_node < 0:
        elapsed = now() - t_start
        if arm_log is not None:
            arm_log.sample(elapsed)
        if _out_of_budget(options, stats, elapsed, should_stop):
            break
        if progress is not None and elapsed - last_report >= 0.25:
            last_report = elapsed
            progress(best.progress(elapsed, tree))
        step = extend(search, tree, rng)
        if step.expired:  # the time limit passed mid-extension: drop it
            break
        samples.append(step.x_rand)
        sample_times.append(now() - t_start)
        for node in step.added:
            best.note(tree.configs[node])
        if step.goal_node is not None:
            goal_node = step.goal_node

    stats.plan_time = now() - t_start
    if arm_log is not None:
        arm_log.sample(stats.plan_time, last=True)
    stats.nodes = tree.size
    stats.best_distance = best.gap
    if progress is not None:
        progress(best.progress(stats.plan_time, tree))
    edges = [Edge(tree.edges[i], tree.configs[i].copy()) for i in tree.path_to(goal_node)[1:]] if goal_node >= 0 else []
    samples_array = np.array(samples).reshape(-1, search.layout.size)
    return PlanResult(goal_node >= 0, start, edges, stats, tree, samples_array, np.array(sample_times))


def _out_of_budget(
    options: PlannerOptions, stats: PlanStats, elapsed: float, should_stop: Callable[[], bool] | None
) -> bool:
    """Whether the search must stop before another extension: time limit, iteration cap or a stop request."""
    if elapsed >= options.time_limit:
        return True
    if options.max_iterations is not None and stats.iterations >= options.max_iterations:
        return True
    return should_stop is not None and should_stop()


class _BestNode:
    """The smallest goal gap the tree has reached, and with several goal conditions which of them hold
    there; that node's unmet conditions and object poses are what the sampler focuses on (`Search.unmet`,
    `Search.anchor`)."""

    def __init__(self, search: Search, start: np.ndarray) -> None:
        self.search = search
        self.gap = search.goal_gap(start)
        self.n_conditions = len(search.goal_test.conditions)
        self.met = search.goal_test.met(start)
        search.unmet = ~search.goal_test.per_condition(start)
        search.anchor = search.layout.objects(start).copy()
        if search.route is not None:
            search.route.note(start)

    def note(self, config: np.ndarray) -> float:
        """Take in a new node's configuration; returns its goal gap."""
        search = self.search
        if search.route is not None:
            search.route.note(config)
        gap = search.goal_gap(config)
        if gap < self.gap:
            self.gap = gap
            if self.n_conditions > 1:
                held = search.goal_test.per_condition(config)
                self.met, search.unmet = int(held.sum()), ~held
                search.anchor = search.layout.objects(config).copy()
            else:
                self.met = int(gap == 0.0)
        return gap

    def progress(self, elapsed: float, tree: Tree) -> Progress:
        """The progress report at `elapsed` seconds."""
        search = self.search
        stats = search.stats
        return Progress(elapsed, stats.iterations, tree.size, self.gap, self.met, self.n_conditions, _arm_share(search))


def _arm_share(search: Search) -> tuple[float, ...] | None:
    """The adaptive policy's arm probabilities now, for progress displays (None for a fixed mix)."""
    if search.policy is None or not search.policy.adaptive:
        return None
    return tuple(float(p) for p in search.policy.probabilities())


class _ArmLog:
    """The adaptive policy's arm probabilities over a run, into `stats.arm_probabilities`: rows of
    (extensions so far, s of planning, one probability per arm), at extensions 0, 1, 2, 3, 4, 5, 7, 9, ...
    (each next at least 1.25 times the last) and at the end."""

    def __init__(self, search: Search):
        self.search, self.next = search, 0
        assert search.policy is not None
        search.stats.arm_names = list(search.policy.arms)
        search.stats.arm_probabilities = []

    def sample(self, elapsed: float, last: bool = False) -> None:
        stats, policy = self.search.stats, self.search.policy
        assert policy is not None and stats.arm_probabilities is not None
        if stats.iterations < self.next and not last:
            return
        rows = stats.arm_probabilities
        row = [stats.iterations, round(elapsed, 4), *(round(float(p), 4) for p in policy.probabilities())]
        if rows and rows[-1][0] == stats.iterations:
            rows[-1] = row
        else:
            rows.append(row)
        self.next = max(self.next + 1, math.ceil(1.25 * stats.iterations))


def truncate(actions: list[Action], steps: int) -> tuple[Action, ...]:
    """The prefix of an action sequence that covers its first `steps` physics steps."""
    kept = []
    for action in actions:
        if steps <= 0:
            break
        kept.append(action if action.steps <= steps else action.truncated(steps))
        steps -= action.steps
    return tuple(kept)


def draw_candidates(
    rng: np.random.Generator,
    robot: Robot,
    scene: Scene,
    x_near: np.ndarray,
    x_rand: np.ndarray,
    targets: int | Sequence[int],
    options: PlannerOptions,
) -> tuple[list[list[Action]], int]:
    """The k candidates of one extension (Algorithm 3): each, with probability p_rand, one random robot
    action, else a noisy primitive sequence toward x_rand (pushes aimed at `targets`, the goal's objects, in
    `target_probability` of them). Returns them and how many are random."""
    aims = (int(targets),) if isinstance(targets, (int, np.integer)) else tuple(int(t) for t in targets)
    candidates, arms = draw_arms(
        rng, robot, scene, x_near, x_rand, options, FixedMix(options, len(scene.objects)), aims
    )
    return candidates, arms.count("random")


def draw_arms(
    rng: np.random.Generator,
    robot: Robot,
    scene: Scene,
    x_near: np.ndarray,
    x_rand: np.ndarray,
    options: PlannerOptions,
    policy: ActionPolicy,
    targets: Sequence[int],
) -> tuple[list[list[Action]], list[str]]:
    """The k candidates of one extension, each of the arm `policy` chooses for it (`rearrange.policy`), pushes
    of the goal's objects aimed at one of `targets`, and their arms."""
    candidates, arms = [], []
    for _ in range(options.k):
        arm, obj = policy.choose(rng, tuple(targets))
        candidates.append(build_candidate(arm, obj, rng, robot, scene, x_near, x_rand, options))
        arms.append(arm)
    return candidates, arms


def closest_candidate(embed: Callable[[np.ndarray], np.ndarray], rollouts: Any, x_rand: np.ndarray) -> int | None:
    """Index of the valid candidate whose settled end is nearest x_rand in the metric, or None if none is."""
    ok = np.flatnonzero(rollouts.ok)
    if len(ok) == 0:
        return None
    return int(ok[np.argmin(np.linalg.norm(embed(rollouts.end[ok]) - embed(x_rand[None]), axis=1))])


def sample_configuration(
    rng: np.random.Generator,
    robot: Robot,
    scene: Scene,
    goal_bias: float,
    goal_test: GoalTest | None = None,
    unmet: np.ndarray | None = None,
    anchor: np.ndarray | None = None,
    route: RouteGuide | None = None,
    goal_route: float = 0.0,
) -> np.ndarray:
    """Uniform over the bounds for the robot and each object; with probability `goal_bias` the objects of
    goal conditions are put where the conditions want them (`GoalTest.sample`: every condition when there is
    one, else the met ones and a random subset of the `unmet` ones, the rest at their `anchor` poses). With a
    `route` guide, `goal_route` of those goal samples put the goal's object at a point ahead along its route
    round the obstacles instead (`RouteGuide.propose`; the goal region itself when the point would lie past
    it)."""
    b = scene.bounds
    n = len(scene.objects)
    objects = np.column_stack([rng.uniform(*b.x, n), rng.uniform(*b.y, n), rng.uniform(-math.pi, math.pi, n)])
    if rng.random() < goal_bias:
        layout = StateLayout(robot.dof, n)
        test = goal_test or GoalTest(scene, layout)
        point = route.propose(rng) if route is not None and rng.random() < goal_route else None
        if point is None:
            test.sample(rng, objects, unmet, anchor)
        else:
            objects[test.goal_objects[0], :2] = point
    return StateLayout(robot.dof, n).join(robot.sample_config(rng, 1)[0], objects)


def primitive_candidate(
    rng: np.random.Generator,
    robot: Robot,
    scene: Scene,
    x_near: np.ndarray,
    x_rand: np.ndarray,
    targets: int | Sequence[int],
    options: PlannerOptions,
) -> list[Action]:
    """A noisy primitive sequence from x_near toward x_rand: a transit, or a push of one object (one of
    `targets` in `target_probability` of pushes, else any object)."""
    aims = (int(targets),) if isinstance(targets, (int, np.integer)) else tuple(int(t) for t in targets)
    arm, obj = choose_primitive(rng, options, len(scene.objects), aims)
    return build_candidate(arm, obj, rng, robot, scene, x_near, x_rand, options)
