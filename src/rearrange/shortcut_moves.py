"""The moves of the shortcutter (`rearrange.shortcut`): the candidate replacements of a path's edges that one
move proposes, built from the path's settled states and the robot's primitives, before any roll-out.

A path is a list of edges, each ending at rest, so the state after edge e (`states[e + 1]`) is one the rest of
the path can be rolled out again from. A move replaces the edges from some state `states[i]` on: it may

- **connect** i to a later state j: push every object that moved between them from its pose in i toward its
  pose in j (the robot's own push primitive, no noise, its approach steered by `robot.steer`), steer the
  robot to its configuration in j (or, if edge j pushes, straight to where that push starts), then roll
  the original edges from j on out again from there;
- **drop** the edges between i and j and roll the edges from j on out from i;
- **resteer** a run of non-push actions inside one edge: the robot's shortest noise-free way (`robot.steer`:
  for the car a Reeds–Shepp path, which may reverse) from where the run starts to where it ends;
- **merge** two consecutive edges into one (one settle fewer);
- **trim** the path where the goal first holds.

The original edges a candidate keeps are re-timed from where they now start: the action parameters are
absolute (a push starts at a pose, a transit drives to a pose), and a transit that reached its target in the
original path is re-timed to reach it from its new start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rearrange.planner import Search, truncate
from rearrange.robots import Action, Robot
from rearrange.scene import Scene
from rearrange.state import StateLayout
from rearrange.world import PhysicsOptions

MOVED = 0.01  # m: an object whose centre moved less than this between two states has not moved
# Where a connection to the path's end pushes an object: the point near its final position (offsets of
# INTERIOR_STEPS, m) with the largest ring of INTERIOR_RINGS radii (m) inside the goal.
INTERIOR_STEPS = (0.1, 0.2, 0.35, 0.5)
INTERIOR_RINGS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8)


@dataclass
class WorkingPath:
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
class Piece:
    """One edge of a candidate: its actions; `complete` marks the transits to re-time from the edge's new
    start (None for a new edge, made for where it starts); `source` is the original edge's index, whose cost
    estimates this one's before it is simulated."""

    actions: tuple[Action, ...]
    complete: tuple[bool, ...] | None = None
    source: int | None = None


@dataclass(frozen=True)
class Candidate:
    """Replace the path's edges from `at` on by `pieces`."""

    at: int
    pieces: tuple[Piece, ...]


class Moves:
    """Builds the candidates of a move on a path: `scene` and `robot` as planned, `physics` for the settle's
    length, `search` for the goal test."""

    def __init__(self, scene: Scene, robot: Robot, physics: PhysicsOptions, search: Search):
        self.scene, self.robot, self.physics, self.search = scene, robot, physics, search
        self.layout = StateLayout(robot.dof, len(scene.objects))

    # -- the robot's planned poses ---------------------------------------------------------------------------
    def end_pose(self, actions: list[Action], pose: np.ndarray) -> np.ndarray | None:
        """Where the robot's controls of `actions` from `pose` end (None if the robot cannot make them)."""
        if not actions:
            return pose
        rows = self.robot.controls(list(actions), pose)
        if len(rows) != sum(a.steps for a in actions):
            return None
        return np.array(rows[-1, : self.robot.dof], float)

    def poses(self, path: WorkingPath, e: int) -> tuple[list[np.ndarray], list[np.ndarray], tuple[bool, ...]]:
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

    # -- candidates ------------------------------------------------------------------------------------------
    def suffix(self, path: WorkingPath, first: int) -> list[Piece]:
        """The path's edges from `first` on, to be re-timed from wherever they now start."""
        return [Piece(path.edges[k], self.poses(path, k)[2], k) for k in range(first, len(path.edges))]

    def build(self, path: WorkingPath, move: tuple) -> list[Candidate]:
        """The candidates of one move on `path` (alternatives; possibly none)."""
        kind, *where = move
        m = len(path.edges)
        if kind == "trim":
            return self.trim(path)
        if kind == "pair":  # drop the edges between i and j, or connect i to j
            i, j = where
            drop = [Candidate(i, tuple(self.suffix(path, j)))] if j < m else []
            return drop + self.connect(path, i, j)
        if kind == "resteer":
            return self.resteer(path, *where)
        if kind == "merge":
            (e,) = where
            if e + 1 >= m:
                return []
            complete = self.poses(path, e)[2] + self.poses(path, e + 1)[2]
            merged = Piece(path.edges[e] + path.edges[e + 1], complete)
            return [Candidate(e, (merged, *self.suffix(path, e + 2)))]
        raise ValueError(f"unknown move {kind!r}")

    def trim(self, path: WorkingPath) -> list[Candidate]:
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
                    out.append(Candidate(k, (Piece(truncate(list(path.edges[k]), cut)),)))
            if k + 1 < len(path.edges) and self.search.goal_gap(path.states[k + 1]) == 0.0:
                out.append(Candidate(k + 1, ()))
            return out
        return []

    def moved_objects(self, path: WorkingPath, i: int, j: int) -> list[int]:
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

    def connect(self, path: WorkingPath, i: int, j: int) -> list[Candidate]:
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
        ends: list[tuple[np.ndarray | None, list[Piece]]] = [(None, [])]  # (steer target, pieces after it)
        if j < m:
            ends = [(self.layout.robot(path.states[j]), self.suffix(path, j))]
            edge = path.edges[j]
            first_push = next((k for k, a in enumerate(edge) if a.type == "push"), None)
            if first_push:  # a push after an approach: approach it directly
                stroke = Piece(edge[first_push:])
                ends.append((np.array(edge[first_push].params["start"], float), [stroke, *self.suffix(path, j + 1)]))
        out: list[Candidate] = []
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
                    out.append(Candidate(i, (Piece(chosen), *rest)))
        return out

    def resteer(self, path: WorkingPath, e: int) -> list[Candidate]:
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
                    out.append(Candidate(e, (Piece(new), *rest)))
            a = b
        return out
