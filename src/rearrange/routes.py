"""Routes of a goal's object around the static obstacles, for route-guided goal sampling (`goal_route`).

`route_field` grids the floor (the scene's bounds), marks the cells where the object's centre keeps clear of
every static obstacle and of the bounds' edges, and runs Dijkstra (scipy's `csgraph`) from the goal region's
cells over the 8-connected free cells, a step near a wall costing more than its length. Each cell then knows
the cost of the cheapest way round the obstacles to the goal and the next cell on that way. Movable objects
are not in the field: they can be pushed aside. The planner samples the goal's object a random distance
ahead along that way from the node that has come farthest along it (`RouteGuide`), so that pushes toward
such samples lead round a wall instead of into it. It does so only where the way is much longer than the
straight line (`detour`), since elsewhere goal samples in the goal region itself serve better.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from rearrange.scene import Goal, RigidBody, Scene

__all__ = ["RouteField", "RouteGuide", "detour", "route_field", "route_guide"]

CELLS_ALONG = 256  # cells along the bounds' longer side
# the coarse grid that first tells whether a scene's way can be a detour at all, and the share of the
# detour asked for below which its answer is taken as no: its ratio lies within a few tenths of the fine one
COARSE_CELLS_ALONG = 64
COARSE_SHARE = 0.75
PREFERRED_CLEARANCE = 3.0  # the way's preferred clearance from walls, in the object's inscribed radii
WALL_COST = 3.0  # how much more a step costs at the least clearance than at the preferred one
# the 8 neighbour offsets (di, dj) with their step lengths in cells
_STEPS = ((1, 0, 1.0), (0, 1, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)))


@dataclass(frozen=True)
class RouteField:
    """Distances to the goal along the cheapest obstacle-free way, on a grid of the bounds. `distance[i, j]`
    belongs to the cell centred at `origin + (i, j) * cell`: the way's length in metres, a step near a wall
    counting up to `WALL_COST` times its length (inf where the goal cannot be reached);
    `toward[i, j]` is the flat index of the next cell on the way (negative at the goal and where unreachable),
    and `nearest[:, i, j]` the indices of the reachable cell nearest to each cell."""

    origin: tuple[float, float]
    cell: float
    distance: np.ndarray
    toward: np.ndarray
    nearest: np.ndarray

    def _cell_of(self, x: float, y: float) -> tuple[int, int]:
        """The reachable cell nearest to the point (x, y)."""
        nx, ny = self.distance.shape
        i = min(max(round((x - self.origin[0]) / self.cell), 0), nx - 1)
        j = min(max(round((y - self.origin[1]) / self.cell), 0), ny - 1)
        return int(self.nearest[0, i, j]), int(self.nearest[1, i, j])

    def distance_at(self, x: float, y: float) -> float:
        """The way's cost (`distance`) from the reachable cell nearest (x, y) to the goal."""
        return float(self.distance[self._cell_of(x, y)])

    def ahead(self, x: float, y: float, advance: float) -> tuple[float, float]:
        """The point `advance` (in the units of `distance`) along the way from (x, y) toward the goal (the
        goal's cell if the way is shorter)."""
        i, j = self._cell_of(x, y)
        ny = self.distance.shape[1]
        flat_distance, flat_toward = self.distance.ravel(), self.toward.ravel()
        c = i * ny + j
        target = flat_distance[c] - advance
        while flat_distance[c] > target and flat_toward[c] >= 0:
            c = int(flat_toward[c])
        i, j = divmod(c, ny)
        return self.origin[0] + i * self.cell, self.origin[1] + j * self.cell


def _body_of(scene: Scene, goal: Goal) -> RigidBody:
    """The object `goal` names."""
    return next(o for o in scene.objects if o.name == goal.object)


def _clearance(points: np.ndarray, body: RigidBody) -> np.ndarray:
    """Distance (m) from each point (n, 2) to the footprint of `body` (0 inside it)."""
    d = points - np.asarray(body.pose[:2])
    if body.shape == "cylinder":
        return np.maximum(np.hypot(d[:, 0], d[:, 1]) - body.size[0], 0.0)
    c, s = math.cos(body.pose[2]), math.sin(body.pose[2])
    along = np.abs(c * d[:, 0] + s * d[:, 1]) - body.size[0] / 2
    across = np.abs(-s * d[:, 0] + c * d[:, 1]) - body.size[1] / 2
    return np.hypot(np.maximum(along, 0.0), np.maximum(across, 0.0))


def _span(step: int, n: int) -> tuple[slice, slice]:
    """The slices of the cells of a grid row of `n` that have a neighbour `step` (-1, 0, 1) away, and of
    those neighbours."""
    return slice(max(0, -step), n - max(0, step)), slice(max(0, step), n - max(0, -step))


