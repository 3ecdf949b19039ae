"""The search tree of a planning run as a compact `.npz` file (`rearrange plan --save-tree TREE.npz`).

Arrays (n nodes, e extensions, m actions, d configuration dimensions):

- `configs` (n, d) float64: each node's configuration (robot joints, then x, y, yaw of every object)
- `parents` (n,) int64: each node's parent; -1 for the root (node 0)
- `extension` (n,) int64: the extension each node came from (an index into `samples`); -1 for the root
- `edge_type` (n,) int8: the kind of the edge into each node, an index into `EDGE_TYPES` (0 for the root):
  "push" if it holds a push, else "transit" if it holds a transit, else "random"
- `action_types` (m,) int8, `action_steps` (m,) int64 and `action_offsets` (n + 1,) int64: every action of
  every edge in node order, node i's being `action_types[action_offsets[i]:action_offsets[i + 1]]`
- `samples` (e, d) float64: the x_rand of each extension
- `sample_times` (e,) float64: the planning time (s) at which each extension ended
- `meta`: a JSON string: format, scene name and sha256, robot type and degrees of freedom, object names,
  the planner's options, whether it solved, the goal node (-1 if none) and the planning time.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import numpy as np

from rearrange.bench.atomic import atomic_write
from rearrange.planner import PlannerOptions, PlanResult, Tree
from rearrange.scene import Scene

__all__ = [
    "EDGE_TYPES",
    "FORMAT",
    "SearchTree",
    "TreeFileError",
    "check_tree_fits",
    "load_tree",
    "save_tree",
    "tree_of_plan",
]

FORMAT = "rearrange-tree/1"
EDGE_TYPES = ("none", "random", "transit", "push")
_CODE = {name: i for i, name in enumerate(EDGE_TYPES)}


class TreeFileError(ValueError):
    """A tree file that cannot be read or does not fit its scene. One line: `file: field: problem`."""


@dataclass(frozen=True)
class SearchTree:
    """The arrays of a tree file (see the module docstring) and its `meta` dict."""

    configs: np.ndarray
    parents: np.ndarray
    extension: np.ndarray
    edge_type: np.ndarray
    action_types: np.ndarray
    action_steps: np.ndarray
    action_offsets: np.ndarray
    samples: np.ndarray
    sample_times: np.ndarray
    meta: dict

    @property
    def size(self) -> int:
        """Number of nodes."""
        return len(self.parents)

    @property
    def goal_node(self) -> int:
        """The node whose goal object lies in the goal region, or -1."""
        return int(self.meta.get("goal_node", -1))

    def node_times(self) -> np.ndarray:
        """Planning time (s) at which each node joined the tree: the end of its extension; 0 for the root."""
        times = np.zeros(self.size)
        grown = self.extension >= 0
        times[grown] = self.sample_times[self.extension[grown]]
        return times

    def edge_type_names(self) -> list[str]:
        """The kind of each node's incoming edge as a name ("none" for the root)."""
        return [EDGE_TYPES[int(c)] for c in self.edge_type]

    def path_to(self, node: int) -> list[int]:
        """Node indices from the root to `node`."""
        chain = []
        while node >= 0:
            chain.append(node)
            node = int(self.parents[node])
        return chain[::-1]


def _edge_kind(types: list[str]) -> str:
    for kind in ("push", "transit", "random"):
        if kind in types:
            return kind
    return "none"


def tree_of_plan(scene: Scene, options: PlannerOptions, result: PlanResult) -> SearchTree:
    """The `SearchTree` of a run of the hybrid RRT (`PlanResult.tree` must be set, as `plan_with` does)."""
    tree: Tree | None = result.tree
    if tree is None:
        raise ValueError(f"planner {options.name!r} keeps no tree of its own to save")
    n = tree.size
    configs = tree.configs[:n].copy()
    types: list[int] = []
    steps: list[int] = []
    offsets = [0]
    kinds = []
    for actions in tree.edges[:n]:
        names = [a.type for a in actions]
        types += [_CODE[t] for t in names]
        steps += [a.steps for a in actions]
        offsets.append(len(types))
        kinds.append(_CODE[_edge_kind(names)])
    goal = -1
    if result.solved and result.edges:
        same = np.flatnonzero((configs == result.edges[-1].config).all(axis=1))
        goal = int(same[-1]) if len(same) else -1
    elif result.solved:
        goal = 0  # the start already satisfies the goal
    dim = configs.shape[1]
    meta = {
        "format": FORMAT,
        "scene": {"name": scene.name, "sha256": scene.sha256},
        "robot": scene.robot.type,
        "dof": dim - 3 * len(scene.objects),
        "objects": scene.object_names(),
        "planner": options.to_json(),
        "solved": bool(result.solved),
        "goal_node": goal,
        "plan_time": float(result.stats.plan_time),
    }
    samples = np.zeros((0, dim)) if result.samples is None else np.asarray(result.samples, float).reshape(-1, dim)
    times = np.zeros(0) if result.sample_times is None else np.asarray(result.sample_times, float)
    return SearchTree(
        configs=configs,
        parents=tree.parents[:n].astype(np.int64),
        extension=tree.extensions[:n].astype(np.int64),
        edge_type=np.array(kinds, np.int8),
        action_types=np.array(types, np.int8),
        action_steps=np.array(steps, np.int64),
        action_offsets=np.array(offsets, np.int64),
        samples=samples,
        sample_times=times,
        meta=meta,
    )


_ARRAYS = (
    "configs",
    "parents",
    "extension",
    "edge_type",
    "action_types",
    "action_steps",
    "action_offsets",
    "samples",
    "sample_times",
)


