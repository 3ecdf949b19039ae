"""The RRT's tree of configurations and the metric its nearest-neighbour queries use."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from rearrange.options import MetricWeights
from rearrange.robots import Action, Robot
from rearrange.state import StateLayout

__all__ = ["Tree", "make_embedding"]


class Tree:
    """RRT nodes in growing numpy arrays, with an exact nearest-neighbour query.

    Up to `KD_TREE_AFTER` nodes the query is one vectorised pass over all nodes; beyond, the nodes up to
    the last rebuild sit in a scipy cKDTree (rebuilt whenever a tenth more nodes have come) and only the
    newer ones are scanned, so a query stays fast at 100,000 nodes (BENCHMARKS.md, "Nearest neighbour").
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
        self.extensions = np.empty(capacity, dtype=np.int64)  # the extension each node came from (root: -1)
        self.edges: list[tuple[Action, ...]] = []
        self.size = 0

    def add(self, config: np.ndarray, parent: int, actions: tuple[Action, ...], extension: int = -1) -> int:
        """Append a node reached from `parent` by `actions` in extension number `extension`; returns its
        index."""
        if self.size == len(self.configs):
            self._grow()
        i = self.size
        self.configs[i] = config
        self.points[i] = self._embed(config[None])[0]
        self.sqnorms[i] = self.points[i] @ self.points[i]
        self.parents[i] = parent
        self.extensions[i] = extension
        self.edges.append(actions)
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
        assert self._kd is not None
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
        for name in ("configs", "points", "sqnorms", "parents", "extensions"):
            old = getattr(self, name)
            new = np.empty((2 * len(old),) + old.shape[1:], dtype=old.dtype)
            new[: len(old)] = old
            setattr(self, name, new)


def make_embedding(
    robot: Robot,
    n_objects: int,
    targets: int | Sequence[int],
    weights: MetricWeights,
    heading_targets: Sequence[int] = (),
) -> Callable[[np.ndarray], np.ndarray]:
    """The metric embedding for `MetricWeights` (see there) as a function of configuration arrays: the
    objects in `targets` (those the goal conditions name) weigh `weights.target`, and the headings of those
    in `heading_targets` (with a heading goal) `weights.target` too."""
    dof = robot.dof
    layout = StateLayout(dof, n_objects)
    linear_dims = [d for d in range(dof) if d not in robot.angle_dims]
    angle_dims = list(robot.angle_dims)
    object_scale = np.full(n_objects, weights.objects)
    heading_scale = np.full(n_objects, weights.object_heading)
    if n_objects:
        object_scale[np.atleast_1d(np.asarray(targets, int))] = weights.target
        heading_scale[np.asarray(heading_targets, int)] = weights.target

    def embed(configs: np.ndarray) -> np.ndarray:
        robot_q = layout.robot(configs)
        objects = layout.objects(configs)
        parts = [weights.robot * robot_q[:, linear_dims]]
        if angle_dims:
            parts += [
                weights.robot_heading * np.cos(robot_q[:, angle_dims]),
                weights.robot_heading * np.sin(robot_q[:, angle_dims]),
            ]
        parts += [
            (objects[:, :, :2] * object_scale[None, :, None]).reshape(len(configs), -1),
            heading_scale * np.cos(objects[:, :, 2]),
            heading_scale * np.sin(objects[:, :, 2]),
        ]
        return np.concatenate(parts, axis=1)

    return embed
