"""The shortcutter: shortened paths stay solutions (fresh-world replay, bit for bit), never cost more, lose
useless motion, honour their budget; `plan --shortcut`, `rearrange shortcut` and the benchmark's records."""

from __future__ import annotations

import json
import math
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest

from conftest import interrupt_once_shown, krex_scene, run_cli, scene_toml
from rearrange.path import edges_from_document, path_document, replay, write_path
from rearrange.robots import Action, make_robot, start_configuration
from rearrange.shortcut import ShortcutOptions, path_cost, shortcut
from rearrange.world import World, physics_for

SCENE = krex_scene()  # the car at (2, 5) facing +x, a box at (6, 5), the goal disk (r 0.5) at (12, 5)
PHYSICS = replace(physics_for(SCENE), nthread=1)
FORWARD = Action("random", {"v": 0.5, "steer": 0.0}, 200)  # 1 m straight ahead in 2 s
BACK = Action("random", {"v": -0.5, "steer": 0.0}, 200)  # and 1 m back


@pytest.fixture(scope="module")
def robot():
    return make_robot(SCENE, PHYSICS.timestep)


def detour_path(robot, wiggles: int = 1) -> list[list[Action]]:
    """`wiggles` times drive 1 m forward and back (an edge each), then push the box from where the car
    stands to the goal's centre: a solution with 4 s of useless motion per wiggle."""
    edges = [[FORWARD], [BACK]] * wiggles
    start = start_configuration(SCENE, robot)
    with World(SCENE, robot, PHYSICS) as world:  # where the wiggles leave the car
        for edge in edges:
            start = world.simulate(start[None], [robot.controls(edge, start[:3])]).end[0]
    push = robot.push(None, start[:3], 0, np.array([6.0, 5.0, 0.0]), np.array([12.0, 5.0]), None)
    return edges + [push]


def test_a_shortcut_path_replays_to_the_goal_bit_for_bit_in_a_fresh_world(robot):
    edges = detour_path(robot)
    start = start_configuration(SCENE, robot)
    result = shortcut(SCENE, robot, start, edges, ShortcutOptions(time_budget=30.0), PHYSICS)
    assert result.kept > 0 and result.replay.reached_goal
    fresh = replay(SCENE, start, [list(e.actions) for e in result.edges], PHYSICS, make_robot(SCENE))
    assert fresh.reached_goal
    assert np.array_equal(fresh.configs, result.replay.configs)
    assert all(np.array_equal(a, e.config) for a, e in zip(fresh.edge_ends, result.edges))
    assert result.cost_after == pytest.approx(path_cost(robot, fresh))
    goal_xy = fresh.configs[-1][3:5]
    assert math.dist(goal_xy, (12.0, 5.0)) <= 0.5


def test_a_useless_back_and_forth_pair_is_dropped(robot):
    edges = detour_path(robot)
    start = start_configuration(SCENE, robot)
    before = path_cost(robot, replay(SCENE, start, edges, PHYSICS, robot))
    result = shortcut(SCENE, robot, start, edges, ShortcutOptions(time_budget=30.0), PHYSICS)
    kept = [a for e in result.edges for a in e.actions]
    assert FORWARD not in kept and BACK not in kept
    # the pair took 2 x (200 steps + a 15-step settle) at 0.01 s a step
    assert result.cost_before == pytest.approx(before)
    assert result.cost_after <= before - 4.3 + 1e-9


@pytest.mark.parametrize("schedule", ["local", "random"])
@pytest.mark.parametrize("cost", ["duration", "length"])
def test_the_cost_never_rises_and_the_history_falls(robot, schedule, cost):
    edges = detour_path(robot)
    start = start_configuration(SCENE, robot)
    for seed in (0, 1):
        options = ShortcutOptions(time_budget=30.0, cost=cost, schedule=schedule, seed=seed, max_tries=12)
        result = shortcut(SCENE, robot, start, edges, options, PHYSICS)
        assert result.cost_after <= result.cost_before
        assert result.cost_after == pytest.approx(path_cost(robot, result.replay, cost))
        costs = [c for _, c in result.history]
        assert costs[0] == result.cost_before and costs[-1] == result.cost_after
        assert all(b < a for a, b in zip(costs, costs[1:]))
        assert len(costs) == result.kept + 1 and result.tried <= 12


def test_the_same_seed_and_tries_give_the_same_path(robot):
    edges = detour_path(robot)
    start = start_configuration(SCENE, robot)
    options = ShortcutOptions(time_budget=60.0, schedule="random", seed=7, max_tries=8)
    a, b = (shortcut(SCENE, robot, start, edges, options, PHYSICS) for _ in range(2))
    assert [e.actions for e in a.edges] == [e.actions for e in b.edges]
    assert np.array_equal(a.replay.configs, b.replay.configs)


