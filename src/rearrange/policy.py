"""Action-choice policies: which kind of action ("arm") each candidate of an extension is.

The arms are a random robot control (`random`), a transit toward x_rand's robot part (`transit`), a push of
the goal's object (`push-target`) and a push of another object (`push-other`), each toward its pose in
x_rand, and a push of the goal's object toward a point of the goal (`push-goal`), which tries the goal from
every node the search extends rather than only from those nearest a goal-biased x_rand. A policy chooses
each candidate's arm; the candidate is then made by `build_candidate`.

- `FixedMix` is the paper's rule and the default: a candidate is random with probability p_rand, else a
  transit with `transit_probability`, else a push of the goal's object with `target_probability`, else of
  a uniformly chosen object (which may be the goal's too); a push of the goal's object chosen by
  `target_probability` is aimed at the goal with probability `goal_push`. With `goal_push` 0 (the default)
  it draws exactly what the planner always drew, in the same order, so plans stay the same bit for bit.
- `DiscountedBandit` (the `adaptive` planner) learns the mix while planning. Each candidate's reward is
  what it achieved: the share of the distance to x_rand it closed, or of the goal's object's gap to the
  goal, whichever is larger (0 when it is discarded); its cost is the physics steps it kept plus a fixed
  overhead. Per arm, discounted sums of rewards, costs and counts (forgetting old extensions) give a reward
  rate (reward per step); the rates, relative to the best, plus a discounted-UCB exploration bonus, set a
  softmax over the arms around the fixed mix's probabilities as a prior, mixed with a floor so no
  applicable arm is ever starved.

The probabilities are fixed within an extension and updated after its roll-outs, so a run depends only on
its seed, not on the roll-out threads.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from rearrange.clearing import goal_intruders
from rearrange.options import PlannerOptions
from rearrange.robots import Action, Robot
from rearrange.scene import Scene
from rearrange.state import StateLayout

__all__ = [
    "ARMS",
    "ActionPolicy",
    "DiscountedBandit",
    "FixedMix",
    "build_candidate",
    "candidate_rewards",
    "choose_primitive",
    "goal_point",
    "make_policy",
]

RANDOM, TRANSIT, PUSH_TARGET, PUSH_OTHER, PUSH_GOAL = "random", "transit", "push-target", "push-other", "push-goal"
ARMS = (RANDOM, TRANSIT, PUSH_TARGET, PUSH_OTHER, PUSH_GOAL)
PUSHES = (PUSH_TARGET, PUSH_OTHER, PUSH_GOAL)

# The bandit's constants: forgetting per extension (an extension's weight halves after ~14 more), the least
# probability of an applicable arm, the softmax's sharpness on relative rates in [0, 1], the weight of the
# exploration bonus, and the per-candidate overhead in physics steps (settle, the chunk past a failure).
DISCOUNT = 0.95
FLOOR = 0.05
SHARPNESS = 2.0
EXPLORATION = 0.3
COST_OVERHEAD_STEPS = 25
GOAL_PUSH_PRIOR = 0.1  # the adaptive planner's starting share of `push-goal` (the fixed mix has none)


class ActionPolicy(Protocol):
    """Chooses each candidate's arm; an adaptive policy learns from the rewards `extend` reports."""

    arms: tuple[str, ...]
    adaptive: bool

    def choose(self, rng: np.random.Generator, targets: tuple[int, ...]) -> tuple[str, int | None]:
        """One candidate's arm and, for a push, the object's index."""
        ...

    def probabilities(self) -> np.ndarray:
        """The current probability of each arm in `arms` (sums to 1)."""
        ...

    def update(self, arms: Sequence[str], rewards: np.ndarray, costs: np.ndarray) -> None:
        """One extension's candidates: their arms, rewards in [0, 1] and costs in physics steps."""
        ...


