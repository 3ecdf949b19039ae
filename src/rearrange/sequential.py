"""The obvious alternative to planning for several goals at once: solve them one at a time with the
single-goal planner, each from where the last one ended, in the order the scene lists them.

`plan_sequentially` has `plan_with`'s signature, so `solve` runs it for the planner named "sequential"
(the hybrid planner's settings otherwise) and verifies the joined path against every condition, like any
other. A later goal's pushes may undo an earlier one; the verification then reports the path unsolved.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from rearrange.planner import PlannerOptions, PlanResult, PlanStats, Progress, Propagator, plan_with
from rearrange.robots import Robot
from rearrange.scene import Scene

__all__ = ["plan_sequentially"]


def plan_sequentially(
    scene: Scene,
    robot: Robot,
    propagator: Propagator,
    start: np.ndarray,
    options: PlannerOptions,
    progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PlanResult:
    """Plan each goal condition alone (object goals, then keep-clear regions) from the end of the previous
    one's path, sharing the time limit and `max_iterations`; solved when every part was."""
    now = options.now
    t_start = now()
    conditions = [replace(scene, goals=(g,), keep_clear=()) for g in scene.goals]
    conditions += [replace(scene, goals=(), keep_clear=(k,)) for k in scene.keep_clear]
    total = PlanStats()
    edges = []
    current = np.asarray(start, float)
    solved = True
    for i, part in enumerate(conditions):
        left = options.time_limit - (now() - t_start)
        iterations = None if options.max_iterations is None else options.max_iterations - total.iterations
        if left <= 0 or (iterations is not None and iterations < 1):
            solved = False
            break
        # each part has its own seed, derived from the run's, so that parts do not repeat one another's draws
        part_options = replace(options, time_limit=left, max_iterations=iterations, seed=options.seed + i)
        result = plan_with(part, robot, propagator, current, part_options, progress, should_stop)
        _add(total, result.stats)
        if not result.solved:
            solved = False
            break
        edges += result.edges
        if result.edges:
            current = result.edges[-1].config
    total.plan_time = now() - t_start
    return PlanResult(solved, np.asarray(start, float), edges if solved else [], total)


def _add(total: PlanStats, part: PlanStats) -> None:
    """Add a part's counters into the run's (the best distance is the last part's)."""
    for name in (
        "iterations",
        "candidates",
        "random_candidates",
        "primitive_candidates",
        "discarded_candidates",
        "truncated_candidates",
        "physics_steps",
        "physics_time",
        "physics_thread_time",
        "failed_extensions",
        "nodes",
    ):
        setattr(total, name, getattr(total, name) + getattr(part, name))
    for reason, count in part.invalid_reasons.items():
        total.invalid_reasons[reason] = total.invalid_reasons.get(reason, 0) + count
    total.best_distance = part.best_distance
