"""Planned paths: re-simulation in a fresh world, and the JSON file format.

A path is a list of edges (each a short sequence of actions); re-simulating it means rolling every edge
out from where the previous one settled, exactly as the planner did. `replay` does that in a new World and
says whether every step was valid and every goal condition holds at the end.

JSON top-level keys: `format`, `solved`, `scene` (name, path, sha256), `planner` (its options), `stats`,
`goal` (each goal condition and whether it holds at the end of the replay),
`actions` (type, object, params, steps, duration, edge, start_time, end_state) and `trajectory` (samples
`{"t", "robot", "objects", "action"}` at `TRAJECTORY_RATE` Hz or more).

A scene given as a file is stored by `write_path` relative to the path file (and as an absolute path, under
`scene.absolute_path`), so that `scene_of_document` finds it from any working directory; a bundled scene
by its name.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from rearrange.goals import GoalTest, describe_condition
from rearrange.loader import load_scene
from rearrange.planner import Edge
from rearrange.robots import Action, Robot, make_robot
from rearrange.scene import Scene, SceneError
from rearrange.state import StateLayout
from rearrange.world import PhysicsOptions, World, physics_for

__all__ = [
    "TRAJECTORY_RATE",
    "PathFormatError",
    "Replay",
    "edges_from_document",
    "path_document",
    "physics_of_document",
    "read_json_object",
    "read_path",
    "replay",
    "scene_of_document",
    "write_path",
    "write_text",
]

FORMAT = "rearrange-path/1"
TRAJECTORY_RATE = 20.0  # Hz


class PathFormatError(ValueError):
    """A path file that cannot be read or does not match its scene. One line: `file: field: problem`."""


@dataclass
class Replay:
    """Outcome of re-simulating a path: per-step configurations and where each action ends."""

    valid: bool
    reached_goal: bool
    problem: str  # empty when valid and at the goal
    configs: np.ndarray  # (steps + 1, nq), the start first
    action_of_step: np.ndarray  # (steps + 1,), index of the action each configuration belongs to
    action_end_step: list[int]
    edge_ends: list[np.ndarray]
    timestep: float
    layout: StateLayout  # of each row of `configs`

    def conditions(self, scene: Scene) -> list[dict]:
        """Each goal condition of `scene` and whether it holds at the end of the replay."""
        test = GoalTest(scene, self.layout)
        held = test.per_condition(self.configs[-1])
        return [{"condition": describe_condition(c), "holds": bool(h)} for c, h in zip(test.conditions, held)]


def replay(
    scene: Scene,
    start: np.ndarray,
    edges: list[list[Action]],
    physics: PhysicsOptions | None = None,
    robot: Robot | None = None,
) -> Replay:
    """Re-simulate `edges` from `start` in a fresh World (with `robot`, or one built for the scene); valid
    only if no step is invalid."""
    physics = physics or physics_for(scene)
    robot = robot or make_robot(scene, physics.timestep)
    configs = [np.asarray(start, float)[None]]
    owner = [np.array([0])]
    ends: list[int] = []
    edge_ends: list[np.ndarray] = []
    current = np.asarray(start, float)
    problem = ""
    action_index = 0
    steps_so_far = 0
    layout = StateLayout(robot.dof, len(scene.objects))
    with World(scene, robot, physics) as world:
        for e, actions in enumerate(edges):
            controls = robot.controls(list(actions), layout.robot(current))
            out = world.simulate(current[None], [controls])
            if not out.ok[0] or out.valid_steps[0] < len(controls):
                step = int(out.valid_steps[0])
                problem = f"edge {e}: invalid at step {step} ({world.reason_names[int(out.reason[0])]})"
                break
            qpos = out.qpos[0]
            configs.append(qpos)
            mark = np.empty(len(qpos), dtype=int)
            pos = 0
            for a in actions:
                mark[pos : pos + a.steps] = action_index
                pos += a.steps
                ends.append(steps_so_far + pos)
                action_index += 1
            mark[pos:] = action_index - 1  # the settle belongs to the edge's last action
            ends[-1] = steps_so_far + len(qpos)
            owner.append(mark)
            steps_so_far += len(qpos)
            current = out.end[0]
            edge_ends.append(current.copy())
    all_configs = np.concatenate(configs)
    test = GoalTest(scene, layout)
    held = test.per_condition(all_configs[-1])
    valid = not problem
    reached = valid and bool(held.all())
    if valid and not reached:
        failed = [describe_condition(c) for c, h in zip(test.conditions, held) if not h]
        problem = "goal conditions not met at the end: " + "; ".join(failed)
    return Replay(
        valid, reached, problem, all_configs, np.concatenate(owner), ends, edge_ends, physics.timestep, layout
    )


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _pose_json(robot: Robot, config: np.ndarray, scene: Scene) -> tuple[list[float], dict[str, list[float]]]:
    layout = StateLayout(robot.dof, len(scene.objects))
    q = [float(v) for v in layout.robot(config)]
    for d in robot.angle_dims:
        q[d] = _wrap(q[d])
    objects = {}
    for i, o in enumerate(scene.objects):
        x, y, yaw = layout.object_pose(config, i)
        objects[o.name] = [float(x), float(y), _wrap(float(yaw))]
    return q, objects


def path_document(
    scene: Scene,
    planner: dict,
    stats: dict,
    solved: bool,
    edges: list[Edge],
    result: Replay | None,
    robot: Robot | None = None,
) -> dict:
    """The JSON document of a planning run (edges and replay may be empty when unsolved); `robot` is the
    scene's robot (built if not given)."""
    robot = robot or make_robot(scene, result.timestep if result else physics_for(scene).timestep)
    dt = robot.timestep
    actions = []
    trajectory = []
    if result is not None and edges:
        start_step = 0
        k = 0
        for e, edge in enumerate(edges):
            for a in edge.actions:
                end_step = result.action_end_step[k]
                q, objs = _pose_json(robot, result.configs[end_step], scene)
                item = {
                    "type": a.type,
                    "params": a.params,
                    "steps": a.steps,
                    "duration": a.steps * dt,
                    "edge": e,
                    "start_time": start_step * dt,
                    "end_state": {"robot": q, "objects": objs},
                }
                if a.object is not None:
                    item["object"] = a.object
                actions.append(item)
                start_step = end_step
                k += 1
        stride = max(1, int(round(1.0 / (TRAJECTORY_RATE * dt))))
        samples = list(range(0, len(result.configs), stride))
        if samples[-1] != len(result.configs) - 1:
            samples.append(len(result.configs) - 1)
        for s in samples:
            q, objs = _pose_json(robot, result.configs[s], scene)
            trajectory.append({"t": s * dt, "robot": q, "objects": objs, "action": int(result.action_of_step[s])})
    goal = result.conditions(scene) if result is not None else []
    return {
        "format": FORMAT,
        "solved": solved,
        "scene": {"name": scene.name, "path": scene.source, "sha256": scene.sha256},
        "planner": planner,
        "stats": stats,
        "goal": goal,
        "actions": actions,
        "trajectory": trajectory,
    }


