"""Goal conditions and their tests: an object's centre in a disk or a rectangle (optionally at a heading),
and regions that no part of a movable object's footprint may end in.

A scene's conditions must all hold at once at the end of a path. `GoalTest` evaluates them on stacks of
configurations for the planner's goal test, its goal-biased sampling, its progress measure, the OMPL
baselines, replay and the path file; the drawings read the regions themselves.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rearrange.scene import Disk, Goal, KeepClear, Region, Scene
from rearrange.state import StateLayout

__all__ = ["GoalTest", "describe_condition", "footprint_in_region"]


def describe_condition(condition: Goal | KeepClear) -> str:
    """One line naming a condition, for progress, path files and reports."""
    if isinstance(condition, Goal):
        text = f"{condition.object} in {_describe_region(condition.region)}"
        if condition.yaw is not None:
            text += f" at yaw {condition.yaw:g} ± {condition.yaw_tolerance:g} rad"
        return text
    who = ", ".join(condition.objects) if condition.objects else "every object"
    return f"{_describe_region(condition.region)} clear of {who}"


def _describe_region(region: Region) -> str:
    if isinstance(region, Disk):
        return f"disk ({region.center[0]:g}, {region.center[1]:g}) r {region.radius:g}"
    return f"rectangle x [{region.x[0]:g}, {region.x[1]:g}] y [{region.y[0]:g}, {region.y[1]:g}]"


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2 * math.pi) - math.pi


def footprint_in_region(shape: str, size: tuple[float, ...], poses: np.ndarray, region: Region) -> np.ndarray:
    """Whether any part of a footprint (`shape`, `size`) at `poses` (..., 3) lies inside `region`; a footprint
    that only touches the region's edge is outside."""
    x, y, yaw = poses[..., 0], poses[..., 1], poses[..., 2]
    if isinstance(region, Disk):
        cx, cy = region.center
        if shape == "cylinder":
            return np.hypot(x - cx, y - cy) < region.radius + size[0]
        # the box point nearest the disk's centre, in the box's frame
        c, s = np.cos(yaw), np.sin(yaw)
        lx, ly = c * (cx - x) + s * (cy - y), -s * (cx - x) + c * (cy - y)
        qx, qy = np.clip(lx, -size[0] / 2, size[0] / 2), np.clip(ly, -size[1] / 2, size[1] / 2)
        return np.hypot(lx - qx, ly - qy) < region.radius
    (x0, x1), (y0, y1) = region.x, region.y
    if shape == "cylinder":
        qx, qy = np.clip(x, x0, x1), np.clip(y, y0, y1)
        return np.hypot(x - qx, y - qy) < size[0]
    # separating axes of an axis-aligned rectangle and a rotated box: the world axes, then the box's own
    c, s = np.abs(np.cos(yaw)), np.abs(np.sin(yaw))
    hl, hw = size[0] / 2, size[1] / 2
    hx, hy = c * hl + s * hw, s * hl + c * hw
    rx, ry, rcx, rcy = (x1 - x0) / 2, (y1 - y0) / 2, (x0 + x1) / 2, (y0 + y1) / 2
    apart = (np.abs(x - rcx) >= rx + hx) | (np.abs(y - rcy) >= ry + hy)
    cs, sn = np.cos(yaw), np.sin(yaw)
    dx, dy = rcx - x, rcy - y
    along = np.abs(cs * dx + sn * dy) >= hl + rx * np.abs(cs) + ry * np.abs(sn)
    across = np.abs(-sn * dx + cs * dy) >= hw + rx * np.abs(sn) + ry * np.abs(cs)
    return ~(apart | along | across)


@dataclass(frozen=True)
class _Clear:
    """A keep-clear region and the objects (indices, shapes, sizes) that must leave it."""

    region: Region
    objects: tuple[int, ...]