def choose_primitive(
    rng: np.random.Generator, options: PlannerOptions, n_objects: int, targets: tuple[int, ...]
) -> tuple[str, int | None]:
    """The fixed mix's choice among primitives: a transit, or a push of one of the goal's objects `targets`
    (uniformly, with no draw when there is one) or of a uniformly chosen object (the same draws, in the same
    order, as the planner has always made for one goal)."""
    if rng.random() < options.transit_probability or n_objects == 0:
        return TRANSIT, None
    if n_objects == 1 or rng.random() < options.target_probability:
        target = targets[0] if len(targets) == 1 else targets[int(rng.integers(len(targets)))]
        if options.goal_push > 0 and rng.random() < options.goal_push:
            return PUSH_GOAL, target
        return PUSH_TARGET, target
    i = int(rng.integers(n_objects))
    return (PUSH_TARGET if i in targets else PUSH_OTHER), i


class FixedMix:
    """The paper's rule: random with probability p_rand, else a primitive by `choose_primitive`."""

    adaptive = False
    arms: tuple[str, ...] = ARMS

    def __init__(self, options: PlannerOptions, n_objects: int):
        self.options, self.n_objects = options, n_objects

    def choose(self, rng: np.random.Generator, targets: tuple[int, ...]) -> tuple[str, int | None]:
        if rng.random() < self.options.p_rand:
            return RANDOM, None
        return choose_primitive(rng, self.options, self.n_objects, targets)

    def probabilities(self) -> np.ndarray:
        return fixed_probabilities(self.options, self.n_objects)

    def update(self, arms: Sequence[str], rewards: np.ndarray, costs: np.ndarray) -> None:
        """Nothing: the mix is fixed."""


def fixed_probabilities(options: PlannerOptions, n_objects: int) -> np.ndarray:
    """The fixed mix's probability of each arm of `ARMS` (a uniform push that picks the goal's object
    counts as `push-target`)."""
    p, t, g = options.p_rand, options.transit_probability, options.goal_push
    if n_objects == 0:
        return np.array([p, 1.0 - p, 0.0, 0.0, 0.0])
    push = (1.0 - p) * (1.0 - t)
    aimed = 1.0 if n_objects == 1 else options.target_probability  # the goal's object, by the first choice
    uniform = (1.0 - aimed) / n_objects  # the goal's object, by the uniform choice
    return np.array(
        [p, (1.0 - p) * t, push * (aimed * (1 - g) + uniform), push * (1.0 - aimed - uniform), push * aimed * g]
    )