def route_field(scene: Scene, goal: Goal, cells_along: int = CELLS_ALONG) -> RouteField | None:
    """The route field of `goal`'s object in `scene`: its centre keeps its inscribed radius (half its
    narrower side, or its radius) clear of the obstacles and the bounds' edges. None when no free cell lies
    in the goal region."""
    body = _body_of(scene, goal)
    radius = body.size[0] if body.shape == "cylinder" else min(body.size[:2]) / 2
    (x0, x1), (y0, y1) = scene.bounds.x, scene.bounds.y
    cell = max(x1 - x0, y1 - y0) / cells_along
    nx, ny = int((x1 - x0) / cell) + 1, int((y1 - y0) / cell) + 1
    xs, ys = np.meshgrid(x0 + cell * np.arange(nx), y0 + cell * np.arange(ny), indexing="ij")
    points = np.column_stack([xs.ravel(), ys.ravel()])
    clear = np.minimum.reduce([xs - x0, x1 - xs, ys - y0, y1 - ys])  # to the bounds' edges
    for obstacle in scene.obstacles:
        clear = np.minimum(clear, _clearance(points, obstacle).reshape(nx, ny))
    free = clear > radius
    # a step costs its length, up to WALL_COST times more near a wall, so the way keeps to the middle of a
    # passage where there is room (the robot pushing the object needs room beside it too)
    near_wall = np.clip((PREFERRED_CLEARANCE * radius - clear) / ((PREFERRED_CLEARANCE - 1) * radius), 0.0, 1.0)
    step_cost = 1.0 + (WALL_COST - 1.0) * near_wall
    goal_cells = np.flatnonzero(free.ravel() & np.asarray(goal.region.contains(points[:, 0], points[:, 1])))
    if len(goal_cells) == 0:
        return None
    rows, cols, weights = [], [], []
    index = np.arange(nx * ny).reshape(nx, ny)
    for di, dj, length in _STEPS:
        si, ti = _span(di, nx)
        sj, tj = _span(dj, ny)
        both = free[si, sj] & free[ti, tj]
        if di and dj:  # no cutting a corner: both cells beside the diagonal step must be free too
            both &= free[ti, sj] & free[si, tj]
        rows.append(index[si, sj][both])
        cols.append(index[ti, tj][both])
        weights.append(length * cell * (step_cost[si, sj][both] + step_cost[ti, tj][both]) / 2)
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny, nx * ny)
    ).tocsr()
    distance, toward, _ = dijkstra(graph, directed=False, indices=goal_cells, min_only=True, return_predecessors=True)
    distance, toward = distance.reshape(nx, ny), toward.reshape(nx, ny)
    reachable = np.isfinite(distance)
    nearest = ndimage.distance_transform_edt(~reachable, return_distances=False, return_indices=True)
    return RouteField((x0, y0), cell, distance, toward, np.asarray(nearest))


class RouteGuide:
    """Route-guided goal samples for one object goal: the position of the goal's object at the tree node that
    has come nearest the goal along its route (`note` each new node), and points a random distance ahead of
    it (`propose`), up to `reach` (in the units of `RouteField.distance`)."""

    def __init__(self, field: RouteField, object_column: int, reach: float):
        self.field, self.column, self.reach = field, object_column, reach
        self.front: tuple[float, float] | None = None
        self.front_distance = math.inf

    def note(self, config: np.ndarray) -> None:
        """Take in a node's configuration."""
        x, y = float(config[self.column]), float(config[self.column + 1])
        d = self.field.distance_at(x, y)
        if d < self.front_distance:
            self.front, self.front_distance = (x, y), d

    def propose(self, rng: np.random.Generator) -> tuple[float, float] | None:
        """A point along the route ahead of the front, or None when the draw reaches past the goal (the
        sampler then samples the goal region itself)."""
        advance = rng.uniform(0.0, self.reach)
        if self.front is None or advance >= self.front_distance:
            return None
        return self.field.ahead(*self.front, advance)


def detour(scene: Scene, goal: Goal, field: RouteField | None = None, cells_along: int = CELLS_ALONG) -> float:
    """How much longer than the straight line the way of `goal`'s object from its start is: the way's cost
    (`RouteField.distance`, of `field` or of one built on `cells_along` cells) over the distance to the goal
    region's edge. 1 when the object starts in the region, inf when no free cell lies in it."""
    body = _body_of(scene, goal)
    straight = float(goal.region.gap(*body.pose[:2]))
    if straight <= 0.0:
        return 1.0
    field = field if field is not None else route_field(scene, goal, cells_along)
    return math.inf if field is None else field.distance_at(*body.pose[:2]) / straight


def route_guide(scene: Scene, object_column: int, min_detour: float = 0.0) -> RouteGuide | None:
    """The guide of `scene`'s one object goal, whose object's x sits at `object_column` of a configuration;
    None when the scene has not exactly one object goal and no keep-clear region, its goal has no free
    cell, or its object's way from the start is less than `min_detour` times the straight line (`detour`;
    a coarse grid answers first, so that scenes without a detour cost about a millisecond). The start is the
    scene's, whatever configuration a search starts from, so every replan of a scene decides alike."""
    if len(scene.goals) != 1 or scene.keep_clear:
        return None
    goal = scene.goals[0]
    if min_detour > 0 and detour(scene, goal, cells_along=COARSE_CELLS_ALONG) < COARSE_SHARE * min_detour:
        return None
    field = route_field(scene, goal)
    if field is None or detour(scene, goal, field) < min_detour:
        return None
    (x0, x1), (y0, y1) = scene.bounds.x, scene.bounds.y
    return RouteGuide(field, object_column, 0.25 * math.hypot(x1 - x0, y1 - y0))
