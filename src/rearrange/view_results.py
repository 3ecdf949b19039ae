"""What the viewer shows of an execution (`rearrange execute`) and of a robustness report (`rearrange
robustness`), checked and turned into the page's data.

An execution file is a path file of the executed trajectory with an `execution` object (`rearrange.execute`):
the page draws the executed trajectory, each plan it followed (the first, and every replan's from the moment
it took over) as a ghost beside it, every replan where and when it happened and why, and the verdict. A
robustness report gives the success rate with its interval and, for each failed world, where it failed: the
robot's position at an invalid step, or where the goal objects ended when a goal condition did not hold.

Every check raises `PathFormatError` with one line naming the file and the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rearrange.execute import FORMAT as EXECUTION_FORMAT
from rearrange.path import PathFormatError
from rearrange.robots import Robot, finite_number, make_robot
from rearrange.robustness import FORMAT as ROBUSTNESS_FORMAT
from rearrange.scene import Scene
from rearrange.view import action_name, robot_view
from rearrange.watch import stop_cause

__all__ = ["PlanPiece", "check_execution", "check_robustness", "execution_data", "is_execution", "robustness_data"]


@dataclass
class PlanPiece:
    """One plan the execution followed: its label, the executed time it took over at, and its path (actions and
    predicted trajectory, times from 0)."""

    label: str
    start: float
    doc: dict


def is_execution(doc: dict) -> bool:
    """Whether a document read as a path file is an execution file."""
    return doc.get("format") == EXECUTION_FORMAT or "execution" in doc


def _integer(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _need(ok: bool, source: str, field: str, problem: str) -> None:
    if not ok:
        raise PathFormatError(f"{source}: {field}: {problem}")


def _check_poses(objects, source: str, field: str, scene: Scene) -> None:
    """Objects' poses by name, as a path file and a robustness report store them: {name: [x, y, yaw]}."""
    _need(isinstance(objects, dict), source, field, "must be an object")
    names = set(scene.object_names())
    for name, pose in objects.items():
        _need(name in names, source, field, f"{name!r} is not an object of scene {scene.name!r}")
        ok = isinstance(pose, list) and len(pose) == 3 and all(map(finite_number, pose))
        _need(ok, source, f"{field}.{name}", "must be [x, y, yaw]")


def _check_trajectory(traj, source: str, field: str, scene: Scene, robot: Robot) -> None:
    _need(isinstance(traj, list), source, field, "must be a list")
    for i, s in enumerate(traj):
        where = f"{field}[{i}]"
        _need(isinstance(s, dict), source, where, "must be an object")
        _need(finite_number(s.get("t")), source, f"{where}.t", "must be a number")
        q = s.get("robot")
        _need(
            isinstance(q, list) and len(q) == robot.dof and all(map(finite_number, q)),
            source,
            f"{where}.robot",
            f"must be {robot.dof} numbers (the robot of scene {scene.name!r})",
        )
        _check_poses(s.get("objects"), source, f"{where}.objects", scene)


def _check_plan(plan, source: str, field: str, scene: Scene, robot: Robot) -> None:
    if plan is None:
        return
    _need(isinstance(plan, dict), source, field, "must be an object")
    _need(isinstance(plan.get("actions"), list), source, f"{field}.actions", "must be a list")
    _check_trajectory(plan.get("trajectory"), source, f"{field}.trajectory", scene, robot)


def check_execution(doc: dict, scene: Scene, source: str) -> None:
    """Check the `execution` object of an execution file (read by `read_path`, its scene already checked)."""
    robot = make_robot(scene)
    info: Any = doc.get("execution")
    _need(isinstance(info, dict), source, "execution", "missing or not an object (not written by `rearrange execute`)")
    for key, ok, kind in (
        ("goal_reached", isinstance(info.get("goal_reached"), bool), "true or false"),
        ("replan", isinstance(info.get("replan"), bool), "true or false"),
        ("failure", isinstance(info.get("failure"), str), "a string"),
        ("tolerance", finite_number(info.get("tolerance")), "a number"),
        ("edges_executed", _integer(info.get("edges_executed")) and info["edges_executed"] >= 0, "a count"),
        ("replans", isinstance(info.get("replans"), list), "a list"),
        ("world", isinstance(info.get("world"), dict) and _integer(info["world"].get("seed")), "an object with a seed"),
    ):
        _need(ok, source, f"execution.{key}", f"must be {kind}")
    edges = len({a.get("edge") for a in doc["actions"] if isinstance(a, dict)})
    _need(
        edges == info["edges_executed"],
        source,
        "execution.edges_executed",
        f"{info['edges_executed']}, but the actions hold {edges} edges",
    )
    _check_trajectory(doc["trajectory"], source, "trajectory", scene, robot)
    initial = info.get("initial_plan")
    if initial is not None:
        _need(isinstance(initial, dict), source, "execution.initial_plan", "must be an object")
        _check_plan(initial.get("path"), source, "execution.initial_plan.path", scene, robot)
    for i, r in enumerate(info["replans"]):
        where = f"execution.replans[{i}]"
        _need(isinstance(r, dict), source, where, "must be an object")
        b = r.get("before_edge")
        _need(
            _integer(b) and 0 <= b <= info["edges_executed"],
            source,
            f"{where}.before_edge",
            f"must be an edge count from 0 to {info['edges_executed']}",
        )
        _need(finite_number(r.get("drift")) and r["drift"] >= 0, source, f"{where}.drift", "must be a distance (m)")
        _need(isinstance(r.get("reason"), str), source, f"{where}.reason", "must be a string")
        _need(isinstance(r.get("solved"), bool), source, f"{where}.solved", "must be true or false")
        _check_plan(r.get("path"), source, f"{where}.path", scene, robot)