class DiscountedBandit:
    """The mix learned while planning (see the module doc): discounted reward rates per arm, a UCB bonus,
    a softmax around the `prior` probabilities, and a floor. Arms with prior 0 (a push when there are no
    objects, a push of another object when there is only one) are never chosen."""

    adaptive = True
    arms: tuple[str, ...] = ARMS

    def __init__(
        self,
        prior: Sequence[float] | np.ndarray,
        n_objects: int,
        *,
        discount: float = DISCOUNT,
        floor: float = FLOOR,
        sharpness: float = SHARPNESS,
        exploration: float = EXPLORATION,
    ):
        weights = np.asarray(prior, float)
        if weights.shape != (len(ARMS),) or np.any(weights < 0) or weights.sum() <= 0:
            raise ValueError(f"prior must be {len(ARMS)} non-negative weights, got {weights.tolist()}")
        self.live: np.ndarray = weights > 0
        if floor * self.live.sum() >= 1.0:
            raise ValueError(f"floor {floor!r} leaves nothing to learn with {int(self.live.sum())} arms")
        self.prior = weights / weights.sum()
        self.n_objects = n_objects
        self.discount, self.floor, self.sharpness, self.exploration = discount, floor, sharpness, exploration
        self.counts = np.zeros(len(ARMS))  # discounted
        self.rewards = np.zeros(len(ARMS))
        self.costs = np.zeros(len(ARMS))
        self._index = {a: i for i, a in enumerate(ARMS)}
        self._p = self._compute()

    def choose(self, rng: np.random.Generator, targets: tuple[int, ...]) -> tuple[str, int | None]:
        arm = ARMS[min(int(np.searchsorted(np.cumsum(self._p), rng.random(), side="right")), len(ARMS) - 1)]
        if not self.live[self._index[arm]]:  # only by rounding at the top of the cumulative sum
            arm = ARMS[int(np.flatnonzero(self.live)[-1])]
        if arm in (PUSH_TARGET, PUSH_GOAL):
            return arm, targets[0] if len(targets) == 1 else targets[int(rng.integers(len(targets)))]
        if arm == PUSH_OTHER:  # uniform over the objects other than the goal's (any, if every one is a goal's)
            others = [i for i in range(self.n_objects) if i not in targets] or list(range(self.n_objects))
            return arm, others[int(rng.integers(len(others)))]
        return arm, None

    def probabilities(self) -> np.ndarray:
        return self._p.copy()

    def update(self, arms: Sequence[str], rewards: np.ndarray, costs: np.ndarray) -> None:
        self.counts *= self.discount
        self.rewards *= self.discount
        self.costs *= self.discount
        for arm, r, c in zip(arms, rewards, costs):
            i = self._index[arm]
            self.counts[i] += 1.0
            self.rewards[i] += float(r)
            self.costs[i] += float(c)
        self._p = self._compute()

    def _compute(self) -> np.ndarray:
        live = self.live
        seen = live & (self.counts > 0)
        score = np.zeros(len(ARMS))
        if seen.any():
            rate = np.where(seen, self.rewards / np.maximum(self.costs, 1e-12), 0.0)
            best = rate.max()
            score = np.where(seen, rate / best if best > 0 else 0.0, 1.0)  # unseen arms: optimistic
            total = self.counts[live].sum()
            bonus = self.exploration * np.sqrt(np.log(max(total, math.e)) / np.maximum(self.counts, 1e-12))
            score = score + np.where(seen, np.minimum(bonus, 1.0), 0.0)
        logits = np.where(live, np.log(np.where(live, self.prior, 1.0)) + self.sharpness * score, -np.inf)
        logits -= logits[live].max()
        soft = np.where(live, np.exp(logits), 0.0)
        soft /= soft.sum()
        p = np.where(live, self.floor + (1.0 - self.floor * live.sum()) * soft, 0.0)
        return p / p.sum()


def make_policy(options: PlannerOptions, n_objects: int) -> FixedMix | DiscountedBandit:
    """The `adaptive` planner's bandit (its prior the fixed mix of `options`), else the fixed mix."""
    if options.name != "adaptive":
        return FixedMix(options, n_objects)
    prior = fixed_probabilities(options, n_objects)
    prior[ARMS.index(PUSH_GOAL)] = GOAL_PUSH_PRIOR
    # every applicable arm is live, whatever the prior mix says of it
    live = np.array([True, True, n_objects > 0, n_objects > 1, n_objects > 0])
    prior = np.where(live, np.maximum(prior, 0.05), 0.0)
    return DiscountedBandit(prior, n_objects)


