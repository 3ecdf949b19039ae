"""Robust planning (`rearrange plan --robust`): paths whose open-loop success over the scene's uncertainty is
high.

Techniques, each optional:

- Margins in the validity check. A robot closer than `clearance` to a static obstacle counts as touching
  it, and a footprint closer than `clearance` to the world bounds as leaving them (`PhysicsOptions.clearance`,
  MuJoCo's contact gap); a candidate truncated at an invalid step also gives up `backoff_share` of the
  steps it took (`PhysicsOptions.backoff_share`), since a robot that runs faster than commanded overshoots
  by a share of the distance it travelled. Paths then keep away from walls instead of grazing them.
- A goal margin. The search's goal test asks the goal object's centre to end `goal_margin` of the goal
  radius inside the goal disk, so small end errors leave it in the goal.
- Pushes aimed at the goal. At least `goal_push` of the pushes of the goal's object aim at a point of the
  inner goal (`PlannerOptions.goal_push`), so the goal is tried straight from the nodes the search extends,
  with fewer pushes whose errors add up on the way.
- A funnel test. A goal-reaching edge is replayed open-loop from its parent node in `funnel` perturbed
  worlds (drawn with a seed of their own: the objects moved from the parent's poses by each world's start
  offsets, their masses and resistance and the robot's speed perturbed); unless every goal condition holds
  at its end in at least `funnel_accept` of them, the goal node is retired and the search goes on.
- Selection over an ensemble. Every solution the search finds is replayed open-loop in `worlds` perturbed
  worlds (`rearrange.ensemble`, drawn with a seed of their own, so not the worlds an evaluation uses); a
  solution that succeeds in at least `accept` of them is taken at once, otherwise the search goes on for at
  most `extra_search` times the extensions the first solution took (a count, so the plan is the same from
  the same seed however fast the machine is). A solution is scored on half of the worlds first, and on the
  other half only if it can still be accepted. When it is rejected, the part of the tree that made it
  fragile is retired from the nearest-neighbour queries, so the tree grows elsewhere: the subtree of the
  edge where most worlds had an invalid step, or, if most worlds failed a goal condition instead, the goal
  node. Without `solutions`, the rejected solution with the best success rate is returned. With
  `solutions` N, the search stops at N rejected solutions, and successive rejects (`successive_rejects`)
  chooses among those it has: `budget` world roll-outs in all (those they were scored on included), spent
  in rounds on the same further worlds for every solution still in, the worst dropped after each round.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from rearrange.ensemble import Ensemble, draw_worlds
from rearrange.goals import GoalTest
from rearrange.options import OptionsError, PlannerOptions
from rearrange.pipeline import Solution, finish
from rearrange.plan_stats import PlanStats
from rearrange.planner import Edge, PlanResult, Progress, Search, Tree, extend
from rearrange.robots import Action, Robot, make_robot
from rearrange.robustness import WorldOutcome, path_outcomes
from rearrange.scene import Disk, Goal, Rectangle, Scene
from rearrange.world import PhysicsOptions, World, physics_for

__all__ = [
    "FUNNEL_SEED",
    "SELECTION_SEED",
    "Rejects",
    "RobustOptions",
    "robust_physics",
    "solve_robust",
    "successive_rejects",
]

SELECTION_SEED = 7_000_003  # selection worlds are drawn with this seed plus the planner's seed
FUNNEL_SEED = 9_000_011  # and the funnel test's with this one
_RETIRED = 1e9  # a retired node's embedding sits this far away, so no query finds it nearest


@dataclass(frozen=True)
class RobustOptions:
    """Settings of `solve_robust` (see the module docstring); `OptionsError` names a bad one."""

    clearance: float = 0.05  # m
    surface_clearance: float = 0.0  # m, to the robot's own static obstacles (HERB's table)
    tracking_share: float = 1.0  # share of the robot's tracking tolerance a planned step may use
    backoff_share: float = 0.1
    goal_margin: float = 0.3  # share of the goal radius
    worlds: int = 16  # selection worlds; 0 turns selection off
    accept: float = 0.9  # share of the selection worlds a solution must succeed in to be taken at once
    extra_search: float = 4.0  # search on for at most this multiple of the extensions to the first solution
    solutions: int = 4  # rejected solutions to gather before successive rejects chooses among them (0: none)
    budget: int = 64  # world roll-outs successive rejects spends over the gathered solutions, screening included
    goal_push: float = 0.3  # at least this share of the goal object's pushes aim at a point of the inner goal
    funnel: int = 0  # perturbed roll-outs of a goal-reaching edge from its parent node (0: no funnel test)
    funnel_accept: float = 0.75  # share of them that must end with every goal condition holding

    def __post_init__(self) -> None:
        limits = (
            ("clearance", 0.0, 1.0),
            ("surface_clearance", 0.0, 1.0),
            ("tracking_share", 0.05, 1.0),
            ("backoff_share", 0.0, 0.9),
            ("goal_margin", 0.0, 0.9),
            ("accept", 0.0, 1.0),
            ("funnel_accept", 0.0, 1.0),
            ("goal_push", 0.0, 1.0),
        )
        for key, low, high in limits:
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
                raise OptionsError(key, f"must be a number in [{low:g}, {high:g}], got {value!r}")
        for key, least in (("worlds", 0), ("solutions", 0), ("budget", 0), ("funnel", 0)):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise OptionsError(key, f"must be a whole number >= {least}, got {value!r}")
        value = self.extra_search
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < math.inf:
            raise OptionsError("extra_search", f"must be a finite number >= 0, got {value!r}")


def robust_physics(physics: PhysicsOptions, robust: RobustOptions) -> PhysicsOptions:
    """The planning physics with the robust margins."""
    return replace(
        physics,
        clearance=float(robust.clearance),
        surface_clearance=float(robust.surface_clearance),
        tracking_share=float(robust.tracking_share),
        backoff_share=float(robust.backoff_share),
    )


def solve_robust(
    scene: Scene,
    options: PlannerOptions,
    physics: PhysicsOptions | None = None,
    robust: RobustOptions | None = None,
    progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    start: np.ndarray | None = None,
    warm_start: Sequence[Sequence[Action]] = (),
) -> Solution:
    """Plan `scene` robustly (see the module docstring) from `start` (default: the scene's); the path is
    verified and documented as `pipeline.solve` does, with the margins it was planned with (a start closer
    to an obstacle or the bounds than the clearance lowers the clearance to what it allows). `warm_start`:
    edges from `start` the tree starts with, as far as they run valid with those margins."""
    robust = robust or RobustOptions()
    if options.name.startswith("ompl-"):
        raise OptionsError("planner", "robust planning needs the hybrid RRT family, not an OMPL baseline")
    base = physics or physics_for(scene)
    robot = make_robot(scene, base.timestep)
    planning = robust_physics(base, robust)
    with World(scene, robot, planning) as world:
        start = world.start_config() if start is None else np.array(start, float)
    # each margin halved until the held start is valid with it, the clearance first (with no surface margin)
    planning = _usable(
        scene, robot, start, planning.clearance, lambda c: replace(planning, clearance=c, surface_clearance=0.0)
    )
    planning = _usable(scene, robot, start, robust.surface_clearance, lambda c: replace(planning, surface_clearance=c))
    with World(scene, robot, planning) as world:
        result = _search(
            scene,
            robot,
            world,
            start,
            options,
            robust,
            base.physical(),
            progress,
            should_stop,
            warm_start,
        )
    extra = {"robust": asdict(robust)}
    return finish(scene, options, planning, robot, start, result, extra)


def _usable(
    scene: Scene, robot: Robot, start: np.ndarray, margin: float, with_margin: Callable[[float], PhysicsOptions]
) -> PhysicsOptions:
    """`with_margin(m)` for the margin `margin` halved until the robot held still at `start` is valid with it
    (m = 0 if never)."""
    hold = robot.hold_control(start[: robot.dof])[None]
    while margin > 0.001:
        trial = with_margin(margin)
        with World(scene, robot, replace(trial, nthread=1)) as world:
            if world.simulate(start[None], [hold]).ok[0]:
                return trial
        margin /= 2
    return with_margin(0.0)


@dataclass(eq=False)
class _Candidate:
    """A solution found and not accepted: its edges, and how it did in the selection worlds it ran in."""

    edges: list[Edge]
    starts: list[np.ndarray]
    actions: list[list[Action]]
    successes: int = 0
    worlds: int = 0


class _SelectionWorlds:
    """The selection worlds, drawn on demand in ranges (world i of the seed is the same whatever is drawn),
    and each range's `Ensemble`, kept for every solution scored on it."""

    def __init__(self, scene: Scene, robot: Robot, physics: PhysicsOptions, seed: int):
        self.scene, self.robot, self.physics, self.seed = scene, robot, physics, seed
        self.ensembles: dict[tuple[int, int], Ensemble] = {}

    def outcomes(self, candidate: _Candidate, first: int, count: int) -> list[WorldOutcome]:
        """The candidate's outcomes in worlds `first` .. `first + count - 1`, counted into it."""
        if count <= 0:
            return []
        key = (first, count)
        if key not in self.ensembles:
            draws = draw_worlds(self.scene, self.scene.uncertainty, count, self.seed, first)
            self.ensembles[key] = Ensemble(self.scene, self.robot, draws, self.physics)
        out = path_outcomes(self.ensembles[key], candidate.actions, candidate.starts)
        candidate.successes += sum(o.success for o in out)
        candidate.worlds += len(out)
        return out

    def close(self) -> None:
        for ensemble in self.ensembles.values():
            ensemble.close()


@dataclass
class Rejects:
    """What `successive_rejects` did: the arm it chose, each arm's pulls and successes, and the pulls it made
    (those made before it was called not included)."""

    chosen: int
    pulls: list[int]
    successes: list[int]
    spent: int


def successive_rejects(
    pull: Callable[[int, int, int], int],
    arms: int,
    budget: int,
    pulled: Sequence[int] | None = None,
    won: Sequence[int] | None = None,
) -> Rejects:
    """Successive rejects (Audibert and Bubeck 2010) over `arms` arms with `budget` pulls in all: in phase
    k = 1 .. arms - 1 every arm still in is pulled up to n_k times in all, n_k = ceil((budget - arms) /
    (logbar(arms) (arms + 1 - k))) with logbar(K) = 1/2 + sum_{i=2..K} 1/i, then the arm with the lowest
    success rate is dropped (of equal ones, the highest index). `pull(arm, first, count)` pulls arm `arm` on
    its pulls `first` .. `first + count - 1` (for selection: replays a solution in those worlds) and returns
    how many succeeded; `pulled[i]` and `won[i]` count pulls made before (they count in the totals, and no
    pull is made twice). Pulls total at most `budget` when no arm was pulled more than n_1 before."""
    pulls = list(pulled) if pulled is not None else [0] * arms
    successes = list(won) if won is not None else [0] * arms
    alive = list(range(arms))
    logbar = 0.5 + sum(1.0 / i for i in range(2, arms + 1))
    spent = 0
    for k in range(1, arms):
        total = max(0, math.ceil((budget - arms) / (logbar * (arms + 1 - k)) - 1e-9))
        for arm in alive:
            extra = total - pulls[arm]
            if extra > 0:
                successes[arm] += pull(arm, pulls[arm], extra)
                pulls[arm] += extra
                spent += extra
        rates = [(successes[a] / pulls[a] if pulls[a] else 0.0, -a) for a in alive]
        alive.remove(-min(rates)[1])
    return Rejects(alive[0], pulls, successes, spent)


def _search(
    scene: Scene,
    robot: Robot,
    world: World,
    start: np.ndarray,
    options: PlannerOptions,
    robust: RobustOptions,
    true_physics: PhysicsOptions,
    progress: Callable[[Progress], None] | None,
    should_stop: Callable[[], bool] | None,
    warm_start: Sequence[Sequence[Action]] = (),
) -> PlanResult:
    """`planner.plan_with`'s loop, with every solution the search finds judged (`_Judge`) before it is
    taken."""
    rng = np.random.default_rng(options.seed)
    now = options.now
    t_start = now()
    inner = replace(scene, goals=tuple(_shrunk(g, robust.goal_margin) for g in scene.goals))
    aimed = replace(options, goal_push=max(options.goal_push, robust.goal_push))
    search = Search(inner, robot, world, aimed, deadline=t_start + options.time_limit)
    stats = search.stats
    tree = search.new_tree(start, warm_start)
    start = np.asarray(start, float)
    start_gap = search.goal_gap(start)  # a warm start's node in the goal is no solution here
    best_gap = min([start_gap] + [search.goal_gap(tree.configs[i]) for i in range(1, tree.size)])
    judge = _Judge(scene, robot, true_physics, robust, options.seed, start, lambda: now() - t_start)
    samples: list[np.ndarray] = []
    sample_times: list[float] = []
    last_report = -1.0
    try:
        if start_gap == 0.0:  # the start is in the goal: the empty path succeeds wherever the start is possible
            judge.chosen = []
        while judge.searching():
            elapsed = now() - t_start
            if _stops(options, robust, judge, stats.iterations, elapsed, should_stop):
                break
            if progress is not None and elapsed - last_report >= 0.25:
                last_report = elapsed
                progress(Progress(elapsed, stats.iterations, tree.size, best_gap))
            step = extend(search, tree, rng)
            if step.expired:
                break
            samples.append(step.x_rand)
            sample_times.append(now() - t_start)
            for node in step.added:
                best_gap = min(best_gap, search.goal_gap(tree.configs[node]))
            if step.goal_node is not None:
                judge.consider(tree, step.near, step.goal_node, stats.iterations)
        judge.choose()
    finally:
        judge.close()
    stats.plan_time = now() - t_start
    stats.nodes = tree.size
    stats.best_distance = best_gap
    judge.record(stats)
    if progress is not None:
        progress(Progress(stats.plan_time, stats.iterations, tree.size, best_gap))
    return PlanResult(
        judge.chosen is not None,
        start,
        judge.chosen or [],
        stats,
        tree,
        np.array(samples).reshape(-1, search.layout.size),
        np.array(sample_times),
    )


def _stops(
    options: PlannerOptions,
    robust: RobustOptions,
    judge: _Judge,
    iterations: int,
    elapsed: float,
    should_stop: Callable[[], bool] | None,
) -> bool:
    """Whether the search ends before its next extension: the time limit, the extensions allowed after the
    first solution, the iteration limit, or a stop asked for."""
    if elapsed >= options.time_limit:
        return True
    if judge.first_time is not None and iterations >= math.ceil(judge.first_iterations * (1.0 + robust.extra_search)):
        return True
    if options.max_iterations is not None and iterations >= options.max_iterations:
        return True
    return should_stop is not None and should_stop()


class _Judge:
    """What becomes of each solution the search finds: the funnel test (if on), then the screening on the
    selection worlds, which accepts it (`chosen`) or keeps it as a candidate and retires the part of the tree
    that made it fragile; `choose` picks among the candidates when none was accepted. `elapsed()` is the
    time since the search started."""

    def __init__(
        self,
        scene: Scene,
        robot: Robot,
        physics: PhysicsOptions,
        robust: RobustOptions,
        seed: int,
        start: np.ndarray,
        elapsed: Callable[[], float],
    ):
        self.robust, self.start, self.elapsed = robust, start, elapsed
        self.selection = _SelectionWorlds(scene, robot, physics, SELECTION_SEED + seed)
        half = robust.worlds // 2 if robust.worlds >= 4 else robust.worlds
        self.screen = [(0, half), (half, robust.worlds - half)] if robust.worlds else []
        self.funnel = _Funnel(scene, robot, physics, robust, seed) if robust.funnel else None
        # failures an accepted path may have
        self.allowed = robust.worlds - math.ceil(robust.accept * robust.worlds - 1e-9)
        self.chosen: list[Edge] | None = None
        self.chosen_score, self.chosen_worlds = 0, 0
        self.candidates: list[_Candidate] = []
        self.first_time: float | None = None
        self.first_iterations = 0
        self.found = 0
        self.score_time = 0.0

    def searching(self) -> bool:
        """Whether the search goes on: nothing chosen, and fewer candidates than successive rejects waits for."""
        return self.chosen is None and (not self.robust.solutions or len(self.candidates) < self.robust.solutions)

    def consider(self, tree: Tree, parent: int, goal_node: int, iterations: int) -> None:
        """Judge the solution that ends at `goal_node`, reached by an edge from `parent` after `iterations`
        extensions."""
        if self.funnel is not None:
            t0 = self.elapsed()
            funnels = self.funnel.holds(tree.configs[parent], tree.edges[goal_node])
            self.score_time += self.elapsed() - t0
            if not funnels:
                _retire_subtree(tree, goal_node)
                return
        self.found += 1
        if self.first_time is None:
            self.first_time = self.elapsed()
            self.first_iterations = iterations
        path = tree.path_to(goal_node)
        edges = [Edge(tree.edges[i], tree.configs[i].copy()) for i in path[1:]]
        if not self.screen:
            self.chosen = edges
            return
        t0 = self.elapsed()
        candidate = _Candidate(edges, [self.start] + [e.config for e in edges[:-1]], [list(e.actions) for e in edges])
        outcomes: list[WorldOutcome] = []
        for first, count in self.screen:
            outcomes += self.selection.outcomes(candidate, first, count)
            if sum(not o.success for o in outcomes) > self.allowed:
                break  # it cannot be accepted: the rest of the worlds would not change that
        self.score_time += self.elapsed() - t0
        if candidate.worlds - candidate.successes <= self.allowed:
            self.chosen, self.chosen_score, self.chosen_worlds = edges, candidate.successes, candidate.worlds
            return
        self.candidates.append(candidate)
        _retire_subtree(tree, path[1 + _fragile_edge(outcomes, edges)] if len(path) > 1 else goal_node)

    def choose(self) -> None:
        """With nothing accepted, the candidate `_choose` picks (if any)."""
        if self.chosen is not None or not self.candidates:
            return
        t0 = self.elapsed()
        pick = _choose(self.candidates, self.selection, self.robust)
        self.score_time += self.elapsed() - t0
        self.chosen, self.chosen_score, self.chosen_worlds = pick.edges, pick.successes, pick.worlds

    def record(self, stats: PlanStats) -> None:
        """The robust planner's counts, into the plan's stats."""
        stats.robust_solutions = self.found
        stats.robust_first_time = self.first_time
        if self.screen:
            stats.robust_successes = self.chosen_score if self.chosen else None
            stats.robust_worlds = self.chosen_worlds if self.chosen else None
            stats.robust_score_time = self.score_time
        if self.funnel is not None:
            stats.robust_funnel_rejects = self.funnel.rejects

    def close(self) -> None:
        self.selection.close()
        if self.funnel is not None:
            self.funnel.close()


def _choose(candidates: list[_Candidate], selection: _SelectionWorlds, robust: RobustOptions) -> _Candidate:
    """Among rejected solutions: with `solutions` set, the one successive rejects keeps with the budget; else
    the best success rate in the worlds each ran in (of equal ones, the one scored on more worlds, then the
    first found)."""
    if robust.solutions and len(candidates) > 1:

        def pull(arm: int, first: int, count: int) -> int:
            before = candidates[arm].successes
            selection.outcomes(candidates[arm], first, count)
            return candidates[arm].successes - before

        pulled = [c.worlds for c in candidates]
        won = [c.successes for c in candidates]
        # each pull counts its worlds into its candidate, so their totals stay those `successive_rejects` keeps
        result = successive_rejects(pull, len(candidates), robust.budget, pulled, won)
        return candidates[result.chosen]
    order = sorted(
        range(len(candidates)),
        key=lambda i: (-candidates[i].successes / candidates[i].worlds, -candidates[i].worlds, i),
    )
    return candidates[order[0]]


class _Funnel:
    """The funnel test of a goal-reaching edge: replayed open-loop from its parent node in `funnel` perturbed
    worlds (the objects moved from the parent's poses by each world's start offsets, masses, resistance and
    the robot's speed perturbed), it must end with every goal condition of the scene holding in
    `funnel_accept` of them."""

    def __init__(self, scene: Scene, robot: Robot, physics: PhysicsOptions, robust: RobustOptions, seed: int):
        draws = draw_worlds(scene, scene.uncertainty, robust.funnel, FUNNEL_SEED + seed)
        self.ensemble = Ensemble(scene, robot, draws, physics)
        self.offsets = np.stack([d.offsets for d in draws])
        self.goal_test = GoalTest(scene, self.ensemble.layout)
        self.needed = math.ceil(robust.funnel_accept * robust.funnel - 1e-9)
        self.rejects = 0

    def holds(self, parent: np.ndarray, actions: tuple[Action, ...]) -> bool:
        layout, n = self.ensemble.layout, len(self.ensemble)
        configs = np.repeat(np.asarray(parent, float)[None], n, axis=0)
        for k in range(n):
            layout.objects(configs[k])[:] += self.offsets[k]
        out = self.ensemble.run(np.arange(n), configs, list(actions), planned=np.asarray(parent, float))
        ok = int((out.ok & self.goal_test.holds(out.end)).sum()) >= self.needed
        self.rejects += not ok
        return ok

    def close(self) -> None:
        self.ensemble.close()


def _shrunk(goal: Goal, margin: float) -> Goal:
    """`goal` with its region shrunk about its centre by the share `margin` (a disk's radius, a rectangle's
    half sides)."""
    region = goal.region
    if isinstance(region, Disk):
        return replace(goal, region=Disk(region.center, region.radius * (1.0 - margin)))
    (x0, x1), (y0, y1) = region.x, region.y
    dx, dy = margin * (x1 - x0) / 2, margin * (y1 - y0) / 2
    return replace(goal, region=Rectangle((x0 + dx, x1 - dx), (y0 + dy, y1 - dy)))


def _fragile_edge(outcomes: list[WorldOutcome], edges: list[Edge]) -> int:
    """The index of the edge where most worlds had an invalid step, or of the last edge if more worlds failed
    a goal condition (or had an impossible start) than any one edge's steps."""
    first_action = np.cumsum([0] + [len(e.actions) for e in edges])
    invalid = [
        int(np.searchsorted(first_action, int(o.action or 0), side="right")) - 1
        for o in outcomes
        if o.failure == "invalid"
    ]
    others = sum(not o.success and o.failure != "invalid" for o in outcomes)
    if invalid:
        edge, count = Counter(invalid).most_common(1)[0]
        if count >= others:
            return edge
    return len(edges) - 1


def _retire_subtree(tree: Tree, node: int) -> None:
    """Keep `node` and every node below it out of the tree's nearest-neighbour queries."""
    if node <= 0:
        return
    n = tree.size
    below = np.zeros(n, bool)
    below[node] = True
    parents = tree.parents[:n]
    for i in range(node + 1, n):  # a child is always added after its parent
        below[i] = below[parents[i]]
    index = np.flatnonzero(below)
    tree.points[index] = _RETIRED
    tree.sqnorms[index] = (tree.points[index] ** 2).sum(axis=1)