def _edge_start(doc: dict, edge: int) -> tuple[float, list[float] | None]:
    """The executed time and robot configuration at the start of executed edge `edge` (past the last edge:
    the end of the executed trajectory)."""
    actions, traj = doc["actions"], doc["trajectory"]
    if not traj:
        return 0.0, None
    if edge == 0:
        return float(traj[0]["t"]), traj[0]["robot"]
    first = next((a for a in actions if a.get("edge") == edge), None)
    t = float(first.get("start_time", 0.0)) if first is not None else float(traj[-1]["t"])
    before = [a for a in actions if a.get("edge") == edge - 1]
    state = before[-1].get("end_state") if before else None
    q = state.get("robot") if isinstance(state, dict) else None
    return t, q if isinstance(q, list) else None


def _point(scene: Scene, robot: Robot, q) -> list[float] | None:
    if not q or len(q) != robot.dof:
        return None
    p = robot_view(scene, np.array([q], float), robot).point[0]
    return [round(float(p[0]), 4), round(float(p[1]), 4)]


def execution_data(scene: Scene, doc: dict) -> tuple[dict, list[PlanPiece]]:
    """The page's `execution` object (verdict, replans with when, where and why, the failure point) and the
    plans followed, each from the executed time it took over."""
    info = doc["execution"]
    robot = make_robot(scene)
    tolerance = float(info["tolerance"])
    plans: list[PlanPiece] = []
    initial = (info.get("initial_plan") or {}).get("path")
    if initial and initial.get("trajectory"):
        plans.append(PlanPiece("first plan", 0.0, initial))
    replans = []
    for n, r in enumerate(info["replans"], start=1):
        t, q = _edge_start(doc, r["before_edge"])
        reason = r["reason"]
        ran_out = reason.startswith("the plan is done")
        stop = r.get("stop")  # the stop (of a watched edge, or of a blocked robot) this replan follows
        stopped = isinstance(stop, dict) and not ran_out
        if ran_out:
            why = "the plan ran out"
        elif stopped:
            why = f"edge {stop['edge']} stopped, {stop_cause(stop)}"
            reason = reason.partition("; ")[2]
        else:
            why = f"drift {r['drift']:.3f} m over the tolerance {tolerance:g} m"
        edges = r.get("edges", 0)
        outcome = (
            f"solved, {edges} edge{'' if edges == 1 else 's'}" if r["solved"] else "not solved: the old plan goes on"
        )
        if finite_number(r.get("plan_time")):
            outcome += f", {r['plan_time']:.2f} s"
        replans.append(
            {
                "n": n,
                "time": round(t, 3),
                "point": _point(scene, robot, q),
                "beforeEdge": r["before_edge"],
                "kind": "ran-out" if ran_out else "stopped" if stopped else "drift",
                "why": why,
                "reason": reason,
                "solved": r["solved"],
                "text": f"replan {n} at t = {t:.2f} s, before edge {r['before_edge']}: {why}"
                + (f" ({reason})" if not ran_out and reason else "")
                + f"; {outcome}",
            }
        )
        path = r.get("path")
        if r["solved"] and path and path.get("trajectory"):
            plans.append(PlanPiece(f"plan of replan {n}", t, path))
    failure = info["failure"]
    failure_mark = None
    traj = doc["trajectory"]
    if failure.startswith("edge") and traj:  # an invalid step ended the execution where the trajectory ends
        failure_mark = {"time": round(float(traj[-1]["t"]), 3), "point": _point(scene, robot, traj[-1]["robot"])}
    world = info["world"]
    data = {
        "world": world["seed"],
        "replan": info["replan"],
        "tolerance": tolerance,
        "goalReached": info["goal_reached"],
        "failure": failure,
        "edgesExecuted": info["edges_executed"],
        "planTime": info.get("plan_time") if finite_number(info.get("plan_time")) else None,
        "startProblem": world.get("start_problem") or "",
        "replans": replans,
        "failureMark": failure_mark,
    }
    return data, plans


