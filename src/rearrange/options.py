"""The planner's options: one validated dataclass, the paper's named planners and the option presets.

`planner_options(name, preset=..., **overrides)` is the one way in, used by the library, `rearrange plan`
and the benchmark's planner specs, so a bad value raises the same `OptionsError` everywhere.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from rearrange.robots import PrimitiveNoise

__all__ = [
    "CLOCKS",
    "GOAL_TESTS",
    "KEEP",
    "PLANNERS",
    "PRESETS",
    "MetricWeights",
    "OptionsError",
    "PlannerOptions",
    "planner_options",
]

GOAL_TESTS = ("all", "chosen", "end")
KEEP = ("valid", "nearest")
# What the time limit and every reported time are measured in. "wall": seconds on the wall clock, as the
# user waits; "cpu": seconds of the planning process's CPU time (all its threads), which other work on a
# shared machine does not inflate, so runs on a loaded machine stop where an idle machine's would.
CLOCKS = {"wall": time.perf_counter, "cpu": time.process_time}

# The paper's three planners differ only in p_rand. The "ompl-" names are peer baselines, OMPL's control
# planners on the same physics (rearrange.baselines): random controls only, one per iteration (p_rand 1, k 1).
# "sequential" is the hybrid planner run for one goal condition at a time (rearrange.sequential).
# "adaptive" learns the action mix while planning (`rearrange.policy`); its p_rand is only the starting mix.
PLANNERS = {
    "hybrid": 0.5,
    "object-centric": 0.0,
    "robot-centric": 1.0,
    "sequential": 0.5,
    "adaptive": 0.5,
    "ompl-rrt": 1.0,
    "ompl-kpiece": 1.0,
    "ompl-est": 1.0,
}

# Named sets of option values. "paper" is the paper's Algorithm 3 as written: the goal test only at the end
# of the candidate that joins the tree (ContainsGoal on the tree's nodes), only the candidate nearest x_rand
# joins it, and x_rand is uniform (no goal bias).
PRESETS: dict[str, dict[str, Any]] = {
    "default": {},
    "paper": {"goal_test": "end", "keep": "nearest", "goal_bias": 0.0, "turn_push": 0.0, "goal_route": 0.0},
}


class OptionsError(ValueError):
    """A planner option out of its range; `field` names the option, `str(err)` is one line."""

    def __init__(self, field_name: str, problem: str, bare: bool = False):
        self.field = field_name
        super().__init__(problem if bare else f"{field_name} {problem}")


@dataclass(frozen=True)
class MetricWeights:
    """Weights of the state distance used by Nearest and by the choice among candidates.

    The distance is Euclidean in an embedding where a position coordinate counts `weight * metres` and a
    heading counts `weight * (cos, sin)`, i.e. the chord 2 sin(|Δ|/2) of the wrapped angle difference.
    Defaults favour the objects the goal conditions name (`target`), since reaching the goal is about them;
    headings count little because the car can turn on the way and a box's yaw does not matter for a goal
    without a heading (the heading of an object whose goal has one weighs `target`).
    """

    robot: float = 0.25  # per metre of robot position (per radian of joint angle for an arm)
    robot_heading: float = 0.1
    objects: float = 0.5  # per metre of a non-target object's position
    object_heading: float = 0.05
    target: float = 1.0  # per metre of the position of an object a goal condition names (and per unit of
    # the heading chord of an object whose goal has a heading)


_PROBABILITIES = (
    "p_rand",
    "goal_bias",
    "transit_probability",
    "target_probability",
    "goal_push",
    "turn_push",
    "clear_goal",
    "goal_route",
)


@dataclass(frozen=True)
class PlannerOptions:
    """All planner parameters, checked when made (`OptionsError`); `planner_options(name)` gives the paper's
    named settings."""

    name: str = "hybrid"
    p_rand: float = 0.5  # probability that a candidate is one random control rather than a primitive
    k: int = 10  # candidates per extension
    # probability that x_rand puts the goal's object in the goal region (goal bias sampling)
    goal_bias: float = 0.3
    # share of those goal samples that put the goal's object ahead along its way round the static obstacles,
    # from the node that has come farthest along it, instead of in the goal region (`rearrange.routes`; scenes
    # with one object goal only), where that way costs at least `route_detour` times the straight distance
    # (`routes.detour`; elsewhere, and with 0, no draw is made for it)
    goal_route: float = 1.0
    route_detour: float = 2.0
    time_limit: float = 60.0  # s of planning
    seed: int = 0
    max_iterations: int | None = None  # extensions (0: only the start is tested); None: only the time limit
    transit_probability: float = 0.2  # share of primitive candidates that are a transit (the rest push)
    target_probability: float = 0.7  # share of pushes aimed at the goal's object
    # share of those pushes of the goal's object aimed at a point of the goal instead of its pose in x_rand,
    # so the goal is tried from every node the search extends (0: the paper's rule, no draw is made for it)
    goal_push: float = 0.0
    # share of pushes of an object whose goal heading does not hold that turn it toward that heading: the
    # line of the push moved sideways off the object's centre (`robots.push_geometry`). No draw is made for
    # an object without a heading goal, or whose heading holds, so such scenes plan as with 0.
    turn_push: float = 0.5
    # share of pushes of an object no goal names that, when some object is in the way of a goal condition
    # that does not hold, push such an object out of that goal's region instead (`rearrange.clearing`);
    # 0: the paper's rule, and no draw is made for it
    clear_goal: float = 0.0
    # Where the goal test runs. "all": along every candidate of an extension, and one that reaches the goal
    # is taken instead of the nearest; "chosen": only along the candidate chosen as nearest to x_rand;
    # "end": only at the end of the chosen candidate, as the paper's Algorithm 3 tests the tree's nodes.
    goal_test: str = "all"
    # Which candidates join the tree. "valid": every valid candidate's end, as a child of x_near, since all
    # were simulated anyway; "nearest": only the candidate ending nearest x_rand (the paper's Algorithm 3).
    keep: str = "valid"
    weights: MetricWeights = field(default_factory=MetricWeights)
    noise: PrimitiveNoise = field(default_factory=PrimitiveNoise)
    preset: str = "default"  # the `PRESETS` entry the options started from
    clock: str = "wall"  # what `time_limit` and the reported times measure: a `CLOCKS` name

    def __post_init__(self) -> None:
        if self.name not in PLANNERS:
            raise OptionsError("name", f"must be one of {', '.join(PLANNERS)}, got {self.name!r}")
        for key in _PROBABILITIES:
            value = getattr(self, key)
            if not _real(value) or not 0.0 <= value <= 1.0:
                raise OptionsError(key, f"must be a number in [0, 1], got {value!r}")
        if not _real(self.route_detour) or math.isnan(self.route_detour) or self.route_detour < 0:
            raise OptionsError("route_detour", f"must be a number >= 0, got {self.route_detour!r}")
        if not _whole(self.k) or self.k < 1:
            raise OptionsError("k", f"must be a whole number >= 1, got {self.k!r}")
        if not _real(self.time_limit) or math.isnan(self.time_limit) or self.time_limit < 0:
            raise OptionsError("time_limit", f"must be a number of seconds >= 0, got {self.time_limit!r}")
        if not _whole(self.seed) or self.seed < 0:
            raise OptionsError("seed", f"must be a whole number >= 0, got {self.seed!r}")
        if self.max_iterations is not None and (not _whole(self.max_iterations) or self.max_iterations < 0):
            raise OptionsError("max_iterations", f"must be a whole number >= 0, got {self.max_iterations!r}")
        for key, choices in (
            ("goal_test", GOAL_TESTS),
            ("keep", KEEP),
            ("preset", tuple(PRESETS)),
            ("clock", tuple(CLOCKS)),
        ):
            if getattr(self, key) not in choices:
                raise OptionsError(key, f"must be one of {', '.join(choices)}, got {getattr(self, key)!r}")

    def to_json(self) -> dict:
        return asdict(self)

    @property
    def now(self) -> Callable[[], float]:
        """The clock the time limit is measured on (`clock`): seconds, from an arbitrary origin."""
        return CLOCKS[self.clock]


def _real(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _whole(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


_FIELDS = {f.name for f in fields(PlannerOptions)}


def planner_options(name: str = "hybrid", preset: str = "default", **overrides: Any) -> PlannerOptions:
    """Options of a named planner (hybrid, object-centric, robot-centric, or an ompl- baseline), starting
    from the `PRESETS` entry `preset`, with any field overridden. Raises `OptionsError`."""
    if name not in PLANNERS:
        raise OptionsError("planner", f"unknown planner {name!r} (known: {', '.join(PLANNERS)})", bare=True)
    if preset not in PRESETS:
        raise OptionsError("preset", f"unknown preset {preset!r} (known: {', '.join(PRESETS)})", bare=True)
    for key in overrides:
        if key not in _FIELDS or key in ("name", "preset"):
            raise OptionsError(key, "is not a planner option")
    values = {**PRESETS[preset], **overrides}
    k = 1 if name.startswith("ompl-") else PlannerOptions.k
    return replace(PlannerOptions(name=name, p_rand=PLANNERS[name], k=k, preset=preset), **values)
