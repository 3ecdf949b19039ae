"""Robust planning (`rearrange plan --robust`): paths whose open-loop success over the scene's uncertainty is
high.

Two techniques, each optional:

- Margins in the validity check. A robot closer than `clearance` to a static obstacle counts as touching
  it, and a footprint closer than `clearance` to the world bounds as leaving them (`PhysicsOptions.clearance`,
  MuJoCo's contact gap); a candidate truncated at an invalid step also gives up `backoff_share` of the
  steps it took (`PhysicsOptions.backoff_share`), since a robot that runs faster than commanded overshoots
  by a share of the distance it travelled. Paths then keep away from walls instead of grazing them.
- A goal margin. The search's goal test asks the goal object's centre to end `goal_margin` of the goal
  radius inside the goal disk, so small end errors leave it in the goal.
- Selection over an ensemble. Every solution the search finds is replayed open-loop in `worlds` perturbed
  worlds (`rearrange.ensemble`, drawn with a seed of their own, so not the worlds an evaluation uses); a
  solution that succeeds in at least `accept` of them is taken at once, otherwise the search goes on for at
  most `extra_search` times the extensions the first solution took (a count, so the plan is the same from
  the same seed however fast the machine is), and the solution with the best success rate is returned. A solution is scored on half of the worlds first, and on the other half only if it can still be
  accepted. When it is rejected, the part of the tree that made it fragile is retired from the nearest-
  neighbour queries, so the tree grows elsewhere: the subtree of the edge where most worlds had an invalid
  step, or, if most worlds failed a goal condition instead, the goal node.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

import numpy as np

from rearrange.ensemble import Ensemble, draw_worlds
from rearrange.options import OptionsError, PlannerOptions
from rearrange.pipeline import Solution, finish
from rearrange.planner import Edge, PlanResult, Progress, Search, Tree, extend
from rearrange.robots import Robot, make_robot
from rearrange.robustness import WorldOutcome, path_outcomes
from rearrange.scene import Disk, Goal, Rectangle, Scene
from rearrange.world import PhysicsOptions, World, physics_for

__all__ = ["SELECTION_SEED", "RobustOptions", "robust_physics", "solve_robust"]

SELECTION_SEED = 7_000_003  # selection worlds are drawn with this seed plus the planner's seed
_RETIRED = 1e9  # a retired node's embedding sits this far away, so no query finds it nearest


@dataclass(frozen=True)
class RobustOptions:
    """Settings of `solve_robust` (see the module docstring); `OptionsError` names a bad one."""

    clearance: float = 0.05  # m
    backoff_share: float = 0.1
    goal_margin: float = 0.3  # share of the goal radius
    worlds: int = 16  # selection worlds; 0 turns selection off
    accept: float = 0.9  # share of the selection worlds a solution must succeed in to be taken at once
    extra_search: float = 1.0  # search on for at most this multiple of the extensions to the first solution

    def __post_init__(self) -> None:
        limits = (("clearance", 0.0, 1.0), ("backoff_share", 0.0, 0.9), ("goal_margin", 0.0, 0.9), ("accept", 0.0, 1.0))
        for key, low, high in limits:
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
                raise OptionsError(key, f"must be a number in [{low:g}, {high:g}], got {value!r}")
        if isinstance(self.worlds, bool) or not isinstance(self.worlds, int) or self.worlds < 0:
            raise OptionsError("worlds", f"must be a whole number >= 0, got {self.worlds!r}")
        value = self.extra_search
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < math.inf:
            raise OptionsError("extra_search", f"must be a finite number >= 0, got {value!r}")


def robust_physics(physics: PhysicsOptions, robust: RobustOptions) -> PhysicsOptions:
    """The planning physics with the robust margins."""
    return replace(physics, clearance=float(robust.clearance), backoff_share=float(robust.backoff_share))


def solve_robust(
    scene: Scene,
    options: PlannerOptions,
    physics: PhysicsOptions | None = None,
    robust: RobustOptions | None = None,
    progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    start: np.ndarray | None = None,
) -> Solution:
    """Plan `scene` robustly (see the module docstring) from `start` (default: the scene's); the path is
    verified and documented as `pipeline.solve` does, with the margins it was planned with (a start closer
    to an obstacle or the bounds than the clearance lowers the clearance to what it allows)."""
    robust = robust or RobustOptions()
    if options.name.startswith("ompl-"):
        raise OptionsError("planner", "robust planning needs the hybrid RRT family, not an OMPL baseline")
    base = physics or physics_for(scene)
    robot = make_robot(scene, base.timestep)
    planning = robust_physics(base, robust)
    with World(scene, robot, planning) as world:
        start = world.start_config() if start is None else np.array(start, float)
    planning = replace(planning, clearance=_usable_clearance(scene, robot, planning, start))
    with World(scene, robot, planning) as world:
        result = _search(
            scene, robot, world, start, options, robust, replace(base, clearance=0.0), progress, should_stop
        )
    extra = {"robust": asdict(robust)}
    return finish(scene, options, planning, robot, start, result, extra)


def _usable_clearance(scene: Scene, robot: Robot, physics: PhysicsOptions, start: np.ndarray) -> float:
    """The clearance, halved until the robot held still at `start` is valid with it (0 if never)."""
    clearance = physics.clearance
    hold = robot.hold_control(start[: robot.dof])[None]
    while clearance > 0.001:
        with World(scene, robot, replace(physics, clearance=clearance, nthread=1)) as world:
            if world.simulate(start[None], [hold]).ok[0]:
                return clearance
        clearance /= 2
    return 0.0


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
) -> PlanResult:
    """`planner.plan_with`'s loop, with every solution scored on the selection worlds."""
    rng = np.random.default_rng(options.seed)
    now = options.now
    t_start = now()
    inner = replace(scene, goals=tuple(_shrunk(g, robust.goal_margin) for g in scene.goals))
    search = Search(inner, robot, world, options, deadline=t_start + options.time_limit)
    stats = search.stats
    tree = search.new_tree(start)
    best_gap = search.goal_gap(np.asarray(start, float))
    stages: list[Ensemble] = []
    if robust.worlds:
        draws = draw_worlds(scene, scene.uncertainty, robust.worlds, SELECTION_SEED + options.seed)
        half = robust.worlds // 2 if robust.worlds >= 4 else robust.worlds
        stages = [Ensemble(scene, robot, part, true_physics) for part in (draws[:half], draws[half:]) if part]
    allowed = robust.worlds - math.ceil(robust.accept * robust.worlds - 1e-9)  # failures an accepted path may have
    chosen: list[Edge] | None = None
    chosen_rate, chosen_score, chosen_worlds = -1.0, 0, 0
    first_time: float | None = None
    first_iterations = 0
    found = 0
    score_time = 0.0
    samples: list[np.ndarray] = []
    sample_times: list[float] = []
    last_report = -1.0
    try:
        if best_gap == 0.0:  # the start is in the goal: the empty path succeeds wherever the start is possible
            chosen, chosen_rate = [], 1.0
        while chosen is None or (stages and chosen_worlds - chosen_score > allowed):
            elapsed = now() - t_start
            if elapsed >= options.time_limit:
                break
            if first_time is not None and stats.iterations >= math.ceil(first_iterations * (1.0 + robust.extra_search)):
                break
            if options.max_iterations is not None and stats.iterations >= options.max_iterations:
                break
            if should_stop is not None and should_stop():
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
            if step.goal_node is None:
                continue
            found += 1
            if first_time is None:
                first_time = now() - t_start
                first_iterations = stats.iterations
            edges = [Edge(tree.edges[i], tree.configs[i].copy()) for i in tree.path_to(step.goal_node)[1:]]
            if not stages:
                chosen = edges
                break
            t0 = now()
            starts = [np.asarray(start, float)] + [e.config for e in edges[:-1]]
            actions = [list(e.actions) for e in edges]
            outcomes: list[WorldOutcome] = []
            for ensemble in stages:
                outcomes += path_outcomes(ensemble, actions, starts)
                if sum(not o.success for o in outcomes) > allowed:
                    break  # it cannot be accepted: the rest of the worlds would not change that
            score_time += now() - t0
            score = sum(o.success for o in outcomes)
            rate = score / len(outcomes)
            if rate > chosen_rate or (rate == chosen_rate and len(outcomes) > chosen_worlds):
                chosen, chosen_rate, chosen_score, chosen_worlds = edges, rate, score, len(outcomes)
            if len(outcomes) - score > allowed:
                path = tree.path_to(step.goal_node)
                _retire_subtree(tree, path[1 + _fragile_edge(outcomes, edges)] if len(path) > 1 else step.goal_node)
    finally:
        for ensemble in stages:
            ensemble.close()
    stats.plan_time = now() - t_start
    stats.nodes = tree.size
    stats.best_distance = best_gap
    stats.robust_solutions = found
    stats.robust_first_time = first_time
    if stages:
        stats.robust_successes = chosen_score if chosen else None
        stats.robust_worlds = chosen_worlds if chosen else None
        stats.robust_score_time = score_time
    if progress is not None:
        progress(Progress(stats.plan_time, stats.iterations, tree.size, best_gap))
    return PlanResult(
        chosen is not None,
        np.asarray(start, float),
        chosen or [],
        stats,
        tree,
        np.array(samples).reshape(-1, search.layout.size),
        np.array(sample_times),
    )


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
