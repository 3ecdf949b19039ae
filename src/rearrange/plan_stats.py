"""What a planning run counts and times: `PlanStats`, and the `Progress` snapshots shown while it runs.

The path JSON's `stats` object and the benchmark database's columns use these field names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

__all__ = ["PlanStats", "Progress"]


@dataclass
class Progress:
    """A snapshot for live progress displays: the best node's gap to the goal conditions (m), and how many of
    the `conditions` hold there."""

    elapsed: float
    iterations: int
    nodes: int
    best_distance: float
    conditions_met: int | None = None
    conditions: int | None = None
    arm_probabilities: tuple[float, ...] | None = None  # the adaptive planner's, one per arm (`arm_names`)


@dataclass
class PlanStats:
    """Counters and times of one planning run (the planner fills the search part, `solve` the rest).

    A field that is None did not apply to the run (no path to verify, not an OMPL baseline, ...) and is
    left out of the JSON.
    """

    iterations: int = 0  # extensions (OMPL: propagations)
    candidates: int = 0  # candidates rolled out
    random_candidates: int = 0
    primitive_candidates: int = 0
    discarded_candidates: int = 0  # invalid at once, or unstable while settling
    truncated_candidates: int = 0  # chosen candidates cut at their first invalid step
    physics_steps: int = 0
    physics_time: float = 0.0  # s inside MuJoCo: wall time some roll-out thread was there, or their CPU time
    physics_thread_time: float = 0.0  # s inside MuJoCo, added up over the roll-out threads
    invalid_reasons: dict[str, int] = field(default_factory=dict)  # why candidates stopped early
    failed_extensions: int = 0  # extensions with no valid candidate
    propagate_time: float | None = None  # OMPL baselines: s inside the propagator
    ompl_planner: str | None = None
    ompl_status: str | None = None
    plan_time: float = 0.0  # s to the first solution (or to the end of the search)
    nodes: int = 0
    best_distance: float = math.inf  # the best node's gap to the goal conditions (`GoalTest.gap`, m)
    # with `goal_route` on: whether goal samples followed the goal object's way round the obstacles (only
    # where that way is a detour of at least `route_detour`)
    route_guided: bool | None = None
    physics_share: float | None = None  # physics_time / plan_time
    verify_time: float | None = None  # s of the fresh-world replay of a found path
    replay_error: float | None = None  # largest difference between planned and replayed edge ends
    verification: str | None = None  # why a found path failed its replay
    random_actions: int | None = None  # in the planner's path (before any shortcutting)
    primitive_actions: int | None = None
    ends_in_primitive: bool | None = None
    path_duration: float | None = None  # s to execute the planner's path, settles included
    interrupted: bool | None = None  # stopped by Ctrl-C
    shortcut_time: float | None = None  # s spent shortcutting after the first solution (rearrange.shortcut)
    shortcut_cost: str | None = None  # the cost it lowered: "duration" (s) or "length" (m)
    cost_before: float | None = None  # the planner's path's cost
    cost_after: float | None = None  # the shortened path's cost
    shortcuts_tried: int | None = None  # moves rolled out
    shortcuts_kept: int | None = None  # moves that made the final path
    # The adaptive planner's action mix (`rearrange.policy`): its arms, rows of (extensions so far, s of
    # planning, each arm's probability) over the run, and how many candidates each arm drew.
    arm_names: list[str] | None = None
    arm_probabilities: list[list[float]] | None = None
    arm_candidates: dict[str, int] | None = None
    # robust planning (`rearrange.robust`): solutions found, how many of its selection worlds the chosen one
    # succeeds in (of `robust_worlds`), s spent scoring solutions, s to the first solution, goal-reaching
    # edges the funnel test turned down
    robust_solutions: int | None = None
    robust_successes: int | None = None
    robust_worlds: int | None = None
    robust_score_time: float | None = None
    robust_first_time: float | None = None
    robust_funnel_rejects: int | None = None

    def count_invalid(self, reason: str) -> None:
        """One more candidate stopped early for `reason`."""
        self.invalid_reasons[reason] = self.invalid_reasons.get(reason, 0) + 1

    def count_arms(self, arms: list[str]) -> None:
        """Candidates drawn per arm (the adaptive planner's)."""
        if self.arm_candidates is None:
            self.arm_candidates = {}
        for arm in arms:
            self.arm_candidates[arm] = self.arm_candidates.get(arm, 0) + 1

    def to_json(self) -> dict[str, Any]:
        """The JSON object: every field that applies, with its own name."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None:
                out[f.name] = (
                    dict(value) if isinstance(value, dict) else list(value) if isinstance(value, list) else value
                )
        return out

    @classmethod
    def from_json(cls, doc: dict[str, Any]) -> PlanStats:
        """Stats read back from a path JSON's `stats` object (unknown keys are ignored)."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in doc.items() if k in known})
