"""Pushes that clear a goal region: an object lying in the way of a goal condition that does not hold is
pushed out of the region, sideways to the line along which the goal's object must come in.

An object intrudes on a goal when its centre lies within its own radius plus the goal object's radius of
the goal's region (their footprints would touch with the goal's object anywhere at the region's edge), and
on a keep-clear region when its footprint reaches into it. A push of an intruder aims at a point outside the
region: for a goal, beyond its edge by the intruder's diameter plus the goal object's radius (so it no
longer intrudes), beside the region on the intruder's side of the line from the goal's object to the
region's centre (the other side if that point leaves the bounds); for a keep-clear region, beyond its edge
by the intruder's diameter, straight out from the region's centre through the intruder. A region's edge is
taken as the disk around it (a rectangle's half diagonal from its centre).
"""

from __future__ import annotations

import math

import numpy as np

from rearrange.goals import footprint_in_region
from rearrange.scene import Disk, RigidBody, Scene
from rearrange.state import StateLayout

__all__ = ["body_radius", "clearing_aim", "goal_intruders"]


def body_radius(body: RigidBody) -> float:
    """The radius of the disk around a body's footprint (its centre to its farthest corner)."""
    if body.shape == "cylinder":
        return float(body.size[0])
    return math.hypot(body.size[0], body.size[1]) / 2


def _region_radius(region) -> float:
    """The radius of the disk around a region (a rectangle's half diagonal)."""
    if isinstance(region, Disk):
        return region.radius
    width, height = region.size
    return math.hypot(width, height) / 2


def goal_intruders(scene: Scene, layout: StateLayout, config: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """Each object in the way of a condition that does not hold at `config`, with the point its push aims
    at (see the module doc); an object in the way of several conditions is listed once per condition.
    Objects that a goal names are never pushed out of another's region."""
    names = scene.object_names()
    goal_objects = {g.object for g in scene.goals}
    radii = [body_radius(o) for o in scene.objects]
    found: list[tuple[int, np.ndarray]] = []
    for goal in scene.goals:
        g = names.index(goal.object)
        gx, gy = layout.object_xy(config, g)
        if bool(goal.region.contains(gx, gy)):
            continue
        for j in range(len(names)):
            if names[j] in goal_objects:
                continue
            x, y = layout.object_xy(config, j)
            if float(goal.region.gap(x, y)) < radii[j] + radii[g]:
                aim = clearing_aim(scene, goal.region, np.array([x, y]), radii[j], np.array([gx, gy]), radii[g])
                if aim is not None:
                    found.append((j, aim))
    for clear in scene.keep_clear:
        listed = set(clear.objects) or set(names)
        for j in range(len(names)):
            if names[j] not in listed or names[j] in goal_objects:
                continue
            body, pose = scene.objects[j], layout.object_pose(config, j)
            if bool(footprint_in_region(body.shape, body.size, pose, clear.region)):
                aim = clearing_aim(scene, clear.region, pose[:2], radii[j], None)
                if aim is not None:
                    found.append((j, aim))
    return found


def clearing_aim(
    scene: Scene,
    region,
    xy: np.ndarray,
    radius: float,
    incoming: np.ndarray | None,
    incoming_radius: float = 0.0,
) -> np.ndarray | None:
    """Where to push an object of `radius` at `xy` out of `region`: beside the region, on the object's side
    of the line from `incoming` (the goal's object, of `incoming_radius`) to the region's centre, else on the
    other side; with no `incoming`, straight out from the centre through the object. None if no such point
    keeps the object in the scene's bounds."""
    centre = np.asarray(region.center, float)
    if incoming is None:
        out = _region_radius(region) + 2 * radius
        away = xy - centre
        norm = float(np.hypot(*away))
        directions = [away / norm] if norm > 0 else [np.array([1.0, 0.0]), np.array([0.0, 1.0])]
    else:
        out = _region_radius(region) + 2 * radius + incoming_radius
        along = centre - incoming
        norm = float(np.hypot(*along))
        if norm == 0:
            return None
        side = np.array([-along[1], along[0]]) / norm
        if float(np.dot(xy - centre, side)) < 0:
            side = -side
        directions = [side, -side]
    for direction in directions:
        aim = centre + out * direction
        if scene.bounds.contains_disk(float(aim[0]), float(aim[1]), radius):
            return aim
    return None