def check_robustness(report: dict, scene: Scene, doc: dict, source: str, path_source: str) -> None:
    """Check a robustness report against the scene and the path document it is shown with."""
    _need(
        report.get("format") == ROBUSTNESS_FORMAT,
        source,
        "format",
        f"must be {ROBUSTNESS_FORMAT!r} (a report written by `rearrange robustness --out`)",
    )
    ref: Any = report.get("scene")
    _need(isinstance(ref, dict) and isinstance(ref.get("sha256"), str), source, "scene.sha256", "must be a string")
    _need(
        ref["sha256"] == scene.sha256,
        source,
        "scene.sha256",
        f"the report is of another scene than {path_source} ({ref.get('name')!r}, or a changed scene file)",
    )
    for key in ("trials", "valid_worlds", "successes", "invalid_starts"):
        _need(_integer(report.get(key)) and report[key] >= 0, source, key, "must be a count")
    _need(
        report["successes"] <= report["valid_worlds"] <= report["trials"], source, "successes", "more than the worlds"
    )
    _need(finite_number(report.get("success_rate")), source, "success_rate", "must be a number")
    iv = report.get("interval")
    _need(
        isinstance(iv, list) and len(iv) == 2 and all(map(finite_number, iv)) and 0 <= iv[0] <= iv[1] <= 1,
        source,
        "interval",
        "must be [low, high] within [0, 1]",
    )
    worlds: Any = report.get("worlds")
    _need(isinstance(worlds, list), source, "worlds", "must be a list")
    actions = doc["actions"]
    for i, w in enumerate(worlds):
        where = f"worlds[{i}]"
        _need(isinstance(w, dict), source, where, "must be an object")
        _need(_integer(w.get("world")), source, f"{where}.world", "must be an integer")
        _need(isinstance(w.get("success"), bool), source, f"{where}.success", "must be true or false")
        if w.get("failure") == "invalid":
            a = w.get("action")
            _need(
                _integer(a) and 0 <= a < len(actions),
                source,
                f"{where}.action",
                f"must be an action of {path_source} (0 to {len(actions) - 1})",
            )
            _need(
                w.get("action_type") == action_name(actions[a]),
                source,
                f"{where}.action_type",
                f"{w.get('action_type')!r}, but action {a} of {path_source} is a {action_name(actions[a])}: "
                "the report is of another path",
            )
            p = w.get("where")
            _need(
                isinstance(p, list) and len(p) == 2 and all(map(finite_number, p)),
                source,
                f"{where}.where",
                "must be [x, y]",
            )
            _need(finite_number(w.get("time")), source, f"{where}.time", "must be a number")
        _check_poses(w.get("objects", {}), source, f"{where}.objects", scene)


def robustness_data(scene: Scene, report: dict) -> dict:
    """The page's `robustness` object: the rate, its interval, what failed, and where each failed world failed
    (the robot at an invalid step; the goal objects' ends when a goal condition does not hold)."""
    goal_objects = sorted({g.object for g in scene.goals})
    marks = []
    for w in report["worlds"]:
        if w.get("failure") == "invalid":
            text = (
                f"world {w['world']}: invalid ({w.get('reason', '?')}) in action {w['action']} "
                f"({w.get('action_type', '?')}) at t = {w['time']:.2f} s"
            )
            marks.append(
                {"kind": "invalid", "point": [round(float(v), 4) for v in w["where"]], "time": w["time"], "text": text}
            )
        elif w.get("failure") == "goal":
            gap = w.get("gap")
            text = f"world {w['world']}: {w.get('condition', 'a goal condition')} does not hold" + (
                f" ({gap:.3f} m short)" if finite_number(gap) else ""
            )
            for name in goal_objects:
                pose = (w.get("objects") or {}).get(name)
                if pose is not None:
                    marks.append(
                        {
                            "kind": "goal",
                            "point": [round(float(v), 4) for v in pose[:2]],
                            "text": f"{text}: {name} ended here",
                        }
                    )
    nominal = report.get("nominal") or {}
    by_what = (report.get("failures") or {}).get("by_what") or {}
    return {
        "trials": report["trials"],
        "valid": report["valid_worlds"],
        "invalidStarts": report["invalid_starts"],
        "successes": report["successes"],
        "rate": report["success_rate"],
        "interval": report["interval"],
        "seed": report.get("seed"),
        "nominal": "" if nominal.get("success", True) else str(nominal.get("problem", "")),
        "byWhat": {str(k): v for k, v in by_what.items() if _integer(v)},
        "marks": marks,
    }
