"""An interactive viewer of a planned path and its search tree: one self-contained HTML page.

`write_page(scene, path_doc, out, tree=None)` writes a page that opens from `file://` and loads nothing from
anywhere (its Content-Security-Policy forbids every request): the top-down scene as `rearrange.viz` draws it,
a timeline with play/pause and speed, the robot and every object moving, object traces, each action
coloured by type with its parameters on hover, the goal and keep-clear regions, and optionally the search tree of the run
(`rearrange.tree_file`) growing over planning time.

All geometry is computed here and embedded as JSON; the page's JavaScript only interpolates and draws
polygons, polylines and circles. The robot is drawn from its module's own outline and traced point
(`Robot.outline`, `Robot.trace_point`), so this module knows no robot type.

The page draws a list of trajectories: the planned path, or for an execution file (`rearrange execute`) the
executed trajectory first and then each plan it followed as a ghost on the same time axis, with the replans
marked (`rearrange.view_results`). A robustness report adds its success rate and where its worlds failed.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from rearrange.goals import describe_condition
from rearrange.robots import Robot, make_robot
from rearrange.scene import Disk, Region, RigidBody, Scene
from rearrange.tree_file import EDGE_TYPES, SearchTree

__all__ = [
    "ACTION_COLORS",
    "RobotView",
    "ViewPart",
    "action_name",
    "iframe",
    "page_data",
    "page_html",
    "robot_view",
    "write_page",
]

# Action type -> colour, shared by the page and `rearrange.viz.draw_tree`.
ACTION_COLORS = {"random": "#7b3294", "transit": "#f1a340", "push": "#e66101", "none": "#999999"}
DECIMALS = 4  # coordinates in the page: 0.1 mm
TIME_DECIMALS = 3


@dataclass
class ViewPart:
    """One drawn piece of the robot over n configurations: `points` (n, k, 2) in world coordinates, a closed
    polygon or an open polyline, with `width` in screen pixels, `fill` for a filled polygon and `joints`
    for dots at the vertices."""

    name: str
    points: np.ndarray
    closed: bool = False
    width: float = 1.5
    fill: bool = False
    joints: bool = False


@dataclass
class RobotView:
    """The robot drawn over n configurations: its parts and the traced point (n, 2) of each configuration."""

    parts: list[ViewPart]
    point: np.ndarray
    extra: dict = field(default_factory=dict)


def robot_view(scene: Scene, q: np.ndarray, robot: Robot | None = None) -> RobotView:
    """The robot of `scene` drawn at configurations `q` (n, dof) from its own outline
    (`rearrange.robots.Outline`): bodies as filled polygons, arms as polylines with their joints, bars thick."""
    robot = robot or make_robot(scene)
    q = np.asarray(q, float).reshape(len(q), -1)
    outlines = [robot.outline(c) for c in q]
    parts: list[ViewPart] = []
    if outlines:
        first = outlines[0]
        for k in range(len(first.polygons)):
            points = np.stack([o.polygons[k] for o in outlines])
            parts.append(ViewPart(f"body{k}", points, closed=True, width=1.5, fill=True))
        for k in range(len(first.polylines)):
            points = np.stack([o.polylines[k] for o in outlines])
            width = 3.0 if first.joints else 1.5
            parts.append(ViewPart(f"line{k}", points, width=width, joints=first.joints))
        for k in range(len(first.bars)):
            parts.append(ViewPart(f"bar{k}", np.stack([o.bars[k] for o in outlines]), width=5.0))
    point = np.array([robot.trace_point(c) for c in q]).reshape(len(q), 2)
    return RobotView(parts, point)


def _region(kind: str, label: str, region: Region) -> dict:
    if isinstance(region, Disk):
        return {"kind": kind, "label": label, "shape": "circle", "c": list(region.center), "r": region.radius}
    return {"kind": kind, "label": label, "shape": "polygon", "points": [list(c) for c in region.corners()]}


# --- data ----------------------------------------------------------------------------------------------


def _r(a, decimals: int = DECIMALS) -> list:
    """An array as nested lists of rounded floats (-0.0 written as 0)."""
    return (np.round(np.asarray(a, float), decimals) + 0.0).tolist()


def _shape(body: RigidBody, pose: Sequence[float]) -> dict:
    x, y, yaw = (float(v) for v in pose[:3])
    if body.shape == "cylinder":
        return {"shape": "circle", "c": _r([x, y]), "r": round(float(body.size[0]), DECIMALS)}
    return {"shape": "polygon", "points": _r(_box_corners(body, np.array([[x, y, yaw]]))[0].reshape(-1))}


def _box_corners(body: RigidBody, poses: np.ndarray) -> np.ndarray:
    """Corners (n, 4, 2) of a box body at poses (n, 3)."""
    hl, hw = body.size[0] / 2, body.size[1] / 2
    c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
    dx = np.array([hl, -hl, -hl, hl])[None]
    dy = np.array([hw, hw, -hw, -hw])[None]
    return np.stack([poses[:, :1] + c * dx - s * dy, poses[:, 1:2] + s * dx + c * dy], axis=-1)


def _trajectory(scene: Scene, doc: dict, name: str) -> dict | None:
    """One trajectory of the page: times, action index per sample, robot parts, traced point, objects."""
    traj = doc.get("trajectory") or []
    if not traj:
        return None
    q = np.array([s["robot"] for s in traj], float)
    view = robot_view(scene, q)
    objects = []
    for body in scene.objects:
        poses = np.array([s["objects"].get(body.name, body.pose) for s in traj], float)
        item: dict[str, object] = {"name": body.name, "center": _r(poses[:, :2].reshape(-1))}
        if body.shape == "cylinder":
            item |= {"shape": "circle", "r": round(float(body.size[0]), DECIMALS)}
        else:
            item |= {"shape": "polygon", "points": _r(_box_corners(body, poses).reshape(len(poses), -1))}
        objects.append(item)
    return {
        "name": name,
        "t": _r([s.get("t", 0.0) for s in traj], TIME_DECIMALS),
        "action": [int(s.get("action", -1)) for s in traj],
        "robot": [_r(p.points.reshape(len(q), -1)) for p in view.parts],
        "point": _r(view.point.reshape(-1)),
        "objects": objects,
    }


def _tree_data(scene: Scene, tree: SearchTree) -> dict:
    """Robot and goal-object positions of every node and sample, parents, edge types and times."""
    dof = int(tree.meta["dof"])
    target = scene.target_index
    cols = slice(dof + 3 * target, dof + 3 * target + 2)
    node_point = robot_view(scene, tree.configs[:, :dof]).point
    data = {
        "size": tree.size,
        "types": list(EDGE_TYPES),
        "parent": tree.parents.tolist(),
        "type": tree.edge_type.tolist(),
        "extension": tree.extension.tolist(),
        "time": _r(tree.node_times(), TIME_DECIMALS),
        "robot": _r(node_point.reshape(-1)),
        "object": _r(tree.configs[:, cols].reshape(-1)),
        "goalNode": tree.goal_node,
        "planTime": round(float(max(tree.meta.get("plan_time", 0.0), *tree.sample_times[-1:], 0.0)), TIME_DECIMALS),
        "samples": {"time": _r(tree.sample_times, TIME_DECIMALS), "robot": [], "object": []},
    }
    if len(tree.samples):
        data["samples"]["robot"] = _r(robot_view(scene, tree.samples[:, :dof]).point.reshape(-1))
        data["samples"]["object"] = _r(tree.samples[:, cols].reshape(-1))
    return data


def _title(scene: Scene, doc: dict) -> str:
    planner = (doc.get("planner") or {}).get("name", "?")
    plan_time = (doc.get("stats") or {}).get("plan_time")
    outcome = "solved" if doc.get("solved") else "not solved"
    if isinstance(plan_time, (int, float)):
        outcome += f" in {plan_time:.2f} s" if doc.get("solved") else f" after {plan_time:.2f} s"
    return f"{scene.name} \u00b7 {planner} \u00b7 {outcome}"


def _execution_title(scene: Scene, execution: dict) -> str:
    verdict = "every goal condition holds" if execution["goalReached"] else "failed"
    return f"{scene.name} \u00b7 executed in world {execution['world']} \u00b7 {verdict}"


def _extent(scene: Scene, trajectories: list[dict], tree: dict | None) -> list[float]:
    """[x0, x1, y0, y1]: the bounds, grown to hold every robot part (an arm's base stands off the table) and
    the robot's point at every tree node (an arm's hand may reach beyond the table)."""
    (x0, x1), (y0, y1) = scene.bounds.x, scene.bounds.y
    flats = [part for t in trajectories for part in t["robot"]] + ([tree["robot"]] if tree else [])
    for flat in flats:
        a = np.asarray(flat, float).reshape(-1, 2)
        x0, x1 = min(x0, a[:, 0].min()), max(x1, a[:, 0].max())
        y0, y1 = min(y0, a[:, 1].min()), max(y1, a[:, 1].max())
    return [float(v) for v in (x0, x1, y0, y1)]


def _plan_trajectories(scene: Scene, plans: list) -> list[dict]:
    """The plans an execution followed, as ghost trajectories on the executed time axis: each shown from the
    time it took over until the next one did."""
    out = []
    for i, plan in enumerate(plans):
        tr = _trajectory(scene, plan.doc, plan.label)
        if tr is None:
            continue
        tr["t"] = _r(np.asarray(tr["t"]) + plan.start, TIME_DECIMALS)
        until = round(plans[i + 1].start, TIME_DECIMALS) if i + 1 < len(plans) else None
        tr |= {"style": "planned", "window": [round(plan.start, TIME_DECIMALS), until]}
        tr["actions"] = [action_name(a) for a in plan.doc.get("actions") or []]
        out.append(tr)
    return out


def action_name(a: dict) -> str:
    """An action of a path document as a short name: its type, and the object it pushes."""
    return f"{a.get('type', '?')} {a['object']}" if a.get("object") else str(a.get("type", "?"))


def page_data(scene: Scene, doc: dict, tree: SearchTree | None = None, robustness: dict | None = None) -> dict:
    """Everything the page draws, as JSON-able data (geometry in world metres, times in seconds). `doc` is a
    path document or an execution document (`rearrange.execute`: its plans are drawn beside the executed
    trajectory, its replans marked); `robustness` is a robustness report of the path (`rearrange.robustness`)."""
    from rearrange.view_results import execution_data, is_execution, robustness_data

    stats = doc.get("stats") or {}
    executed = is_execution(doc)
    execution, plans = execution_data(scene, doc) if executed else (None, [])
    main = _trajectory(scene, doc, "executed" if executed else "planned")
    trajectories = [main] if main else []
    if not trajectories:  # no path: still show where the robot starts
        start = make_robot(scene).start_config(scene)[None]
        view = robot_view(scene, start)
        trajectories = [
            {
                "name": "start",
                "t": [0.0],
                "action": [-1],
                "robot": [_r(p.points.reshape(1, -1)) for p in view.parts],
                "point": _r(view.point.reshape(-1)),
                "objects": [{"name": o.name, "center": _r(o.pose[:2]), **_shape(o, o.pose)} for o in scene.objects],
            }
        ]
        for o in trajectories[0]["objects"]:  # a single frame: the shape's points are that frame's
            if o["shape"] == "polygon":
                o["points"] = [o["points"]]
    trajectories += _plan_trajectories(scene, plans)
    robot_parts = [
        {"name": p.name, "closed": p.closed, "width": p.width, "fill": p.fill, "joints": p.joints}
        for p in robot_view(scene, make_robot(scene).start_config(scene)[None]).parts
    ]
    actions = []
    for i, a in enumerate(doc.get("actions") or []):
        item = {
            "index": i,
            "type": a.get("type", "?"),
            "start": round(float(a.get("start_time", 0.0)), TIME_DECIMALS),
            "duration": round(float(a.get("duration", 0.0)), TIME_DECIMALS),
            "edge": a.get("edge"),
            "params": a.get("params", {}),
        }
        if a.get("object") is not None:
            item["object"] = a["object"]
        actions.append(item)
    goal_objects = {g.object for g in scene.goals}
    stat_keys = ("plan_time", "iterations", "nodes", "physics_steps", "path_duration")
    tree_data = _tree_data(scene, tree) if tree is not None else None
    extent = _extent(scene, trajectories, tree_data)
    return {
        "title": _execution_title(scene, execution) if execution else _title(scene, doc),
        "scene": {"name": scene.name, "description": scene.description, "extent": extent},
        "bounds": [scene.bounds.x[0], scene.bounds.x[1], scene.bounds.y[0], scene.bounds.y[1]],
        "colors": ACTION_COLORS,
        "obstacles": [{"name": o.name, **_shape(o, o.pose)} for o in scene.obstacles],
        "regions": [_region("goal", f"goal: {describe_condition(g)}", g.region) for g in scene.goals]
        + [_region("keep-clear", describe_condition(k), k.region) for k in scene.keep_clear],
        "objects": [
            {"name": o.name, "target": o.name in goal_objects, "start": _shape(o, o.pose)} for o in scene.objects
        ],
        "robot": {"type": scene.robot.type, "parts": robot_parts},
        "actions": actions,
        "trajectories": trajectories,
        "stats": {k: stats[k] for k in stat_keys if isinstance(stats.get(k), (int, float))},
        "solved": bool(doc.get("solved")),
        "tree": tree_data,
        "execution": execution,
        "robustness": robustness_data(scene, robustness) if robustness is not None else None,
    }


# --- the page ------------------------------------------------------------------------------------------


def _asset(name: str) -> str:
    return (resources.files("rearrange") / "view_assets" / name).read_text(encoding="utf-8")


def _sha256(text: str) -> str:
    return "sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii")


def page_html(scene: Scene, doc: dict, tree: SearchTree | None = None, robustness: dict | None = None) -> str:
    """The self-contained HTML page of `doc` (a path or execution document) on `scene`, with `tree` and the
    robustness report `robustness` overlaid if given."""
    data = page_data(scene, doc, tree, robustness)
    script, style = _asset("viewer.js"), _asset("viewer.css")
    # `<`, `>` and `&` escaped so that no text in the data can end the script element early.
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False)
    payload = payload.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    # Nothing but the page's own script and style may run or load: no request leaves the page.
    csp = f"default-src 'none'; script-src '{_sha256(script)}'; style-src '{_sha256(style)}'; img-src data:"
    fill = {
        "CSP": html.escape(csp, quote=True),
        "TITLE": html.escape(data["title"]),
        "STYLE": style,
        "DATA": payload,
        "SCRIPT": script,
    }
    # one pass, so that a placeholder's text inside the data is never itself replaced
    return re.sub(r"\{\{(CSP|TITLE|STYLE|DATA|SCRIPT)\}\}", lambda m: fill[m.group(1)], _asset("viewer.html"))


def write_page(
    scene: Scene, doc: dict, out: str | os.PathLike, tree: SearchTree | None = None, robustness: dict | None = None
) -> None:
    """Write the viewer page of `doc` to `out`, atomically."""
    from rearrange.path import write_text

    write_text(page_html(scene, doc, tree, robustness), Path(out))


def iframe(page: str, height: int = 720) -> str:
    """HTML that shows a viewer page inline (e.g. in a notebook: `IPython.display.HTML(iframe(page))`)."""
    return (
        f'<iframe srcdoc="{html.escape(page, quote=True)}" width="100%" height="{int(height)}" '
        'style="border:1px solid #ccc" sandbox="allow-scripts"></iframe>'
    )
