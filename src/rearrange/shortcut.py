"""Physics-verified anytime shortcutting: make a solved path cheaper while it stays a solution.

A path is a list of edges, each a short sequence of actions ending at rest (the world settles after every
edge). A *move* (`rearrange.shortcut_moves`: connect two states, drop the edges between them, resteer a run
of robot motion, merge two edges, trim at the goal) proposes candidate replacements of the edges from some
state on; this module rolls them out, judges them and schedules the moves.

Every roll-out runs from the state it starts at, so objects end where the new history puts them. A move is accepted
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
from rearrange.planner import Edge, Search
from rearrange.robots import Action, Robot
from rearrange.scene import Scene
from rearrange.shortcut_moves import Candidate, Moves, WorkingPath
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
# A re-simulated edge of the original path after which an object is this much further from where the
# original had it than when the edge's run began has diverged: the original's later pushes, made for where
# the objects were, would miss them, so the candidate is given up without rolling out the rest.
DIVERGED = 0.25  # m
RANDOM_PATIENCE = 100  # moves in a row that keep nothing end the random schedule's draws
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
        self.search = Search(scene, robot, world, PlannerOptions(goal_route=0.0))  # the goal test (samples none)
        self.layout = StateLayout(robot.dof, len(scene.objects))
        self.moves = Moves(scene, robot, physics, self.search)
        self.rng = np.random.default_rng(options.seed)
        self.min_gain = MIN_GAIN[options.cost] * (physics.timestep if options.cost == "duration" else 1.0)
        self.make_controls = getattr(robot, "lazy_controls", robot.controls)
        self.tried = 0
        self.kept = 0
        self.path: WorkingPath = None  # type: ignore[assignment]  # set by run() before any move
        self.accepted: list[WorkingPath] = []  # the given path, then every path a move made, each cheaper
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

    def estimate(self, path: WorkingPath, cand: Candidate) -> float:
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
                actions = self.moves.retime(actions, piece.complete, pose)
                exact = False
            total += self.planned_cost(pose, actions)
            end = self.moves.end_pose(list(actions), pose)
            if end is None:
                return math.inf
            pose = end
        return total

    def evaluate(self, path: WorkingPath, cand: Candidate, bound: float) -> WorkingPath | None:
        """Roll the candidate out from `path.states[cand.at]`; the new path if every edge is valid, the goal
        holds at its end and it costs less than `bound` (the first edge ending in the goal ends it), else
        None."""
        new = WorkingPath(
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
                actions = self.moves.retime(actions, piece.complete, self.layout.robot(current))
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

    def verify(self, path: WorkingPath) -> Replay | None:
        """The fresh-world replay of the whole path, if it reaches the goal through the same states."""
        checked = replay(self.scene, path.states[0], [list(e) for e in path.edges], self.physics, self.robot)
        if not checked.reached_goal or len(checked.edge_ends) != len(path.edges):
            return None
        if not all(np.array_equal(a, b) for a, b in zip(checked.edge_ends, path.states[1:])):
            return None
        return checked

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

    def run(
        self, path: WorkingPath, progress: Callable[[ShortcutProgress], None] | None, t0: float
    ) -> tuple[bool, bool]:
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
        scored = [(self.estimate(path, c), n, c) for n, c in enumerate(self.moves.build(path, move))]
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


def _initial_path(sc: _Shortcutter, start: np.ndarray, edges: list[list[Action]], checked: Replay) -> WorkingPath:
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
    return WorkingPath([tuple(e) for e in edges], states, qpos, costs)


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
