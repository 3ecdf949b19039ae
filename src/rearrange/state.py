"""The configuration vector's layout: the robot's joints, then x, y, yaw of every movable object.

Every module that reads or writes a configuration asks a `StateLayout` where a thing sits instead of
computing offsets itself. The MuJoCo model's `qpos` has exactly this layout (`rearrange.world`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["StateLayout"]


@dataclass(frozen=True)
class StateLayout:
    """`dof` robot joints, then (x, y, yaw) for each of `n_objects` objects. Accessors take one
    configuration (size,) or a stack (..., size) and return views where numpy can."""

    dof: int
    n_objects: int

    @property
    def size(self) -> int:
        """Length of a configuration vector."""
        return self.dof + 3 * self.n_objects

    def object_columns(self, i: int) -> slice:
        """Columns of object `i`'s x, y, yaw."""
        return slice(self.dof + 3 * i, self.dof + 3 * i + 3)

    def xy_columns(self, i: int) -> slice:
        """Columns of object `i`'s x, y."""
        return slice(self.dof + 3 * i, self.dof + 3 * i + 2)

    def yaw_column(self, i: int) -> int:
        """Column of object `i`'s yaw."""
        return self.dof + 3 * i + 2

    def robot(self, configs: np.ndarray) -> np.ndarray:
        """The robot's joints."""
        return configs[..., : self.dof]

    def objects(self, configs: np.ndarray) -> np.ndarray:
        """Every object's (x, y, yaw), shape (..., n_objects, 3)."""
        return configs[..., self.dof :].reshape(*configs.shape[:-1], self.n_objects, 3)

    def object_pose(self, configs: np.ndarray, i: int) -> np.ndarray:
        """Object `i`'s (x, y, yaw)."""
        return configs[..., self.object_columns(i)]

    def object_xy(self, configs: np.ndarray, i: int) -> np.ndarray:
        """Object `i`'s (x, y)."""
        return configs[..., self.xy_columns(i)]

    def join(self, robot: np.ndarray, objects: np.ndarray) -> np.ndarray:
        """One configuration from the robot's joints and an (n_objects, 3) array of object poses."""
        return np.concatenate([np.asarray(robot, float), np.asarray(objects, float).reshape(-1)])