def test_the_time_budget_and_the_deadline_are_honoured(robot):
    edges = detour_path(robot, wiggles=12)  # 24 useless edges
    start = start_configuration(SCENE, robot)
    checked = replay(SCENE, start, edges, PHYSICS, robot)
    whole = shortcut(SCENE, robot, start, edges, ShortcutOptions(time_budget=60.0), PHYSICS, verified=checked)
    assert whole.converged
    budget = whole.time / 3  # a third of what the whole work took
    t0 = time.perf_counter()
    result = shortcut(SCENE, robot, start, edges, ShortcutOptions(time_budget=budget), PHYSICS, verified=checked)
    assert time.perf_counter() - t0 < budget + 0.25
    assert result.time < budget + 0.25 and not result.converged and result.tried < whole.tried
    assert result.replay.reached_goal and result.cost_after <= result.cost_before
    t0 = time.perf_counter()
    result = shortcut(
        SCENE, robot, start, edges, ShortcutOptions(time_budget=100.0), PHYSICS, verified=checked, deadline=t0 + budget
    )
    assert time.perf_counter() - t0 < budget + 0.25 and not result.converged and result.replay.reached_goal


def test_a_path_that_does_not_reach_the_goal_is_refused(robot):
    edges = detour_path(robot)[:-1]  # the wiggle alone
    with pytest.raises(ValueError, match="does not reach the goal"):
        shortcut(SCENE, robot, start_configuration(SCENE, robot), edges, ShortcutOptions(time_budget=1.0), PHYSICS)


def test_the_cars_steering_may_reverse(robot):
    start, target = np.array([5.0, 5.0, 0.0]), np.array([3.0, 5.0, 0.0])
    ways = robot.steer(start, target)
    # 2 m straight back at 0.5 m/s is 400 steps of 0.01 s; the forward Dubins transit needs a loop
    assert ways[0] == [Action("random", {"v": -0.5, "steer": 0.0}, 400)]
    assert [a.type for a in ways[1]] == ["transit"] and ways[1][0].steps > 1000
    end = robot.controls(ways[0], start)[-1, :3]
    assert np.allclose(end, target, atol=1e-9)
    # a pose beside and turned round: every way ends there
    target = np.array([5.5, 6.0, math.pi])
    for way in robot.steer(start, target):
        end = robot.controls(way, start)[-1, :3]
        assert math.dist(end[:2], target[:2]) < 0.02 and abs(math.remainder(end[2] - target[2], 2 * math.pi)) < 0.02


# -- the command line ---------------------------------------------------------------------------------------


def test_plan_with_shortcut_0_leaves_the_planners_path(tmp_path, capsys):
    from rearrange import load_scene, planner_options, solve

    path = tmp_path / "p.json"
    code, out, _ = run_cli(capsys, "plan", "krex-easy-1", "--seed", "3", "--shortcut", "0", "--out", str(path))
    assert code == 0 and "shortcut" not in out
    doc = json.loads(path.read_text())
    planned = solve(load_scene("krex-easy-1"), planner_options("hybrid", seed=3, time_limit=60.0))
    assert doc["actions"] == planned.document["actions"]
    assert "cost_before" not in doc["stats"] and "shortcut" not in doc["planner"]


def test_plan_shortcuts_by_default_within_its_budget(tmp_path, capsys):
    path = tmp_path / "p.json"
    code, out, _ = run_cli(capsys, "plan", "krex-easy-3", "--seed", "0", "--out", str(path))
    assert code == 0 and "shortcut duration" in out
    stats = json.loads(path.read_text())["stats"]
    assert stats["cost_after"] <= stats["cost_before"] == pytest.approx(stats["path_duration"])
    assert 0 < stats["shortcut_time"] <= 5.0 + 0.25
    assert stats["shortcuts_kept"] <= stats["shortcuts_tried"]
    assert run_cli(capsys, "replay", str(path))[0] == 0


def _detour_file(tmp_path, robot) -> tuple:
    """The detour path as a path file of a scene file, as `plan` would write it."""
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(scene_toml(SCENE))
    from rearrange.loader import load_scene
    from rearrange.planner import Edge

    scene = load_scene(str(scene_file))
    edges = detour_path(robot)
    checked = replay(scene, start_configuration(scene, robot), edges, PHYSICS, robot)
    planner = {"name": "hybrid", "physics": {"timestep": PHYSICS.timestep, "nthread": 1}}
    doc = path_document(
        scene, planner, {"plan_time": 1.0}, True, [Edge(tuple(e), c) for e, c in zip(edges, checked.edge_ends)], checked
    )
    path = tmp_path / "detour.json"
    write_path(doc, path)
    return path, doc


def test_rearrange_shortcut_writes_a_shorter_path_that_replays(tmp_path, capsys, robot):
    path, _ = _detour_file(tmp_path, robot)
    out = tmp_path / "short.json"
    code, text, err = run_cli(capsys, "shortcut", str(path), "--time", "20", "--out", str(out), "--quiet")
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert doc["solved"] and doc["stats"]["cost_after"] < doc["stats"]["cost_before"] - 4.3 + 1e-9
    assert doc["stats"]["plan_time"] == 1.0  # the planner's statistics stay
    assert doc["trajectory"][-1]["t"] == pytest.approx(doc["stats"]["cost_after"])
    assert run_cli(capsys, "replay", str(out))[0] == 0
    edges = edges_from_document(doc, SCENE, "short")
    assert FORWARD not in [a for e in edges for a in e]