def save_tree(tree: SearchTree, out: str | os.PathLike) -> None:
    """Write `tree` as a compressed .npz, atomically (nothing half-written is left at `out`)."""
    arrays = {name: getattr(tree, name) for name in _ARRAYS}
    arrays["meta"] = np.array(json.dumps(tree.meta))
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, lambda tmp: np.savez_compressed(tmp, **arrays))


def load_tree(path: str | os.PathLike) -> SearchTree:
    """Read and check a tree file; raises `TreeFileError` with a one-line message naming the field."""
    name = str(path)

    def fail(field: str, problem: str) -> NoReturn:
        raise TreeFileError(f"{name}: {field}: {problem}" if field else f"{name}: {problem}")

    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in (*_ARRAYS, "meta") if k not in data.files]
            if missing:
                fail(missing[0], "missing")
            arrays = {k: data[k] for k in _ARRAYS}
            meta_text = data["meta"]
    except OSError as exc:
        fail("", f"cannot read file ({exc.strerror or exc})")
    except (ValueError, zipfile.BadZipFile, EOFError) as exc:
        fail("", f"not a tree file (.npz) ({exc})")
    try:
        meta = json.loads(str(meta_text))
    except json.JSONDecodeError:
        fail("meta", "not valid JSON")
    _check_meta(meta, fail)
    _check_arrays(arrays, meta, fail)
    return SearchTree(**{k: arrays[k] for k in _ARRAYS}, meta=meta)


def _check_meta(meta: object, fail: Callable[[str, str], NoReturn]) -> None:
    """The `meta` object's format and the types of its fields."""
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        fail("meta.format", f"must be {FORMAT!r}")
    for key, kind in (("scene", dict), ("robot", str), ("dof", int), ("objects", list), ("goal_node", int)):
        if not isinstance(meta.get(key), kind) or isinstance(meta.get(key), bool):
            fail(f"meta.{key}", f"must be a {kind.__name__}")
    if not isinstance(meta["scene"].get("sha256"), str):
        fail("meta.scene.sha256", "must be a string")


def _check_arrays(arrays: dict[str, np.ndarray], meta: dict, fail: Callable[[str, str], NoReturn]) -> None:
    """The arrays' shapes, types and values, against each other and `meta` (the tree's links, codes and
    offsets, and its goal node)."""
    configs, samples = arrays["configs"], arrays["samples"]
    if configs.ndim != 2 or len(configs) < 1 or configs.dtype.kind != "f":
        fail("configs", "must be a non-empty 2-D float array")
    n, dim = configs.shape
    if dim != meta["dof"] + 3 * len(meta["objects"]):
        fail("configs", f"has {dim} columns, expected dof + 3 per object = {meta['dof'] + 3 * len(meta['objects'])}")
    if samples.ndim != 2 or samples.shape[1] != dim or samples.dtype.kind != "f":
        fail("samples", f"must be a float array of {dim} columns")
    e = len(samples)
    for key, length in (
        ("parents", n),
        ("extension", n),
        ("edge_type", n),
        ("action_offsets", n + 1),
        ("sample_times", e),
    ):
        a = arrays[key]
        if a.shape != (length,):
            fail(key, f"must have shape ({length},), has {a.shape}")
    for key in ("parents", "extension", "edge_type", "action_types", "action_steps", "action_offsets"):
        if arrays[key].dtype.kind not in "iu":
            fail(key, "must be an integer array")
    if not (np.isfinite(configs).all() and np.isfinite(samples).all() and np.isfinite(arrays["sample_times"]).all()):
        fail("configs", "holds a value that is not finite")
    index = np.arange(n)
    parents, ext = arrays["parents"], arrays["extension"]
    if parents[0] != -1 or (n > 1 and not ((parents[1:] >= 0) & (parents[1:] < index[1:])).all()):
        fail("parents", "the root must have parent -1 and every other node an earlier node")
    if ext[0] != -1 or (n > 1 and not ((ext[1:] >= 0) & (ext[1:] < e)).all()) or (np.diff(ext) < 0).any():
        fail("extension", f"must count up from -1 (the root) within the {e} extensions")
    if ((arrays["edge_type"] < 0) | (arrays["edge_type"] >= len(EDGE_TYPES))).any():
        fail("edge_type", f"codes must be in 0..{len(EDGE_TYPES) - 1}")
    offsets, types = arrays["action_offsets"], arrays["action_types"]
    if (
        offsets[0] != 0
        or (np.diff(offsets) < 0).any()
        or offsets[-1] != len(types)
        or len(arrays["action_steps"]) != len(types)
    ):
        fail("action_offsets", "must count up from 0 to the number of actions")
    if ((types < 1) | (types >= len(EDGE_TYPES))).any():
        fail("action_types", f"codes must be in 1..{len(EDGE_TYPES) - 1}")
    if not -1 <= meta["goal_node"] < n:
        fail("meta.goal_node", f"must be -1 or a node index below {n}")


def check_tree_fits(tree: SearchTree, scene: Scene, source: str) -> None:
    """Raise `TreeFileError` unless `tree` was grown on `scene` (the same file, by sha256)."""
    if tree.meta["scene"]["sha256"] != scene.sha256:
        raise TreeFileError(
            f"{source}: meta.scene.sha256: the tree was grown on another scene file than {scene.name!r}'s"
        )
    if tree.meta["robot"] != scene.robot.type or tree.meta["objects"] != scene.object_names():
        raise TreeFileError(f"{source}: meta.objects: the tree's robot and objects are not those of {scene.name!r}")
