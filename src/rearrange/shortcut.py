"""Physics-verified anytime shortcutting: make a solved path cheaper while it stays a solution.

A path is a list of edges, each a short sequence of actions ending at rest (the world settles after every
edge), so the state after edge e (`states[e + 1]`) is a configuration from which the rest of the path can be
rolled out again. A *move* replaces the edges from some state `states[i]` on: it may

- **connect** i to a later state j: push every object that moved between them from its pose in i toward its
  pose in j (the robot's own push primitive, no noise, its approach steered by `robot.steer`), steer the
  robot to its configuration in j (or, if edge j pushes, straight to where that push starts), then roll
  the original edges from j on out again from there;
- **drop** the edges between i and j and roll the edges from j on out from i;
- **resteer** a run of non-push actions inside one edge: the robot's shortest noise-free way (`robot.steer`:
  for the car a Reeds–Shepp path, which may reverse) from where the run starts to where it ends;
- **merge** two consecutive edges into one (one settle fewer);
- **trim** the path where the goal first holds.

Every roll-out runs from the state it starts at, so objects end where the new history puts them: the
action parameters are absolute (a push starts at a pose, a transit drives to a pose), and a transit that
reached its target in the original path is re-timed to reach it from its new start. A move is accepted
only if every step of every edge is valid, the goal holds at its end and the cost drops. The shortcutter's
World rolls edges out exactly as a fresh one does, so the accepted paths are verified once, at the end: the
newest whose whole replay from the start in a fresh World (`rearrange.path.replay`) reaches the goal
through the same states, bit for bit, is the result (time for that replay is kept out of the budget), and
only the moves that led to it count as kept.
An edge whose end already meets the goal ends the path there.

Costs: "duration" (the path's execution time, settles included) or "length" (the distance the robot's
trace point travels, `robot.trace_points`). Schedules: "local" tries every connection to the path's end,
then every pair (i, i + stride) for strides 1, 2, 4, ..., then resteers every edge, round after round, and
stops when a whole round keeps nothing; "random" draws moves and pairs uniformly until `RANDOM_PATIENCE`
draws in a row keep nothing. Both end with the merges and the trim. Every random choice comes from one
`np.random.Generator` seeded by `ShortcutOptions.seed`, and every move is a function of the path it is
tried on, so the same seed and the same number of tries give the same path; only a time budget that runs
out first makes the result depend on the machine's speed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from rearrange.options import OptionsError, PlannerOptions
from rearrange.path import Replay, replay
from rearrange.planner import Edge, Search, truncate
from rearrange.robots import Action, Robot
from rearrange.scene import Scene
from rearrange.state import StateLayout
from rearrange.world import PhysicsOptions, World, physics_for

__all__ = [
    "COSTS",
    "DEFAULT_BUDGET",
    "SCHEDULES",
    "ShortcutOptions",
    "ShortcutProgress",
    "ShortcutResult",
    "path_cost",
    "shortcut",
]

COSTS = ("duration", "length")
SCHEDULES = ("local", "random")
DEFAULT_BUDGET = 5.0  # s after the first solution (README: "Shortcutting")
MOVED = 0.01  # m: an object whose centre moved less than this between two states has not moved
# A re-simulated edge of the original path after which an object is this much further from where the
# original had it than when the edge's run began has diverged: the original's later pushes, made for where
# the objects were, would miss them, so the candidate is given up without rolling out the rest.
DIVERGED = 0.25  # m
RANDOM_PATIENCE = 100  # moves in a row that keep nothing end the random schedule's draws
# Where a connection to the path's end pushes an object: the point near its final position (offsets of
# INTERIOR_STEPS, m) with the largest ring of INTERIOR_RINGS radii (m) inside the goal.
INTERIOR_STEPS = (0.1, 0.2, 0.35, 0.5)
INTERIOR_RINGS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8)
POLISH_SHARE = 0.15  # of the time budget (or the tries) left when the schedule gives way to merges and trim
MIN_GAIN = {"duration": 0.5, "length": 1e-3}  # a kept move saves at least this (physics steps / metres)


@dataclass(frozen=True)
class ShortcutOptions:
    """How to shortcut: `time_budget` seconds at most, the `cost` to lower ("duration" or "length"), the
    move `schedule` ("local" or "random"), the `seed` of its random choices, and optionally at most
    `max_tries` simulated tries (which makes the result independent of the machine's speed)."""

    time_budget: float = DEFAULT_BUDGET
    cost: str = "duration"
    schedule: str = "local"
    seed: int = 0
    max_tries: int | None = None

    def __post_init__(self) -> None:
        t = self.time_budget
        if not isinstance(t, (int, float)) or isinstance(t, bool) or math.isnan(t) or t < 0:
            raise OptionsError("shortcut", f"must be a number of seconds >= 0, got {t!r}")
        if self.cost not in COSTS:
            raise OptionsError("cost", f"must be one of {', '.join(COSTS)}, got {self.cost!r}")
        if self.schedule not in SCHEDULES:
            raise OptionsError("schedule", f"must be one of {', '.join(SCHEDULES)}, got {self.schedule!r}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise OptionsError("seed", f"must be a whole number >= 0, got {self.seed!r}")
        tries = self.max_tries
        if tries is not None and (not isinstance(tries, int) or isinstance(tries, bool) or tries < 0):
            raise OptionsError("max_tries", f"must be a whole number >= 0, got {tries!r}")


@dataclass(frozen=True)
class ShortcutProgress:
    """A snapshot for live displays: seconds spent, moves simulated and kept, the path's current cost."""

    elapsed: float
    tried: int
    kept: int
    cost: float


@dataclass
class ShortcutResult:
    """The shortened path (`edges`, with the settled state after each), its fresh-world `replay`, its cost
    before and after, the moves simulated (`tried`) and kept, the seconds spent, and the best cost over time
    (`history`: (seconds since the start of shortcutting, cost), one entry per kept move after the first)."""

    edges: list[Edge]
    replay: Replay
    cost: str
    cost_before: float
    cost_after: float
    tried: int
    kept: int
    time: float
    history: list[tuple[float, float]] = field(default_factory=list)
    converged: bool = False  # the local schedule ran a whole round that kept nothing
    interrupted: bool = False  # `should_stop()` ended it


def path_cost(robot: Robot, result: Replay, cost: str = "duration") -> float:
    """The cost of a replayed path: its duration in seconds (every simulated step, settles included) or the
    length in metres of the path the robot's trace point follows."""
    if cost == "duration":
        return (len(result.configs) - 1) * result.timestep
    if cost == "length":
        return _trace_length(robot, result.configs)
    raise ValueError(f"unknown cost {cost!r} (known: {', '.join(COSTS)})")


def _trace_length(robot: Robot, configs: np.ndarray) -> float:
    if len(configs) < 2:
        return 0.0
    points = robot.trace_points(configs[:, : robot.dof])
    return float(np.hypot(*np.diff(points, axis=0).T).sum())


class _OutOfTime(Exception):
    """The deadline passed in the middle of a roll-out."""


@dataclass
class _Path:
    """A path being shortened: its edges, the settled state before and after each (`states`, one more than
    edges), every edge's simulated configurations (valid steps, then the settle) and its cost."""

    edges: list[tuple[Action, ...]]
    states: list[np.ndarray]
    qpos: list[np.ndarray]
    costs: list[float]
    poses: dict[int, tuple[list[np.ndarray], list[np.ndarray], tuple[bool, ...]]] = field(default_factory=dict)

    @property
    def cost(self) -> float:
        return float(sum(self.costs))


@dataclass(frozen=True)
class _Piece:
    """One edge of a candidate: its actions; `complete` marks the transits to re-time from the edge's new
    start (None for a new edge, made for where it starts); `source` is the original edge's index, whose cost
    estimates this one's before it is simulated."""

    actions: tuple[Action, ...]
    complete: tuple[bool, ...] | None = None
    source: int | None = None


@dataclass(frozen=True)
class _Candidate:
    """Replace the path's edges from `at` on by `pieces`."""

    at: int
    pieces: tuple[_Piece, ...]


class _Shortcutter:
    def __init__(
        self,
        scene: Scene,
        robot: Robot,
        world: World,
        physics: PhysicsOptions,
        options: ShortcutOptions,
        deadline: float,
        should_stop: Callable[[], bool] | None,
        clock: Callable[[], float] = time.perf_counter,
    ):
        self.scene, self.robot, self.world, self.physics, self.options = scene, robot, world, physics, options
        self.deadline, self.clock = deadline, clock
        self.should_stop = should_stop
        self.search = Search(scene, robot, world, PlannerOptions())  # the goal test
        self.layout = StateLayout(robot.dof, len(scene.objects))
        self.rng = np.random.default_rng(options.seed)
        self.min_gain = MIN_GAIN[options.cost] * (physics.timestep if options.cost == "duration" else 1.0)
        self.make_controls = getattr(robot, "lazy_controls", robot.controls)
        self.tried = 0
        self.kept = 0
        self.path: _Path = None  # type: ignore[assignment]  # set by run() before any move
        self.accepted: list[_Path] = []  # the given path, then every path a move made, each cheaper
        self.history: list[tuple[float, float]] = []  # (seconds, cost) of each accepted path
        self.sim_steps = 0  # physics steps and seconds of this shortcutter's roll-outs, for its replay times
        self.sim_seconds = 0.0

    # -- costs ---------------------------------------------------------------------------------------------
    def edge_cost(self, start: np.ndarray, qpos: np.ndarray) -> float:
        """The cost of one simulated edge from `start` (its configurations `qpos`)."""
        if self.options.cost == "duration":
            return len(qpos) * self.physics.timestep
        return _trace_length(self.robot, np.concatenate([start[None], qpos]))

    def planned_cost(self, pose: np.ndarray, actions: tuple[Action, ...]) -> float:
        """The cost an edge from robot configuration `pose` will have by its controls alone (before physics):
        exact for the duration, the planned trace for the length."""
        if not actions:
            return 0.0
        if self.options.cost == "duration":
            return (sum(a.steps for a in actions) + self.physics.settle_steps) * self.physics.timestep
        rows = self.robot.controls(list(actions), pose)
        return _trace_length(self.robot, np.concatenate([np.asarray(pose, float)[None], rows[:, : self.robot.dof]]))

    # -- the robot's planned poses ---------------------------------------------------------------------------
    def end_pose(self, actions: list[Action], pose: np.ndarray) -> np.ndarray | None:
        """Where the robot's controls of `actions` from `pose` end (None if the robot cannot make them)."""
        if not actions:
            return pose
        rows = self.robot.controls(list(actions), pose)
        if len(rows) != sum(a.steps for a in actions):
            return None
        return np.array(rows[-1, : self.robot.dof], float)

    def poses(self, path: _Path, e: int) -> tuple[list[np.ndarray], list[np.ndarray], tuple[bool, ...]]:
        """Edge e's planned start and end pose of each action, and which of its transits reach their target."""
        if e not in path.poses:
            pose = self.layout.robot(path.states[e])
            starts, ends, complete = [], [], []
            for a in path.edges[e]:
                end = self.end_pose([a], pose)
                if end is None:  # cannot happen on a replayed path; treat the rest as it stands
                    end = pose
                full = self.robot.transit(None, pose, a.params["target"], None) if a.type == "transit" else []
                complete.append(a.type == "transit" and a.steps >= sum(t.steps for t in full))
                starts.append(pose)
                ends.append(end)
                pose = end
            path.poses[e] = (starts, ends, tuple(complete))
        return path.poses[e]

    def retime(self, actions: tuple[Action, ...], complete: tuple[bool, ...], pose: np.ndarray) -> tuple[Action, ...]:
        """The actions from a new start `pose`: every transit that reached its target does so again, timed
        from where it now starts (dropped if it is already there)."""
        out = []
        for a, full in zip(actions, complete):
            if full:
                again = self.robot.transit(None, pose, a.params["target"], None)
                if not again:
                    continue
                a = again[0]
            out.append(a)
            end = self.end_pose([a], pose)
            if end is None:
                return tuple(out)  # its controls end early; the roll-out rejects it
            pose = end
        return tuple(out)

    # -- roll-outs -------------------------------------------------------------------------------------------
    def simulate_edge(self, start: np.ndarray, actions: tuple[Action, ...]) -> tuple[np.ndarray, np.ndarray] | None:
        """Roll one edge out from `start` as `replay` does; its settled end and configurations, or None if any
        step is invalid."""
        steps = sum(a.steps for a in actions)
        controls = self.make_controls(list(actions), self.layout.robot(start))
        out = self.world.simulate(start[None], [controls], self.deadline - self.reserve(), clock=self.clock)
        self.sim_steps += out.steps_simulated
        self.sim_seconds += out.thread_seconds
        if out.expired:
            raise _OutOfTime
        if not out.ok[0] or int(out.valid_steps[0]) != steps:
            return None
        return out.end[0], out.qpos[0]

    def estimate(self, path: _Path, cand: _Candidate) -> float:
        """The candidate's cost before physics: the kept prefix, new edges by their controls, the first
        re-timed edge from where the new edges' controls end, the rest as they cost now."""
        total = sum(path.costs[: cand.at])
        pose = self.layout.robot(path.states[cand.at])
        exact = True  # pieces up to the first re-timed one are estimated from their controls
        for piece in cand.pieces:
            if not exact and piece.source is not None:
                total += path.costs[piece.source]
                continue
            actions = piece.actions
            if piece.complete is not None:
                actions = self.retime(actions, piece.complete, pose)
                exact = False
            total += self.planned_cost(pose, actions)
            end = self.end_pose(list(actions), pose)
            if end is None:
                return math.inf
            pose = end
        return total

    def evaluate(self, path: _Path, cand: _Candidate, bound: float) -> _Path | None:
        """Roll the candidate out from `path.states[cand.at]`; the new path if every edge is valid, the goal
        holds at its end and it costs less than `bound` (the first edge ending in the goal ends it), else
        None."""
        new = _Path(
            list(path.edges[: cand.at]),
            list(path.states[: cand.at + 1]),
            list(path.qpos[: cand.at]),
            list(path.costs[: cand.at]),
        )
        current = new.states[-1]
        rest = [path.costs[p.source] if p.source is not None else 0.0 for p in cand.pieces]
        drift = None  # how far each object is from where the original path had it, where its edges resume
        for n, piece in enumerate(cand.pieces):
            actions = piece.actions
            if piece.complete is not None:
                actions = self.retime(actions, piece.complete, self.layout.robot(current))
            if piece.source is not None and drift is None:
                drift = self.drift(current, path.states[piece.source])
            if not actions:
                continue
            sim = self.simulate_edge(current, actions)
            if sim is None:
                return None
            end, qpos = sim
            if (
                piece.source is not None
                and drift is not None
                and np.any(self.drift(end, path.states[piece.source + 1]) > drift + DIVERGED)
            ):
                return None  # the original's pushes, made for where the objects were, now miss them
            new.edges.append(tuple(actions))
            new.states.append(end)
            new.qpos.append(qpos)
            new.costs.append(self.edge_cost(current, qpos))
            current = end
            if self.search.goal_gap(end) == 0.0:
                break
            if new.cost + sum(rest[n + 1 :]) >= bound:
                return None
        if self.search.goal_gap(current) > 0.0 or new.cost >= bound:
            return None
        return new

    def drift(self, config: np.ndarray, original: np.ndarray) -> np.ndarray:
        """Each object's distance in `config` from its position in `original`."""
        a, b = self.layout.objects(config)[:, :2], self.layout.objects(original)[:, :2]
        return np.hypot(*(a - b).T)

    def reserve(self) -> float:
        """Seconds to keep for the fresh-world replay of the current path: its steps at the rate this
        shortcutter's roll-outs ran (50,000 steps/s until one has run), with a margin."""
        steps = sum(len(q) for q in self.path.qpos) if self.path is not None else 0
        rate = self.sim_steps / self.sim_seconds if self.sim_seconds > 0.05 else 50_000.0
        return 1.5 * steps / rate + 0.05

    def verify(self, path: _Path) -> Replay | None:
        """The fresh-world replay of the whole path, if it reaches the goal through the same states."""
        checked = replay(self.scene, path.states[0], [list(e) for e in path.edges], self.physics, self.robot)
        if not checked.reached_goal or len(checked.edge_ends) != len(path.edges):
            return None
        if not all(np.array_equal(a, b) for a, b in zip(checked.edge_ends, path.states[1:])):
            return None
        return checked

    # -- moves -----------------------------------------------------------------------------------------------
    def suffix(self, path: _Path, first: int) -> list[_Piece]:
        """The path's edges from `first` on, to be re-timed from wherever they now start."""
        return [_Piece(path.edges[k], self.poses(path, k)[2], k) for k in range(first, len(path.edges))]

    def build(self, path: _Path, move: tuple) -> list[_Candidate]:
        """The candidates of one move on `path` (alternatives; possibly none)."""
        kind, *where = move
        m = len(path.edges)
        if kind == "trim":
            return self.trim(path)
        if kind == "pair":  # drop the edges between i and j, or connect i to j
            i, j = where
            drop = [_Candidate(i, tuple(self.suffix(path, j)))] if j < m else []
            return drop + self.connect(path, i, j)
        if kind == "resteer":
            return self.resteer(path, *where)
        if kind == "merge":
            (e,) = where
            if e + 1 >= m:
                return []
            complete = self.poses(path, e)[2] + self.poses(path, e + 1)[2]
            merged = _Piece(path.edges[e] + path.edges[e + 1], complete)
            return [_Candidate(e, (merged, *self.suffix(path, e + 2)))]
        raise ValueError(f"unknown move {kind!r}")

    def trim(self, path: _Path) -> list[_Candidate]:
        """End the path where the goal first holds: after the first edge that ends in it, or inside the first
        edge that passes through it (cut one step after it enters, or a settle's worth later)."""
        for k, qpos in enumerate(path.qpos):
            inside = np.flatnonzero(self.search.in_goal(qpos))
            if not len(inside):
                continue
            steps = sum(a.steps for a in path.edges[k])
            out = []
            first = int(inside[0]) + 1
            for cut in (first, first + self.physics.settle_steps):
                if cut < steps:
                    out.append(_Candidate(k, (_Piece(truncate(list(path.edges[k]), cut)),)))
            if k + 1 < len(path.edges) and self.search.goal_gap(path.states[k + 1]) == 0.0:
                out.append(_Candidate(k + 1, ()))
            return out
        return []

    def moved_objects(self, path: _Path, i: int, j: int) -> list[int]:
        """Objects whose centre differs between states i and j, in the order they first moved after i."""
        first_move = {}
        for o in range(len(self.scene.objects)):
            xy = self.layout.object_xy(path.states[i], o)
            if math.dist(xy, self.layout.object_xy(path.states[j], o)) <= MOVED:
                continue
            for k in range(i + 1, j + 1):
                if math.dist(xy, self.layout.object_xy(path.states[k], o)) > MOVED:
                    first_move[o] = k
                    break
        return sorted(first_move, key=lambda o: (first_move[o], o))

    def goal_interior(self, config: np.ndarray) -> np.ndarray:
        """`config` (which meets the goal) with each object moved, one after the other, to the point near it
        that lies deepest inside the goal: the one the largest ring around which still meets the goal (by the
        goal test alone, so it holds for any goal). An object the goal does not care about stays."""
        config = np.array(config, float)
        angles = np.linspace(0.0, 2 * np.pi, 12, endpoint=False)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        offsets = np.concatenate([[[0.0, 0.0]], *[r * ring[::2] for r in INTERIOR_STEPS]])
        probes = np.concatenate([[[0.0, 0.0]], *[r * ring for r in INTERIOR_RINGS]])  # the point, then rings
        for o in range(len(self.scene.objects)):
            xy = self.layout.object_xy(config, o).copy()
            points = xy + offsets[:, None, :] + probes[None, :, :]  # (candidates, probes, 2)
            trial = np.repeat(config[None], points.shape[0] * points.shape[1], axis=0)
            trial[:, self.layout.xy_columns(o)] = points.reshape(-1, 2)
            inside = self.search.in_goal(trial).reshape(points.shape[:2])
            depth = np.zeros(len(offsets))  # the largest ring whose every probe is inside, point included
            ok = inside[:, 0].copy()
            for k, r in enumerate(INTERIOR_RINGS):
                ok &= inside[:, 1 + 12 * k : 13 + 12 * k].all(axis=1)
                depth[ok] = r
            if depth.max() > depth[0] and inside[:, 0].any():
                best = int(np.flatnonzero(depth == depth.max())[0])  # offsets grow outward: the nearest
                config[self.layout.xy_columns(o)] = xy + offsets[best]
        return config

    def pushes(self, start: np.ndarray, to: np.ndarray, objects: list[int], steered: bool) -> list[Action] | None:
        """Push each of `objects` from its pose in `start` toward its position in `to`, one after the other,
        with the robot's push primitive (no noise); `steered`: each approach is `robot.steer`'s way."""
        pose = self.layout.robot(start)
        actions: list[Action] = []
        for o in objects:
            push = self.robot.push(None, pose, o, self.layout.object_pose(start, o), self.layout.object_xy(to, o), None)
            stroke = [a for a in push if a.type == "push"]
            if not stroke:
                continue
            approach = [a for a in push if a.type != "push"]
            if steered:
                approach = self.robot.steer(pose, np.array(stroke[0].params["start"], float))[0]
            part = approach + stroke
            end = self.end_pose(part, pose)
            if end is None:
                return None
            actions += part
            pose = end
        return actions

    def connect(self, path: _Path, i: int, j: int) -> list[_Candidate]:
        """From state i, push the objects that moved between i and j to where they are in j, then steer the
        robot to its configuration in j and go on with the edges from j; or, if edge j pushes, steer straight
        to where that push starts and go on with the push. At the path's end only the goal matters: no
        steering, and pushing each moved object alone is tried too."""
        m = len(path.edges)
        moved = self.moved_objects(path, i, j)
        subsets = [moved]
        if j == m and len(moved) > 1:
            subsets += [[o] for o in moved]
        start = self.layout.robot(path.states[i])
        to = path.states[j] if j < m else self.goal_interior(path.states[j])  # the goal holds by a margin
        ends: list[tuple[np.ndarray | None, list[_Piece]]] = [(None, [])]  # (steer target, pieces after it)
        if j < m:
            ends = [(self.layout.robot(path.states[j]), self.suffix(path, j))]
            edge = path.edges[j]
            first_push = next((k for k, a in enumerate(edge) if a.type == "push"), None)
            if first_push:  # a push after an approach: approach it directly
                stroke = _Piece(edge[first_push:])
                ends.append((np.array(edge[first_push].params["start"], float), [stroke, *self.suffix(path, j + 1)]))
        out: list[_Candidate] = []
        seen: list[tuple[Action, ...]] = []
        for objects in subsets:
            for steered in (True, False):
                pushes = self.pushes(path.states[i], to, objects, steered)
                if pushes is None:
                    continue
                pose = self.end_pose(pushes, start)
                for target, rest in ends:
                    actions: list[Action] = list(pushes)
                    if target is not None and pose is None:  # the robot cannot make the pushes' controls
                        continue
                    if target is not None and pose is not None:
                        way = (
                            self.robot.steer(pose, target)[0]
                            if steered
                            else self.robot.transit(None, pose, target, None)
                        )
                        actions += way
                    if rest and rest[0].complete is None:  # the approached push: robot actions then the stroke
                        actions += rest[0].actions
                        rest = rest[1:]
                    chosen = tuple(actions)
                    if not chosen or chosen in seen:
                        continue
                    seen.append(chosen)
                    out.append(_Candidate(i, (_Piece(chosen), *rest)))
        return out

    def resteer(self, path: _Path, e: int) -> list[_Candidate]:
        """Each maximal run of non-push actions of edge e, replaced by `robot.steer`'s ways from where it
        starts to where it ends."""
        edge = path.edges[e]
        starts, ends, _ = self.poses(path, e)
        rest = self.suffix(path, e + 1)
        out = []
        a = 0
        while a < len(edge):
            if edge[a].type == "push":
                a += 1
                continue
            b = a
            while b < len(edge) and edge[b].type != "push":
                b += 1
            for way in self.robot.steer(starts[a], ends[b - 1]):
                new = edge[:a] + tuple(way) + edge[b:]
                if new != edge:
                    out.append(_Candidate(e, (_Piece(new), *rest)))
            a = b
        return out

    # -- schedules -------------------------------------------------------------------------------------------
    def local_moves(self) -> Iterator[tuple]:
        """Rounds of: every pair (i, end), i from the path's end back to its start (a connection to the end
        leaves nothing to roll out again after it, so it costs little and gains most); every pair
        (i, i + stride) for strides 1, 2, 4, ..., again from the end back (a move leaves the path before i as
        it was, and the tries near the end, with little left to roll out after them, cost least); then
        resteer every edge. Ends after a round that kept nothing."""
        while True:
            kept = self.kept
            i = len(self.path.edges) - 1
            while i >= 0:  # connections to the end first: nothing after them to roll out again
                yield ("pair", i, len(self.path.edges))
                i = min(i, len(self.path.edges)) - 1
            stride = 1
            while stride <= len(self.path.edges):
                i = len(self.path.edges) - stride
                while i >= 0:
                    if i + stride <= len(self.path.edges):
                        yield ("pair", i, i + stride)
                    i -= 1
                stride *= 2
            e = 0
            while e < len(self.path.edges):
                yield ("resteer", e)
                e += 1
            if self.kept == kept:
                return

    def random_moves(self) -> Iterator[tuple]:
        """Moves drawn uniformly (a pair i < j, drawn uniformly, or a resteer) until `RANDOM_PATIENCE` moves
        in a row keep nothing."""
        kinds = ("pair", "resteer")
        idle, kept = 0, self.kept
        while idle < RANDOM_PATIENCE and self.path.edges:
            m = len(self.path.edges)
            kind = kinds[int(self.rng.integers(len(kinds)))]
            if kind == "resteer":
                yield (kind, int(self.rng.integers(m)))
            else:
                i, j = sorted(int(v) for v in self.rng.choice(m + 1, 2, replace=False))
                yield (kind, i, j)
            idle = 0 if self.kept != kept else idle + 1
            kept = self.kept

    def polish(self) -> Iterator[tuple]:
        """Merge every edge with the next, then trim. Both come last: a merge takes away a state later moves
        could start from, and a trimmed path ends where the goal only just holds, so that any later change
        of the objects' motion is likely to miss it."""
        e = 0
        while e + 1 < len(self.path.edges):
            yield ("merge", e)
            e += 1
        yield ("trim",)

    # -- the loop --------------------------------------------------------------------------------------------
    def out_of_time(self) -> bool:
        return self.clock() + self.reserve() >= self.deadline

    def polish_due(self, t0: float) -> bool:
        """Whether the schedule must give way to the polish: `POLISH_SHARE` of the time or tries are left."""
        tries = self.options.max_tries
        if tries is not None and self.tried >= (1.0 - POLISH_SHARE) * tries:
            return True
        return self.clock() >= t0 + (1.0 - POLISH_SHARE) * (self.deadline - t0)

    def run(self, path: _Path, progress: Callable[[ShortcutProgress], None] | None, t0: float) -> tuple[bool, bool]:
        """Try the schedule's moves, then the polish's, until the polish ends (True if the schedule had ended
        by itself), the budget or tries run out, or `should_stop` (then False, True). `self.path` is the best
        path so far."""
        self.path = path
        moves = self.local_moves() if self.options.schedule == "local" else self.random_moves()
        polishing, converged = False, False
        last_report = -1.0
        while True:
            if self.out_of_time() or (self.options.max_tries is not None and self.tried >= self.options.max_tries):
                return False, False
            if self.should_stop is not None and self.should_stop():
                return False, True
            elapsed = self.clock() - t0
            if progress is not None and elapsed - last_report >= 0.25:
                last_report = elapsed
                progress(ShortcutProgress(elapsed, self.tried, self.kept, self.path.cost))
            if not polishing and self.polish_due(t0):
                moves, polishing = self.polish(), True
            move = next(moves, None)
            if move is None:
                if polishing:
                    return converged, False
                moves, polishing, converged = self.polish(), True, True
                continue
            try:
                if self.try_move(move):
                    self.history.append((self.clock() - t0, self.path.cost))
            except _OutOfTime:
                return False, False

    def try_move(self, move: tuple) -> bool:
        """Try the move's candidates, cheapest estimate first; keep the first that passes. True if kept."""
        path = self.path
        bound = path.cost - self.min_gain
        scored = [(self.estimate(path, c), n, c) for n, c in enumerate(self.build(path, move))]
        for estimate, _, cand in sorted(scored, key=lambda s: (s[0], s[1])):
            if estimate >= bound:
                break
            if self.options.max_tries is not None and self.tried >= self.options.max_tries:
                return False
            self.tried += 1
            new = self.evaluate(path, cand, bound)
            if new is None:
                continue
            self.path = new
            self.accepted.append(new)
            self.kept += 1
            return True
        return False

    def best_verified(self, given: Replay) -> tuple[int, Replay]:
        """The cheapest accepted path (the newest of equals) whose fresh-world replay passes, if cheaper than
        the given one: its index in `accepted` and the replay; else the given path (index 0, already
        replayed), also when time runs out."""
        order = sorted(range(1, len(self.accepted)), key=lambda k: (self.accepted[k].cost, -k))
        for n, k in enumerate(order):
            if self.accepted[k].cost >= self.accepted[0].cost:
                break
            if n > 0 and self.clock() >= self.deadline:
                break
            checked = self.verify(self.accepted[k])
            if checked is not None:
                return k, checked
        return 0, given


def _initial_path(sc: _Shortcutter, start: np.ndarray, edges: list[list[Action]], checked: Replay) -> _Path:
    """The working path of a replayed one: states and per-edge configurations cut out of the replay."""
    settle = sc.physics.settle_steps
    states = [np.asarray(start, float)] + [np.asarray(e, float) for e in checked.edge_ends]
    qpos, costs = [], []
    offset = 1
    for e, actions in enumerate(edges):
        n = sum(a.steps for a in actions) + settle
        q = checked.configs[offset : offset + n]
        offset += n
        qpos.append(q)
        costs.append(sc.edge_cost(states[e], q))
    return _Path([tuple(e) for e in edges], states, qpos, costs)


def shortcut(
    scene: Scene,
    robot: Robot,
    start: np.ndarray,
    edges: list[list[Action]],
    options: ShortcutOptions | None = None,
    physics: PhysicsOptions | None = None,
    *,
    verified: Replay | None = None,
    deadline: float | None = None,
    should_stop: Callable[[], bool] | None = None,
    progress: Callable[[ShortcutProgress], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> ShortcutResult:
    """Shorten a solved path (`edges` from `start`) for at most `options.time_budget` seconds and never past
    `deadline`, both measured on `clock` (the wall clock unless given). `verified` is the path's fresh-world replay if already made.
    Raises ValueError if the path does not replay to the goal. The result's path replays to the goal in a
    fresh World, bit for bit, and costs no more than the given one."""
    options = options or ShortcutOptions()
    physics = physics or physics_for(scene)
    t0 = clock()
    end = t0 + options.time_budget
    if deadline is not None:
        end = min(end, deadline)
    start = np.asarray(start, float)
    edges = [list(e) for e in edges]
    checked = verified or replay(scene, start, edges, physics, robot)
    if not checked.reached_goal:
        raise ValueError(f"the path does not reach the goal ({checked.problem})")
    with World(scene, robot, physics) as world:
        sc = _Shortcutter(scene, robot, world, physics, options, end, should_stop, clock)
        path = _initial_path(sc, start, edges, checked)
        sc.accepted.append(path)
        sc.history.append((0.0, path.cost))
        converged, interrupted = sc.run(path, progress, t0)
        k, final = sc.best_verified(checked)
    best = sc.accepted[k]
    return ShortcutResult(
        [Edge(a, s) for a, s in zip(best.edges, best.states[1:])],
        final,
        options.cost,
        path.cost,
        best.cost,
        sc.tried,
        k,
        clock() - t0,
        sc.history[: k + 1],
        converged and k == len(sc.accepted) - 1,
        interrupted,
    )