def write_path(document: dict, out: str | Path) -> None:
    """Write the JSON atomically (a temporary file renamed into place), so no half-written file is left.

    A scene file named in `document` is stored relative to `out`'s folder (and absolute as a fallback), so the
    path file works from any working directory."""
    write_text(json.dumps(_portable(document, Path(out)), indent=1) + "\n", out)


def _portable(document: dict, out: Path) -> dict:
    """`document` with `scene.path` relative to the folder of `out`, if it names an existing scene file."""
    ref = document.get("scene")
    if not isinstance(ref, dict) or not isinstance(ref.get("path"), str) or not Path(ref["path"]).is_file():
        return document  # a bundled scene's name, or a scene built in memory
    scene_file = Path(ref["path"]).resolve()
    try:
        relative = Path(os.path.relpath(scene_file, out.resolve().parent)).as_posix()
    except ValueError:  # on another drive: only the absolute path can reach it
        relative = scene_file.as_posix()
    return {**document, "scene": {**ref, "path": relative, "absolute_path": scene_file.as_posix()}}


def scene_of_document(doc: dict, source: str | Path, override: str | None = None) -> Scene:
    """The scene a path document (read from the file `source`) was planned on, checked by sha256.

    `override` (`--scene FILE`) names the scene file instead, for a scene that has moved. Otherwise
    `scene.path` is looked up relative to the path file's folder, then as given (absolute, or relative to the
    working directory as older path files stored it), then `scene.absolute_path`, then as a bundled scene.
    """
    ref = doc["scene"]

    def checked(scene: Scene, where: str) -> Scene:
        if scene.sha256 != ref["sha256"]:
            raise PathFormatError(
                f"{source}: scene.sha256: scene file {where} has changed since this path was planned"
                + ("" if override is not None else " (give the original with --scene FILE)")
            )
        return scene

    if override is not None:
        return checked(load_scene(override), override)
    stored = Path(ref["path"])
    candidates = [] if stored.is_absolute() else [Path(source).parent / stored]
    candidates.append(stored)
    if isinstance(ref.get("absolute_path"), str):
        candidates.append(Path(ref["absolute_path"]))
    for c in candidates:
        if c.is_file():
            return checked(load_scene(str(c)), str(c))
    for name in (ref["path"], ref["name"]):
        try:
            scene = load_scene(name)  # a bundled scene's name
        except SceneError:
            continue
        return checked(scene, name)
    raise PathFormatError(
        f"{source}: scene.path: cannot find the scene {ref['path']!r} (beside the path file, in the working "
        f"directory, nor a bundled {ref['name']!r}); give it with --scene FILE"
    )


