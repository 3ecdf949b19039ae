"""The hybrid kinodynamic RRT of King, Cognetti and Srinivasa (ICRA 2016), their Algorithm 3.

Every extension samples x_rand, finds the nearest tree node x_near, and draws k candidate action
sequences: with probability p_rand one random robot control, otherwise a noisy object-centric primitive
(a transit toward x_rand's robot pose, or a push of one object toward its pose in x_rand). All k are rolled
out in one batch by the propagator (truncated at their first invalid state), and the one ending nearest to
x_rand joins the tree. p_rand = 0 is the "object-centric" planner, 1 the "robot-centric" one. By default
the other valid candidates join the tree too (`PlannerOptions.keep`); `keep="nearest"` is the paper's rule.

The planner knows a propagator (`simulate(starts, controls)`) and a robot (actions, controls, sampling);
it never touches the physics engine itself.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Protocol

import numpy as np

from rearrange.robots import Action, PrimitiveNoise, Robot
from rearrange.scene import Scene

__all__ = [
    "GOAL_TESTS",
    "KEEP",
    "PLANNERS",
    "PRESETS",
    "Edge",
    "MetricWeights",
    "PlanResult",
    "PlannerOptions",
    "Progress",
    "Tree",
    "closest_candidate",
    "draw_candidates",
    "plan_with",
    "planner_options",
    "primitive_candidate",
    "sample_configuration",
]

GOAL_TESTS = ("all", "chosen", "end")
KEEP = ("valid", "nearest")

# Named sets of option values. "paper" is the paper's Algorithm 3 as written: the goal test only at the end
# of the candidate that joins the tree (ContainsGoal on the tree's nodes), only the candidate nearest x_rand
# joins it, and x_rand is uniform (no goal bias).
PRESETS: dict[str, dict[str, object]] = {
    "default": {},
    "paper": {"goal_test": "end", "keep": "nearest", "goal_bias": 0.0},
}

# The paper's three planners differ only in p_rand. The "ompl-" names are peer baselines, OMPL's control
# planners on the same physics (rearrange.baselines): random controls only, one per iteration (p_rand 1, k 1).
PLANNERS = {"hybrid": 0.5, "object-centric": 0.0, "robot-centric": 1.0, "ompl-rrt": 1.0, "ompl-kpiece": 1.0}


@dataclass(frozen=True)
class MetricWeights:
    """Weights of the state distance used by Nearest and by the choice among candidates.

    The distance is Euclidean in an embedding where a position coordinate counts `weight * metres` and a
    heading counts `weight * (cos, sin)`, i.e. the chord 2 sin(|Δ|/2) of the wrapped angle difference.
    Defaults favour the goal's object (`target`), since reaching the goal is about that object; headings
    count little because the car can turn on the way and a box's yaw does not matter for the goal.
    """

    robot: float = 0.25  # per metre of robot position (per radian of joint angle for an arm)
    robot_heading: float = 0.1
    objects: float = 0.5  # per metre of a non-target object's position
    object_heading: float = 0.05
    target: float = 1.0  # per metre of the goal object's position


@dataclass(frozen=True)
class PlannerOptions:
    """All planner parameters; `planner_options(name)` gives the paper's named settings."""

    name: str = "hybrid"
    p_rand: float = 0.5
    k: int = 10
    # 0.3, not 0.1: with every valid candidate kept, goal samples cut the mean physics steps to a solution
    # on all six KRex scenes (e.g. krex-easy-3 150k -> 96k, krex-difficult-2 1.44M -> 1.02M) and on HERB's
    # easy ones; HERB's difficult scenes solved 19/40 against 18/40 in 30 s (BENCHMARKS.md, "Goal bias").
    goal_bias: float = 0.3
    time_limit: float = 60.0
    seed: int = 0
    max_iterations: int | None = None
    transit_probability: float = 0.2  # share of primitive candidates that are a transit (the rest push)
    target_probability: float = 0.7  # share of pushes aimed at the goal's object
    # "all": the goal test runs along every candidate of an extension, and one that reaches the goal is
    # taken instead of the nearest (0.61x the physics steps to a solution over 20 KRex runs, BENCHMARKS.md);
    # "chosen": only along the candidate chosen as nearest to x_rand; "end": only at the end of the chosen
    # candidate, as the paper's Algorithm 3 tests the tree's nodes.
    goal_test: str = "all"
    # "valid": every valid candidate's end joins the tree as a child of x_near, since all were simulated
    # anyway (the mean time to solve fell on five of the six KRex scenes, krex-easy-3 excepted, and 89/90
    # difficult runs solved against 57/60, BENCHMARKS.md); "nearest": only the candidate ending nearest
    # x_rand (the paper's Algorithm 3).
    keep: str = "valid"
    weights: MetricWeights = field(default_factory=MetricWeights)
    noise: PrimitiveNoise = field(default_factory=PrimitiveNoise)
    preset: str = "default"  # the `PRESETS` entry the options started from

    def to_json(self) -> dict:
        return asdict(self)


