"""Watching an edge as it runs in the true world: stop it when a body strays from its predicted track.

Closed-loop execution (`rearrange.execute`) predicts each edge in the nominal physics from the observed state
before running it. The prediction gives every object's centre, and the robot's trace point, a track on the
plane: its place after every physics step. While the edge runs in the true world, a body farther than
`margin` from every point of its track has left it: something the plan did not foresee is happening (a crate
slid off the line it was pushed along, the arm met a can early), and going on blindly is how an action ends
with the arm blocked or in an obstacle. Lagging along the track (a robot a little slower than commanded, a
box that slides less far) is not straying, so the watch does not stop on timing alone. A track is its
points, one per physics step and a few millimetres apart at the robots' speeds, so the distance to the
nearest of them is the distance to the track to within that.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from rearrange.robots import Robot
from rearrange.state import StateLayout

__all__ = ["Stray", "TrackWatch", "stop_cause"]


@dataclass(frozen=True)
class Stray:
    """The first step (counted from the edge's start) at which a body was more than the margin off its
    track: the body's name ("robot" or an object's) and its distance (m) from the track."""

    step: int
    body: str
    distance: float


class TrackWatch:
    """The tracks of one predicted edge and the margin a body may leave them by.

    `predicted` holds the configurations of the prediction, its start first; `names` names the objects in
    layout order. Use `first_stray` as `Ensemble.run`'s `stop` rule; `stray` then tells what strayed."""

    def __init__(self, robot: Robot, layout: StateLayout, predicted: np.ndarray, margin: float, names: list[str]):
        if margin <= 0:
            raise ValueError(f"margin must be positive, got {margin}")
        predicted = np.atleast_2d(np.asarray(predicted, float))
        self.robot = robot
        self.layout = layout
        self.margin = float(margin)
        self.names = [*names, "robot"]
        points = [layout.objects(predicted)[:, i, :2] for i in range(layout.n_objects)]
        points.append(robot.trace_points(predicted))
        self._tracks = [cKDTree(p) for p in points]
        self._seen = 0
        self.stray: Stray | None = None

    def positions(self, configs: np.ndarray) -> list[np.ndarray]:
        """Each body's place on the plane in each of `configs`, (n, 2) per body (objects, then the robot)."""
        objects = self.layout.objects(configs)
        return [objects[:, i, :2] for i in range(self.layout.n_objects)] + [self.robot.trace_points(configs)]

    def first_stray(self, world: int, configs: np.ndarray) -> int:
        """The index in `configs` (the next steps of the edge, in order) of the first at which a body is more
        than the margin off its track, or -1; the first stray found is kept in `stray`. `world` is ignored:
        one watch follows one world."""
        if not len(configs) or self.stray is not None:
            return -1
        first, body, distance = len(configs), "", 0.0
        for name, track, places in zip(self.names, self._tracks, self.positions(configs)):
            off, _ = track.query(places[:first])
            over = np.flatnonzero(off > self.margin)
            if len(over):
                first, body, distance = int(over[0]), name, float(off[over[0]])
        start = self._seen
        self._seen += len(configs)
        if not body:
            return -1
        self.stray = Stray(start + first, body, distance)
        return first


def stop_cause(stop: dict) -> str:
    """Why an edge was stopped, in words, from an execution document's stop record (one without a "cause",
    from before the robot's blocked stops, was the watch's)."""
    if stop.get("cause") == "blocked":
        return "the robot blocked"
    if stop.get("cause") == "predicted invalid":
        return "short of a predicted failure"
    return f"{stop['body']} off its track"