def test_ctrl_c_stops_rearrange_shortcut_with_the_best_path_so_far_written(tmp_path, robot):
    path, _ = _detour_file(tmp_path, robot)
    out = tmp_path / "short.json"
    code, seen = interrupt_once_shown(["shortcut", str(path), "--time", "120", "--out", str(out)], b"tried")
    assert b"tried" in seen
    assert code == 130
    doc = json.loads(out.read_text())
    assert doc["solved"] and doc["stats"]["interrupted"] is True
    assert doc["stats"]["shortcut_time"] < 60  # stopped, not run to its 120 s
    assert doc["stats"]["cost_after"] <= doc["stats"]["cost_before"]
    assert subprocess.run([sys.executable, "-m", "rearrange", "replay", str(out)], capture_output=True).returncode == 0


def test_rearrange_shortcut_refuses_a_bad_path_file_with_one_line(tmp_path, capsys, robot):
    path, doc = _detour_file(tmp_path, robot)
    not_json = tmp_path / "broken.json"
    not_json.write_text("{ not json")
    unsolved = tmp_path / "unsolved.json"
    write_path(doc | {"solved": False, "actions": [], "trajectory": []}, unsolved)
    short = tmp_path / "short.json"  # the push cut to one step: the box never reaches the goal
    write_path(doc | {"actions": doc["actions"][:-1] + [doc["actions"][-1] | {"steps": 1}]}, short)
    for bad, field in ((not_json, "not valid JSON"), (unsolved, "solved"), (short, "does not replay to the goal")):
        out = tmp_path / "out.json"
        code, _, err = run_cli(capsys, "shortcut", str(bad), "--out", str(out), "--quiet")
        assert code == 2 and len(err.strip().splitlines()) == 1
        assert str(bad) in err and field in err
        assert not out.exists() and not list(tmp_path.glob(".out.json*"))
    code, _, err = run_cli(capsys, "shortcut", str(path), "--out", str(tmp_path / "x.txt"))
    assert code == 2 and "--out" in err
    code, _, err = run_cli(capsys, "shortcut", str(path), "--out", str(tmp_path / "y.json"), "--time", "-1")
    assert code == 2 and "--time" in err and not (tmp_path / "y.json").exists()


# -- the benchmark ------------------------------------------------------------------------------------------


def test_a_benchmark_run_records_the_first_and_final_cost_and_the_best_cost_over_time(tmp_path):
    from rearrange.bench.spec import RunSpec, parse_planner_spec
    from rearrange.bench.store import Store
    from rearrange.bench.worker import execute_run
    from rearrange.loader import load_scene

    scene = load_scene("krex-easy-3")
    outcomes = {}
    for text in ("hybrid", "hybrid:shortcut=0"):
        spec = RunSpec(scene, scene.name, parse_planner_spec(text), 0, 0, 30.0)
        outcomes[text] = execute_run(spec)
    on, off = outcomes["hybrid"], outcomes["hybrid:shortcut=0"]
    assert on["solved"] and off["solved"]
    assert off["stats"]["cost_before"] == off["stats"]["cost_after"] == pytest.approx(off["stats"]["path_duration"])
    assert "shortcut_time" not in off["stats"]
    costs = [s[4] for s in on["progress"] if len(s) > 4 and s[4] is not None]  # the search's rows have no cost
    assert costs[0] == on["stats"]["cost_before"] and costs[-1] == on["stats"]["cost_after"]
    assert all(b <= a for a, b in zip(costs, costs[1:]))
    db = tmp_path / "r.db"
    with Store.open(db) as store:
        experiment = store.experiment(scene.name, 30.0, 0, 1, {"scene": scene.name})
        for n, (text, outcome) in enumerate(outcomes.items()):
            planner = store.planner(text, parse_planner_spec(text).settings())
            store.add_run(experiment, planner, scene.name, 0, n, outcome | {"status": 6, "wall_time": 1.0})
    conn = sqlite3.connect(db)
    rows = conn.execute(
        "SELECT plannerConfigs.name, first_cost, final_cost, shortcut_time, shortcuts_kept FROM runs"
        " JOIN plannerConfigs ON plannerid = plannerConfigs.id ORDER BY runs.id"
    ).fetchall()
    assert rows[0][0] == "hybrid" and rows[0][2] <= rows[0][1] and rows[0][3] > 0
    assert rows[1][0] == "hybrid:shortcut=0" and rows[1][1] == rows[1][2] and rows[1][3] is None
    progress = conn.execute("SELECT time, best_cost FROM progress WHERE runid = 1 ORDER BY time").fetchall()
    solved_at = [c for _, c in progress if c is not None]
    assert solved_at[0] == pytest.approx(rows[0][1]) and solved_at[-1] == pytest.approx(rows[0][2])
    assert progress[0][1] is None or len(progress) == len(solved_at)  # no cost before the first solution