def planner_options(name: str = "hybrid", preset: str = "default", **overrides) -> PlannerOptions:
    """Options of a named planner (hybrid, object-centric, robot-centric, or an ompl- baseline), starting
    from the `PRESETS` entry `preset`, with any field overridden."""
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r} (known: {', '.join(PLANNERS)})")
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r} (known: {', '.join(PRESETS)})")
    overrides = {**PRESETS[preset], **overrides}
    for key, choices in (("goal_test", GOAL_TESTS), ("keep", KEEP)):
        if overrides.get(key, choices[0]) not in choices:
            raise ValueError(f"{key} must be one of {', '.join(choices)}")
    k = 1 if name.startswith("ompl-") else PlannerOptions.k
    return replace(PlannerOptions(name=name, p_rand=PLANNERS[name], k=k, preset=preset), **overrides)


class Propagator(Protocol):
    """Rolls out candidates: see `rearrange.world.World.simulate` (each candidate's controls an array, or
    lazy controls with `steps` and `segment(begin, end)`). `reason_names[code]` names why a candidate
    stopped early."""

    reason_names: tuple[str, ...]

    def simulate(self, starts: np.ndarray, controls: list, deadline: float | None = None): ...


@dataclass(frozen=True)
class Edge:
    """The actions that lead from a node's parent to the node, and the node's configuration."""

    actions: tuple[Action, ...]
    config: np.ndarray


@dataclass
class Progress:
    """A snapshot for live progress displays."""

    elapsed: float
    iterations: int
    nodes: int
    best_distance: float


@dataclass
class PlanResult:
    """What the search found: `edges` from the start to the goal node (empty unless solved)."""

    solved: bool
    start: np.ndarray
    edges: list[Edge]
    stats: dict
    tree: Tree | None = None  # the search tree (`rearrange.tree_file` saves it); None from the OMPL baselines


