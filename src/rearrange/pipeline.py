"""Plan a scene end to end: build the world, run the hybrid RRT (or an OMPL baseline, `rearrange.baselines`),
verify the path in a fresh world.

`solve` is the library's front door: a path it reports as solved has been re-simulated from the start
state in a new World and shown to reach the goal with no invalid state. With `shortcut` options it then
shortens the path (`rearrange.shortcut`) within what is left of the time limit; the shortened path is
replayed in a fresh World too.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from rearrange.baselines import plan_baseline
from rearrange.path import Replay, path_document, replay
from rearrange.planner import Edge, PlannerOptions, PlanResult, PlanStats, Progress, plan_with
from rearrange.robots import Action, Robot, make_robot
from rearrange.scene import Scene
from rearrange.shortcut import ShortcutOptions, ShortcutProgress, ShortcutResult
from rearrange.shortcut import shortcut as shorten
from rearrange.world import PhysicsOptions, World, physics_for

__all__ = ["Solution", "finish", "solve"]


@dataclass
class Solution:
    """A planning run: `solved` means found and verified; `document` is the path JSON (the shortened path
    when it was shortcut; `result.edges` stay the planner's)."""

    solved: bool
    document: dict
    result: PlanResult
    replay: Replay | None  # the fresh-world replay of the document's path
    robot: Robot | None = None  # the scene's robot, for drawings
    shortcut: ShortcutResult | None = None  # what the shortcutter did, if it ran

    @property
    def stats(self) -> PlanStats:
        """The run's statistics (the document's `stats` object, typed)."""
        return self.result.stats


def solve(
    scene: Scene,
    options: PlannerOptions,
    physics: PhysicsOptions | None = None,
    progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
    shortcut: ShortcutOptions | None = None,
    shortcut_progress: Callable[[ShortcutProgress], None] | None = None,
    start: np.ndarray | None = None,
    warm_start: Sequence[Sequence[Action]] = (),
) -> Solution:
    """Plan `scene` with `options` from `start` (default: the scene's start configuration), verify a found
    path by replay in a fresh world, shorten a verified path with `shortcut` options (if given, for at most
    its budget and never past `options.time_limit` from the call), and build the path document. One robot
    serves the planning world, the verification, the shortcutter and the document. `warm_start`: edges
    from `start` the tree starts with, as far as they run valid (`planner.plan_with`; the OMPL baselines
    and the sequential planner start without them)."""
    t_start = options.now()
    physics = physics or physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    with World(scene, robot, physics) as world:
        start = world.start_config() if start is None else np.array(start, float)
        if options.name.startswith("ompl-"):
            result = plan_baseline(scene, robot, world, start, options, progress, should_stop)
        elif options.name == "sequential":
            from rearrange.sequential import plan_sequentially

            result = plan_sequentially(scene, robot, world, start, options, progress, should_stop)
        else:
            result = plan_with(scene, robot, world, start, options, progress, should_stop, warm_start)
    return finish(
        scene,
        options,
        physics,
        robot,
        start,
        result,
        shortcut=shortcut,
        shortcut_progress=shortcut_progress,
        deadline=t_start + options.time_limit,
        should_stop=should_stop,
    )


def finish(
    scene: Scene,
    options: PlannerOptions,
    physics: PhysicsOptions,
    robot: Robot,
    start: np.ndarray,
    result: PlanResult,
    planner_extra: dict | None = None,
    *,
    shortcut: ShortcutOptions | None = None,
    shortcut_progress: Callable[[ShortcutProgress], None] | None = None,
    deadline: float | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> Solution:
    """A search's result as a `Solution`: a found path verified by replay from `start` in a fresh world,
    shortened with `shortcut` options if given (never past `deadline`, a value of `options.now()`), the
    path's statistics, and the path document (whose `planner` object gets `planner_extra`'s keys too)."""
    stats = result.stats
    stats.physics_share = stats.physics_time / stats.plan_time if stats.plan_time > 0 else 0.0
    checked = _verify(scene, start, result, physics, robot) if result.solved else None
    solved = checked is not None and checked.reached_goal
    _count_actions(stats, result.edges, physics)
    edges, final, shortened = result.edges, checked, None
    if solved and shortcut is not None and shortcut.time_budget > 0:
        shortened = shorten(
            scene,
            robot,
            start,
            [list(e.actions) for e in result.edges],
            shortcut,
            physics,
            verified=checked,
            deadline=deadline if deadline is not None else options.now() + shortcut.time_budget,
            should_stop=should_stop,
            progress=shortcut_progress,
            clock=options.now,
        )
        edges, final = shortened.edges, shortened.replay
        stats.shortcut_time = shortened.time
        stats.shortcut_cost = shortened.cost
        stats.cost_before = shortened.cost_before
        stats.cost_after = shortened.cost_after
        stats.shortcuts_tried = shortened.tried
        stats.shortcuts_kept = shortened.kept
    planner_doc = options.to_json() | {"physics": asdict(physics)} | (planner_extra or {})
    if shortcut is not None:
        planner_doc["shortcut"] = asdict(shortcut)
    document = path_document(
        scene,
        planner_doc,
        stats.to_json(),
        solved,
        edges if solved else [],
        final if solved else None,
        robot,
    )
    return Solution(solved, document, result, final, robot, shortened)


def _verify(scene: Scene, start: np.ndarray, result: PlanResult, physics: PhysicsOptions, robot: Robot) -> Replay:
    """Replay a found path from `start` in a fresh world; records in the result's stats how long that took,
    how far the replay's edge ends lie from the planned ones, and why it failed if it did."""
    stats = result.stats
    t0 = time.perf_counter()
    checked = replay(scene, start, [list(e.actions) for e in result.edges], physics, robot)
    stats.verify_time = time.perf_counter() - t0
    if checked.valid and checked.edge_ends:
        planned = np.stack([e.config for e in result.edges])
        stats.replay_error = float(np.abs(np.stack(checked.edge_ends) - planned).max())
    if not checked.reached_goal:
        stats.verification = checked.problem
    return checked


def _count_actions(stats: PlanStats, edges: list[Edge], physics: PhysicsOptions) -> None:
    """The path's random and primitive actions, whether it ends in a primitive, and its duration (s)."""
    actions = [a for e in edges for a in e.actions]
    stats.random_actions = sum(not a.is_primitive for a in actions)
    stats.primitive_actions = sum(a.is_primitive for a in actions)
    stats.ends_in_primitive = bool(actions) and actions[-1].is_primitive
    stats.path_duration = (sum(a.steps for a in actions) + len(edges) * physics.settle_steps) * physics.timestep