def physics_of_document(doc: dict, source: str | Path) -> PhysicsOptions:
    """The physics settings a path document (read from the file `source`) was planned with, which its replay
    needs (island sleeping, the time step, ...); `PhysicsOptions`' defaults for any the file does not name.
    `PathFormatError` names a setting of the wrong kind."""
    settings = doc["planner"].get("physics", {})
    if not isinstance(settings, dict):
        settings = {}
    given = {}
    for f in fields(PhysicsOptions):
        if f.name not in settings:
            continue
        value, kind = settings[f.name], type(f.default)
        number = kind is float and isinstance(value, int) and not isinstance(value, bool)
        if not (number or type(value) is kind):
            expected = {bool: "true or false", int: "a whole number", float: "a number"}[kind]
            raise PathFormatError(f"{source}: planner.physics.{f.name}: must be {expected}, got {value!r}")
        given[f.name] = value
    return PhysicsOptions(**given)


def write_text(text: str, out: str | Path) -> None:
    """Write a text file atomically (a temporary file renamed into place)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600; give the file the usual permissions
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_json_object(path: str | Path) -> dict:
    """Load a JSON file whose top level is an object; raises PathFormatError with a one-line message."""
    name = str(path)
    try:
        doc = json.loads(Path(path).read_text())
    except OSError as exc:
        raise PathFormatError(f"{name}: cannot read file ({exc.strerror})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PathFormatError(f"{name}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise PathFormatError(f"{name}: top level must be a JSON object")
    return doc


def read_path(path: str | Path) -> dict:
    """Load and shape-check a path JSON file; raises PathFormatError with a one-line message."""
    name = str(path)
    doc = read_json_object(path)
    for key, kind in (
        ("solved", bool),
        ("scene", dict),
        ("planner", dict),
        ("stats", dict),
        ("actions", list),
        ("trajectory", list),
    ):
        if key not in doc:
            raise PathFormatError(f"{name}: {key}: missing")
        if not isinstance(doc[key], kind):
            raise PathFormatError(f"{name}: {key}: must be a {kind.__name__}")
    for key in ("name", "path", "sha256"):
        if not isinstance(doc["scene"].get(key), str):
            raise PathFormatError(f"{name}: scene.{key}: must be a string")
    return doc


def edges_from_document(
    doc: dict, scene: Scene, source: str = "path", robot: Robot | None = None
) -> list[list[Action]]:
    """The edges (action sequences) of a path document, checked against `scene` and its robot."""
    names = set(scene.object_names())
    robot = robot or make_robot(scene, physics_for(scene).timestep)
    edges: list[list[Action]] = []
    for i, a in enumerate(doc["actions"]):
        where = f"{source}: actions[{i}]"
        if not isinstance(a, dict):
            raise PathFormatError(f"{where}: must be an object")
        if a.get("type") not in ("random", "transit", "push"):
            raise PathFormatError(f"{where}.type: must be random, transit or push")
        steps, edge = a.get("steps"), a.get("edge")
        if not isinstance(steps, int) or isinstance(steps, bool) or steps < 1:
            raise PathFormatError(f"{where}.steps: must be a positive integer")
        if not isinstance(edge, int) or isinstance(edge, bool) or edge not in (len(edges) - 1, len(edges)):
            raise PathFormatError(f"{where}.edge: must count up from 0")
        if not isinstance(a.get("params"), dict):
            raise PathFormatError(f"{where}.params: must be an object")
        if a["type"] == "push" and a.get("object") not in names:
            raise PathFormatError(f"{where}.object: {a.get('object')!r} is not an object of scene {scene.name!r}")
        if not robot.params_valid(a["type"], a["params"]):
            raise PathFormatError(f"{where}.params: wrong or missing control parameters for a {a['type']} action")
        if edge == len(edges):
            edges.append([])
        edges[-1].append(Action(a["type"], dict(a["params"]), steps, a.get("object")))
    return edges