class Tree:
    """RRT nodes in growing numpy arrays, with an exact nearest-neighbour query.

    Up to `KD_TREE_AFTER` nodes the query is one vectorised pass over all nodes; beyond, the nodes up to
    the last rebuild sit in a scipy cKDTree (rebuilt whenever a tenth more nodes have come) and only the
    newer ones are scanned, which keeps a query near 0.1 ms at 100,000 nodes (BENCHMARKS.md).
    """

    KD_TREE_AFTER = 10_000
    REBUILD_GROWTH = 0.1

    def __init__(self, embed: Callable[[np.ndarray], np.ndarray], dim: int, capacity: int = 1024):
        self._embed = embed
        self._kd = None  # scipy.spatial.cKDTree over the first nodes, once there are many
        self._indexed = 0
        self.configs = np.empty((capacity, dim))
        self.points = np.empty((capacity, embed(np.zeros((1, dim))).shape[1]))
        self.sqnorms = np.empty(capacity)
        self.parents = np.empty(capacity, dtype=np.int64)
        self.edges: list[tuple[Action, ...]] = []
        self.size = 0
        # For `rearrange.tree_file`: per extension its x_rand and the planning time it began at; per node the
        # extension it came from (-1: the root, added before any sample).
        self.samples: list[np.ndarray] = []
        self.sample_times: list[float] = []
        self.node_extension: list[int] = []

    def add(self, config: np.ndarray, parent: int, actions: tuple[Action, ...]) -> int:
        """Append a node; returns its index."""
        if self.size == len(self.configs):
            self._grow()
        i = self.size
        self.configs[i] = config
        self.points[i] = self._embed(config[None])[0]
        self.sqnorms[i] = self.points[i] @ self.points[i]
        self.parents[i] = parent
        self.edges.append(actions)
        self.node_extension.append(len(self.samples) - 1)
        self.size += 1
        return i

    def nearest(self, config: np.ndarray) -> int:
        """Index of the node nearest to `config` under the embedding's Euclidean distance."""
        q = self._embed(config[None])[0]
        n = self.size
        if n <= self.KD_TREE_AFTER:
            return int(np.argmin(self.sqnorms[:n] - 2.0 * (self.points[:n] @ q)))
        if n - self._indexed > self.REBUILD_GROWTH * self._indexed:
            from scipy.spatial import cKDTree  # imported on first use: it costs ~0.5 s at start-up

            self._kd = cKDTree(self.points[:n])
            self._indexed = n
        distance, best = self._kd.query(q)
        if self._indexed < n:
            tail = self.points[self._indexed : n] - q
            d2 = np.einsum("ij,ij->i", tail, tail)
            j = int(np.argmin(d2))
            if d2[j] < distance * distance:
                best = self._indexed + j
        return int(best)

    def path_to(self, node: int) -> list[int]:
        """Node indices from the root to `node`."""
        chain = []
        while node >= 0:
            chain.append(node)
            node = int(self.parents[node])
        return chain[::-1]

    def _grow(self) -> None:
        for name in ("configs", "points", "sqnorms", "parents"):
            old = getattr(self, name)
            new = np.empty((2 * len(old),) + old.shape[1:], dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)


def make_embedding(robot: Robot, n_objects: int, target: int, weights: MetricWeights):
    """The metric embedding for `MetricWeights` (see there) as a function of configuration arrays."""
    dof = robot.dof
    linear_dims = [d for d in range(dof) if d not in robot.angle_dims]
    angle_dims = list(robot.angle_dims)
    object_scale = np.full(n_objects, weights.objects)
    if n_objects:
        object_scale[target] = weights.target

    def embed(configs: np.ndarray) -> np.ndarray:
        robot_q = configs[:, :dof]
        objects = configs[:, dof:].reshape(len(configs), n_objects, 3)
        parts = [weights.robot * robot_q[:, linear_dims]]
        if angle_dims:
            parts += [
                weights.robot_heading * np.cos(robot_q[:, angle_dims]),
                weights.robot_heading * np.sin(robot_q[:, angle_dims]),
            ]
        parts += [
            (objects[:, :, :2] * object_scale[None, :, None]).reshape(len(configs), -1),
            weights.object_heading * np.cos(objects[:, :, 2]),
            weights.object_heading * np.sin(objects[:, :, 2]),
        ]
        return np.concatenate(parts, axis=1)

    return embed


def truncate(actions: list[Action], steps: int) -> tuple[Action, ...]:
    """The prefix of an action sequence that covers its first `steps` physics steps."""
    kept = []
    for action in actions:
        if steps <= 0:
            break
        kept.append(action if action.steps <= steps else action.truncated(steps))
        steps -= action.steps
    return tuple(kept)