def build_candidate(
    arm: str,
    obj: int | None,
    rng: np.random.Generator,
    robot: Robot,
    scene: Scene,
    x_near: np.ndarray,
    x_rand: np.ndarray,
    options: PlannerOptions,
) -> list[Action]:
    """The actions of one candidate of `arm` from x_near toward x_rand (noisy primitives, or one random
    control); `obj` is the pushed object's index. With `clear_goal`, that share of pushes of other objects
    push an object in the way of an unmet goal out of its region (`rearrange.clearing`), when there is one."""
    layout = StateLayout(robot.dof, len(scene.objects))
    if arm == RANDOM:
        return robot.random_actions(rng, 1)
    if arm == TRANSIT:
        return robot.transit(rng, layout.robot(x_near), layout.robot(x_rand), options.noise)
    if arm == PUSH_OTHER and options.clear_goal > 0 and rng.random() < options.clear_goal:
        intruders = goal_intruders(scene, layout, x_near)
        if intruders:
            intruder, out = intruders[int(rng.integers(len(intruders)))] if len(intruders) > 1 else intruders[0]
            pose = layout.object_pose(x_near, intruder)
            return robot.push(rng, layout.robot(x_near), intruder, pose, out, options.noise)
    if arm in PUSHES and obj is not None:
        pose = layout.object_pose(x_near, obj)
        aim = goal_point(rng, scene, obj) if arm == PUSH_GOAL else layout.object_xy(x_rand, obj)
        if aim is None:  # an object with no goal of its own: toward its pose in x_rand
            aim = layout.object_xy(x_rand, obj)
        turn = turning(rng, scene, obj, pose, options.turn_push)
        return robot.push(rng, layout.robot(x_near), obj, pose, aim, options.noise, turn=turn)
    raise ValueError(f"unknown arm {arm!r} (object {obj!r})")


def turning(rng: np.random.Generator, scene: Scene, obj: int, pose: np.ndarray, share: float) -> float:
    """The sideways `turn` of a push of object `obj` at `pose` (see `robots.push_geometry`): with probability
    `share`, when the object's goal has a heading that does not hold, a turn of U[0.2, 0.8] toward that
    heading (the short way round); else 0. Draws nothing when there is no such heading or `share` is 0."""
    if share <= 0.0:
        return 0.0
    name = scene.objects[obj].name
    goal = next((g for g in scene.goals if g.object == name and g.yaw is not None), None)
    if goal is None or goal.yaw is None or goal.yaw_tolerance is None:
        return 0.0
    error = math.remainder(goal.yaw - float(pose[2]), 2 * math.pi)
    if abs(error) <= goal.yaw_tolerance or rng.random() >= share:
        return 0.0
    return math.copysign(rng.uniform(0.2, 0.8), error)


def goal_point(rng: np.random.Generator, scene: Scene, obj: int) -> np.ndarray | None:
    """A point uniform in the goal region of object `obj` (where `push-goal` aims it), None if it has none."""
    name = scene.objects[obj].name
    goal = next((g for g in scene.goals if g.object == name), None)
    return None if goal is None else np.array(goal.region.sample(rng), float)


def candidate_rewards(
    embed: Callable[[np.ndarray], np.ndarray],
    goal_gap: Callable[[np.ndarray], float],
    x_near: np.ndarray,
    x_rand: np.ndarray,
    rollouts: Any,
) -> tuple[np.ndarray, np.ndarray]:
    """Each candidate's reward in [0, 1] and cost in physics steps: the larger of the shares of the distance
    from x_near to x_rand, and of the goal's object's gap to the goal, that its settled end closed (0 if
    discarded); cost = the steps it kept + `COST_OVERHEAD_STEPS`."""
    ok = np.asarray(rollouts.ok, bool)
    costs = np.asarray(rollouts.valid_steps, float) + COST_OVERHEAD_STEPS
    rewards = np.zeros(len(ok))
    if not ok.any():
        return rewards, costs
    ends = np.asarray(rollouts.end)[ok]
    target = embed(x_rand[None])
    d0 = float(np.linalg.norm(embed(x_near[None]) - target))
    d1 = np.linalg.norm(embed(ends) - target, axis=1)
    toward = np.clip((d0 - d1) / d0, 0.0, 1.0) if d0 > 0 else np.zeros(len(ends))
    g0 = goal_gap(x_near)
    if g0 > 0:
        gaps = np.array([goal_gap(e) for e in ends])
        toward = np.maximum(toward, np.clip((g0 - gaps) / g0, 0.0, 1.0))
    rewards[ok] = toward
    return rewards, costs