class GoalTest:
    """The scene's conditions over configurations of `layout`: each object goal, then each keep-clear region
    (`conditions`, in that order)."""

    HEADING_SCALE = 0.5  # m of position gap per radian of heading outside its tolerance

    def __init__(self, scene: Scene, layout: StateLayout):
        self.scene, self.layout = scene, layout
        index = {o.name: i for i, o in enumerate(scene.objects)}
        self.goals = scene.goals
        self.goal_objects = tuple(index[g.object] for g in scene.goals)
        self.clears = tuple(
            _Clear(k.region, tuple(index[n] for n in k.objects) if k.objects else tuple(range(len(index))))
            for k in scene.keep_clear
        )
        self.conditions: tuple[Goal | KeepClear, ...] = (*scene.goals, *scene.keep_clear)
        # objects that appear in any condition, for the metric's weights
        self.condition_objects = tuple(sorted({*self.goal_objects, *(i for c in self.clears for i in c.objects)}))
        # the configuration columns the conditions read (each condition object's x, y, yaw, in that order),
        # and where each object's pose sits in a row of only those columns
        self.track_columns = np.array(
            [c for i in self.condition_objects for c in range(*layout.object_columns(i).indices(layout.size))], int
        )
        self._track_slot = {i: slice(3 * j, 3 * j + 3) for j, i in enumerate(self.condition_objects)}

    def per_condition(self, configs: np.ndarray) -> np.ndarray:
        """Which conditions hold, shape (..., len(conditions))."""
        configs = np.asarray(configs, float)
        return self._per_condition(lambda i: self.layout.object_pose(configs, i), configs.shape[:-1])

    def holds(self, configs: np.ndarray) -> np.ndarray:
        """Whether every condition holds, per configuration."""
        configs = np.asarray(configs, float)
        return self._holds(lambda i: self.layout.object_pose(configs, i), configs.shape[:-1])

    def holds_along(self, track: np.ndarray) -> np.ndarray:
        """`holds` over rows that hold only the `track_columns` of configurations (a roll-out's track)."""
        track = np.asarray(track, float)
        return self._holds(lambda i: track[..., self._track_slot[i]], track.shape[:-1])

    def _holds(self, pose_of: Callable[[int], np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
        """Whether every condition holds, object `i`'s poses being `pose_of(i)` (shape (*shape, 3))."""
        if len(self.conditions) == 1 and not self.clears and self.goals[0].yaw is None:
            goal, i = self.goals[0], self.goal_objects[0]  # the common case, without the stacking
            xy = pose_of(i)
            return np.asarray(goal.region.contains(xy[..., 0], xy[..., 1]), bool)
        return np.asarray(self._per_condition(pose_of, shape).all(axis=-1), bool)

    def _per_condition(self, pose_of: Callable[[int], np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
        out = []
        for goal, i in zip(self.goals, self.goal_objects):
            pose = pose_of(i)
            holds = goal.region.contains(pose[..., 0], pose[..., 1])
            if goal.yaw is not None:
                holds = holds & (np.abs(_wrap(pose[..., 2] - goal.yaw)) <= goal.yaw_tolerance)
            out.append(holds)
        for clear in self.clears:
            occupied = np.zeros(shape, bool)
            for i in clear.objects:
                body = self.scene.objects[i]
                occupied |= footprint_in_region(body.shape, body.size, pose_of(i), clear.region)
            out.append(~occupied)
        return np.stack(out, axis=-1) if out else np.ones((*shape, 0), bool)

    def gap(self, config: np.ndarray) -> float:
        """How far `config` is from meeting every condition (0 when it does): the sum over object goals of
        the centre's distance outside its region (plus `HEADING_SCALE` per radian outside a heading's
        tolerance), and over keep-clear regions of how deep a listed object's centre still is."""
        config = np.asarray(config, float)
        total = 0.0
        for goal, i in zip(self.goals, self.goal_objects):
            pose = self.layout.object_pose(config, i)
            total += float(goal.region.gap(pose[0], pose[1]))
            if goal.yaw is not None and goal.yaw_tolerance is not None:
                off = abs(float(_wrap(np.asarray(pose[2] - goal.yaw))))
                total += self.HEADING_SCALE * max(0.0, off - goal.yaw_tolerance)
        for clear in self.clears:
            for i in clear.objects:
                body = self.scene.objects[i]
                pose = self.layout.object_pose(config, i)
                if footprint_in_region(body.shape, body.size, pose, clear.region):
                    reach = math.hypot(*body.half_extents(0.0))  # the footprint's circumscribed radius
                    total += float(clear.region.depth(pose[0], pose[1])) + reach
        return total

    def _condition_objects(self, c: int) -> tuple[int, ...]:
        return (self.goal_objects[c],) if c < len(self.goals) else self.clears[c - len(self.goals)].objects

    def met(self, config: np.ndarray) -> int:
        """How many conditions hold at `config`."""
        return int(self.per_condition(config).sum())

    def sample(
        self,
        rng: np.random.Generator,
        objects: np.ndarray,
        unmet: np.ndarray | None = None,
        anchor: np.ndarray | None = None,
    ) -> None:
        """Put objects of `objects` (n, 3) where conditions want them. With one condition, or no `unmet`
        mask, every condition is sampled. Otherwise a random non-empty subset of the unmet conditions is,
        and so are the met ones (so a sample keeps what is achieved); the objects of the other unmet
        conditions stay at their poses in `anchor` (n, 3), the best node's, if given. Object goals draw a
        position uniformly in their region (and a heading within its tolerance); keep-clear regions move
        their objects that lie in them to uniform positions outside."""
        chosen = list(range(len(self.conditions)))
        if unmet is not None and unmet.any() and len(chosen) > 1:
            open_ = [int(c) for c in np.flatnonzero(unmet)]
            if len(open_) > 1:
                keep = rng.random(len(open_)) < 0.5
                if not keep.any():
                    keep[rng.integers(len(open_))] = True
                left = [c for c, k in zip(open_, keep) if not k]
                open_ = [c for c, k in zip(open_, keep) if k]
                if anchor is not None:
                    for c in left:
                        for i in self._condition_objects(c):
                            objects[i] = anchor[i]
            chosen = sorted(set(open_) | {c for c in chosen if not unmet[c]})
        for c in chosen:
            if c < len(self.goals):
                goal, i = self.goals[c], self.goal_objects[c]
                objects[i, :2] = goal.region.sample(rng)
                if goal.yaw is not None and goal.yaw_tolerance is not None:
                    objects[i, 2] = goal.yaw + rng.uniform(-goal.yaw_tolerance, goal.yaw_tolerance)
            else:
                clear = self.clears[c - len(self.goals)]
                b = self.scene.bounds
                for i in clear.objects:
                    body = self.scene.objects[i]
                    for _ in range(100):  # rejection sampling; a region that fills the floor keeps the last try
                        if not footprint_in_region(body.shape, body.size, objects[i], clear.region):
                            break
                        objects[i, :2] = rng.uniform(b.x[0], b.x[1]), rng.uniform(b.y[0], b.y[1])