def plan_with(
    scene: Scene,
    robot: Robot,
    propagator: Propagator,
    start: np.ndarray,
    options: PlannerOptions,
    progress: Callable[[Progress], None] | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> PlanResult:
    """Grow the hybrid RRT from `start` until a node's goal object lies in the goal region, the time limit,
    `max_iterations`, or `should_stop()` (checked between extensions)."""
    rng = np.random.default_rng(options.seed)
    dof, n_objects, target = robot.dof, len(scene.objects), scene.target_index
    goal_center = np.array(scene.goal.center, float)
    goal_radius = scene.goal.radius
    target_cols = slice(dof + 3 * target, dof + 3 * target + 2)
    embed = make_embedding(robot, n_objects, target, options.weights)
    tree = Tree(embed, len(start))
    tree.add(np.asarray(start, float), -1, ())

    stats = {
        "iterations": 0,
        "candidates": 0,
        "random_candidates": 0,
        "primitive_candidates": 0,
        "discarded_candidates": 0,
        "truncated_candidates": 0,
        "physics_steps": 0,
        "physics_time": 0.0,
        "physics_thread_time": 0.0,
        "invalid_reasons": {},
        "failed_extensions": 0,
    }

    def goal_distance(points_xy: np.ndarray) -> np.ndarray:
        return np.hypot(points_xy[..., 0] - goal_center[0], points_xy[..., 1] - goal_center[1])

    def goal_gap(config: np.ndarray) -> float:
        """How far the goal's object in `config` is outside the goal disk (0 inside)."""
        return float(max(0.0, goal_distance(config[target_cols]) - goal_radius))

    best = goal_gap(np.asarray(start, float))
    goal_node = 0 if best == 0.0 else -1
    t_start = time.perf_counter()
    last_report = -1.0

    deadline = t_start + options.time_limit

    def run_batch(x_near: np.ndarray, candidates: list[list[Action]]):
        # a robot that can make its controls lazily pays only for the steps a candidate survives
        make = getattr(robot, "lazy_controls", robot.controls)
        controls = [make(c, x_near[:dof]) for c in candidates]
        out = propagator.simulate(x_near[None], controls, deadline)
        stats["physics_steps"] += out.steps_simulated
        stats["physics_time"] += out.physics_seconds
        stats["physics_thread_time"] += out.thread_seconds
        return out

    while goal_node < 0:
        elapsed = time.perf_counter() - t_start
        if elapsed >= options.time_limit:
            break
        if options.max_iterations is not None and stats["iterations"] >= options.max_iterations:
            break
        if should_stop is not None and should_stop():
            break
        if progress is not None and elapsed - last_report >= 0.25:
            last_report = elapsed
            progress(Progress(elapsed, stats["iterations"], tree.size, best))
        stats["iterations"] += 1

        x_rand = sample_configuration(rng, robot, scene, options.goal_bias, target)
        tree.samples.append(x_rand)
        tree.sample_times.append(elapsed)
        near = tree.nearest(x_rand)
        x_near = tree.configs[near].copy()
        candidates, n_random = draw_candidates(rng, robot, scene, x_near, x_rand, target, options)
        stats["random_candidates"] += n_random
        stats["primitive_candidates"] += len(candidates) - n_random
        out = run_batch(x_near, candidates)
        if out.expired:  # the time limit passed mid-extension: drop it
            break
        stats["candidates"] += len(candidates)
        for r in out.reason[out.reason > 0]:
            name = propagator.reason_names[int(r)]
            stats["invalid_reasons"][name] = stats["invalid_reasons"].get(name, 0) + 1
        ok = np.flatnonzero(out.ok)
        stats["discarded_candidates"] += len(candidates) - len(ok)
        best_i = closest_candidate(embed, out, x_rand)
        if best_i is None:
            stats["failed_extensions"] += 1
            continue
        if options.goal_test == "all":  # any candidate that reaches the goal wins over the nearest one
            reaching = [i for i in ok if (goal_distance(out.qpos[i][:, target_cols]) <= goal_radius).any()]
            if reaching:
                best_i = int(reaching[0])
        lengths = sum(a.steps for a in candidates[best_i])
        if out.valid_steps[best_i] < lengths:
            stats["truncated_candidates"] += 1
        actions = truncate(candidates[best_i], int(out.valid_steps[best_i]))
        end = out.end[best_i]

        # Goal test on every state along the chosen candidate: cut it where it first enters the goal.
        inside = np.flatnonzero(goal_distance(out.qpos[best_i][:, target_cols]) <= goal_radius)
        if options.goal_test == "end":
            inside = inside[:0]
        if len(inside) and inside[0] < out.valid_steps[best_i] - 1 and goal_distance(end[target_cols]) > goal_radius:
            cut = truncate(list(actions), int(inside[0]) + 1)
            cut_out = run_batch(x_near, [list(cut)])
            if cut_out.ok[0] and goal_distance(cut_out.end[0][target_cols]) <= goal_radius:
                actions, end = cut, cut_out.end[0]
        node = tree.add(end, near, actions)
        d = goal_gap(end)
        best = min(best, d)
        if d == 0.0:
            goal_node = node
        elif options.keep == "valid":
            for i in ok.tolist():
                if i != best_i and not np.array_equal(out.end[i], x_near):
                    node = tree.add(out.end[i], near, truncate(candidates[i], int(out.valid_steps[i])))
                    d = goal_gap(out.end[i])
                    best = min(best, d)
                    if d == 0.0:  # only with goal_test "chosen": "all" would have chosen this candidate
                        goal_node = node
                        break

    stats["plan_time"] = time.perf_counter() - t_start
    stats["nodes"] = tree.size
    stats["best_distance"] = best
    if progress is not None:
        progress(Progress(stats["plan_time"], stats["iterations"], tree.size, best))
    edges = []
    if goal_node >= 0:
        for i in tree.path_to(goal_node)[1:]:
            edges.append(Edge(tree.edges[i], tree.configs[i].copy()))
    return PlanResult(goal_node >= 0, np.asarray(start, float), edges, stats, tree)


def draw_candidates(
    rng: np.random.Generator,
    robot: Robot,
    scene: Scene,
    x_near: np.ndarray,
    x_rand: np.ndarray,
    target: int,
    options: PlannerOptions,
) -> tuple[list[list[Action]], int]:
    """The k candidates of one extension (Algorithm 3): each, with probability p_rand, one random robot
    action, else a noisy primitive sequence toward x_rand. Returns them and how many are random."""
    candidates, n_random = [], 0
    for _ in range(options.k):
        if rng.random() < options.p_rand:
            candidates.append(robot.random_actions(rng, 1))
            n_random += 1
        else:
            candidates.append(primitive_candidate(rng, robot, scene, x_near, x_rand, target, options))
    return candidates, n_random


def closest_candidate(embed: Callable[[np.ndarray], np.ndarray], rollouts, x_rand: np.ndarray) -> int | None:
    """Index of the valid candidate whose settled end is nearest x_rand in the metric, or None if none is."""
    ok = np.flatnonzero(rollouts.ok)
    if len(ok) == 0:
        return None
    return int(ok[np.argmin(np.linalg.norm(embed(rollouts.end[ok]) - embed(x_rand[None]), axis=1))])


def sample_configuration(
    rng: np.random.Generator, robot: Robot, scene: Scene, goal_bias: float, target: int
) -> np.ndarray:
    """Uniform over the bounds for the robot and each object; with probability `goal_bias` the goal's
    object is placed uniformly inside the goal disk."""
    b = scene.bounds
    n = len(scene.objects)
    objects = np.column_stack([rng.uniform(*b.x, n), rng.uniform(*b.y, n), rng.uniform(-math.pi, math.pi, n)])
    if rng.random() < goal_bias:
        r = scene.goal.radius * math.sqrt(rng.random())
        a = rng.uniform(-math.pi, math.pi)
        objects[target, :2] = scene.goal.center[0] + r * math.cos(a), scene.goal.center[1] + r * math.sin(a)
    return np.concatenate([robot.sample_config(rng, 1)[0], objects.reshape(-1)])


def primitive_candidate(
    rng, robot: Robot, scene: Scene, x_near: np.ndarray, x_rand: np.ndarray, target: int, options: PlannerOptions
) -> list[Action]:
    """A noisy primitive sequence from x_near toward x_rand: a transit, or a push of one object."""
    dof = robot.dof
    if rng.random() < options.transit_probability or not scene.objects:
        return robot.transit(rng, x_near[:dof], x_rand[:dof], options.noise)
    n = len(scene.objects)
    if n == 1 or rng.random() < options.target_probability:
        i = target
    else:
        i = int(rng.integers(n))
    pose = x_near[dof + 3 * i : dof + 3 * i + 3]
    goal_xy = x_rand[dof + 3 * i : dof + 3 * i + 2]
    return robot.push(rng, x_near[:dof], i, pose, goal_xy, options.noise)
