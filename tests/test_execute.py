"""Closed-loop execution (`rearrange.execute`, `rearrange execute`): a true world that differs from the plan's
is observed after every edge, and replanning recovers what the open-loop plan loses."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import krex_scene, push_then_plan, run_cli, scene_toml
from rearrange.ensemble import Draw
from rearrange.execute import execute
from rearrange.planner import planner_options
from rearrange.scene import MovableObject, Obstacle

BOX = MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0)
OPTIONS = planner_options("hybrid", seed=0, time_limit=30.0)


def _world(offset=(0.0, 0.0, 0.0), mass=1.0) -> Draw:
    """A true world whose box starts `offset` (dx, dy, dyaw) from the scene's pose, with no speed noise."""
    return Draw(0, 0, np.array([offset], float), np.array([mass]), np.ones(1), 0.0)


_fixed_push_then_solve = push_then_plan()  # the first plan pushes the box straight to (12, 5); replans plan


def _box_end(execution) -> tuple[float, float]:
    x, y, _ = execution.document["trajectory"][-1]["objects"]["box"]
    return x, y


def test_the_nominal_world_ends_where_the_plan_does():
    scene = krex_scene(objects=(BOX,))
    run = execute(scene, OPTIONS, _world(), replan=True, planner=_fixed_push_then_solve)
    assert run.goal_reached and run.failure == ""
    assert run.replans == []
    assert math.dist(_box_end(run), (12.0, 5.0)) < 0.5


def test_a_box_far_from_where_the_plan_expects_it_is_missed_open_loop_and_reached_by_replanning():
    # The box starts 0.9 m to the side: the car (0.8 m wide) drives past it without touching it.
    scene = krex_scene(objects=(BOX,))
    world = _world((0.0, 0.9, 0.0))
    blind = execute(scene, OPTIONS, world, replan=False, planner=_fixed_push_then_solve)
    assert not blind.goal_reached
    assert _box_end(blind) == pytest.approx((6.0, 5.9), abs=1e-3)  # never touched
    assert "goal condition does not hold" in blind.failure
    assert blind.document["execution"]["stop_blocked"] is False  # open loop, no edge is stopped
    closed = execute(scene, OPTIONS, world, replan=True, planner=_fixed_push_then_solve)
    assert closed.goal_reached, closed.failure
    assert len(closed.replans) >= 1
    first = closed.replans[0]
    assert first["before_edge"] == 0 and first["drift"] == pytest.approx(0.9, abs=1e-6) and first["solved"]
    assert math.dist(_box_end(closed), (12.0, 5.0)) <= 0.5
    # each plan keeps what it predicted: the first, the box pushed from (6, 5) to the goal; the replan's,
    # from where the box really was
    predicted = closed.document["execution"]["initial_plan"]["path"]["trajectory"]
    assert predicted[0]["t"] == 0.0 and predicted[0]["objects"]["box"][:2] == pytest.approx([6.0, 5.0])
    assert math.dist(predicted[-1]["objects"]["box"][:2], (12.0, 5.0)) < 0.5
    replanned = first["path"]["trajectory"]
    assert replanned[0]["t"] == 0.0 and replanned[0]["objects"]["box"][:2] == pytest.approx([6.0, 5.9], abs=1e-3)
    assert len(first["path"]["actions"]) >= 1 and replanned[-1]["t"] > 0


def test_an_impossible_true_start_is_a_failure_without_execution():
    wall = Obstacle("wall", "box", (0.3, 2.0), (6.5, 8.0, 0.0))
    scene = krex_scene(objects=(BOX,), obstacles=(wall,))
    run = execute(scene, OPTIONS, _world((0.5, 3.0, 0.0)), replan=True, planner=_fixed_push_then_solve)
    assert not run.goal_reached
    assert run.failure == "the true world's start is impossible: box starts overlapping wall"
    assert run.document["execution"]["edges_executed"] == 0


def test_cli_execute_writes_a_drawable_document(tmp_path, capsys):
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(scene_toml(krex_scene(objects=(BOX,))) + "[uncertainty]\nactuation = 0.0\n")
    out = tmp_path / "e.json"
    code, stdout, _ = run_cli(
        capsys,
        "execute",
        str(scene_file),
        "--world-seed",
        "4",
        "--replan",
        "--stop-margin",
        "0.05",
        "--out",
        str(out),
        "--quiet",
    )
    doc = json.loads(out.read_text())
    info = doc["execution"]
    assert code == (0 if info["goal_reached"] else 1)
    assert info["world"]["seed"] == 4 and info["replan"] is True and info["stop_margin"] == 0.05
    assert info["stop_blocked"] is True and info["max_replans"] == 10  # the defaults with --replan
    assert all(s["distance"] > 0.05 for s in info["stops"] if s["cause"] == "off track")
    assert info["conditions"][0]["holds"] == info["goal_reached"]
    assert doc["trajectory"] and doc["actions"]
    assert "world 4" in stdout
    code, _, _ = run_cli(capsys, "render", str(out), str(tmp_path / "e.png"))
    assert code == 0 and (tmp_path / "e.png").stat().st_size > 0
    flags = ["--world-seed", "4", "--replan", "--no-stop-blocked", "--max-replans", "2", "--quiet"]
    code, _, _ = run_cli(capsys, "execute", str(scene_file), *flags, "--out", str(out))
    info = json.loads(out.read_text())["execution"]
    assert code == (0 if info["goal_reached"] else 1)
    assert info["stop_blocked"] is False and info["max_replans"] == 2


def test_cli_execute_bad_input(tmp_path, capsys):
    code, _, err = run_cli(capsys, "execute", "krex-easy-1")
    assert code == 2 and "--world-seed" in err
    code, _, err = run_cli(capsys, "execute", str(tmp_path / "none.toml"), "--world-seed", "0")
    assert code == 2 and "none.toml" in err
    code, _, err = run_cli(capsys, "execute", "krex-easy-1", "--world-seed", "0", "--out", str(tmp_path / "e.txt"))
    assert code == 2 and "--out" in err
    assert not (tmp_path / "e.txt").exists()
    code, _, err = run_cli(capsys, "execute", "krex-easy-1", "--world-seed", "0", "--replan", "--stop-margin", "-0.1")
    assert code == 2 and "--stop-margin" in err
    for flags in (["--stop-margin", "0.05"], ["--stop-blocked"], ["--no-stop-blocked"], ["--cold-replans"]):
        code, _, err = run_cli(capsys, "execute", "krex-easy-1", "--world-seed", "0", *flags)
        assert code == 2 and err.strip() == f"rearrange execute: {flags[0]}: acts on replans, so it needs --replan"


def test_after_a_failed_replan_the_next_waits_until_the_plan_has_run_out():
    # The first plan drives the car forward in three short transits and never reaches the box; in the true
    # world the box stands 0.9 m to the side, so the drift is seen at once and the rest of the plan does not
    # reach the goal (it did not in the nominal world either). The replanner finds nothing. It is asked once
    # at the start, not before every edge; when the plan has run out there is nothing left to wait for, so it
    # is asked again, each time with a new seed, until the ten replans allowed by default are spent.
    from rearrange.path import replay
    from rearrange.pipeline import Solution
    from rearrange.planner import Edge, PlanResult, PlanStats
    from rearrange.robots import make_robot, start_configuration
    from rearrange.world import physics_for

    scene = krex_scene(objects=(BOX,))
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    start = start_configuration(scene, robot)
    config, hops = start, []
    for x in (2.8, 3.6, 4.4):
        hop = robot.transit(None, config[:3], np.array([x, 5.0, 0.0]), None)
        config = replay(scene, config, [hop], physics, robot).configs[-1]
        hops.append(Edge(tuple(hop), config))
    assert config[0] == pytest.approx(4.4, abs=0.05)  # three valid hops, short of the box
    asked, seeds = [], []

    def planner(scene, options, physics, from_state, warm_start=()):
        if from_state is None:
            return Solution(True, {}, PlanResult(True, start, hops, PlanStats()), None, robot)
        asked.append([list(edge) for edge in warm_start])
        seeds.append(options.seed)
        return Solution(False, {}, PlanResult(False, from_state, [], PlanStats()), None, robot)

    run = execute(scene, OPTIONS, _world((0.0, 0.9, 0.0)), replan=True, planner=planner)
    assert not run.goal_reached and "goal condition does not hold" in run.failure
    assert [r["before_edge"] for r in run.replans] == [0] + [3] * 9 and len(asked) == 10
    assert len(set(seeds)) == 10  # every search a new one
    assert run.document["execution"]["edges_executed"] == 3
    # the first replan's tree may start with the three hops, all predicted valid; when the plan has run out
    # there is nothing left to start with
    assert asked == [[list(hop.actions) for hop in hops]] + [[]] * 9
    asked.clear()
    execute(scene, OPTIONS, _world((0.0, 0.9, 0.0)), replan=True, planner=planner, warm_replans=False, max_replans=2)
    assert asked == [[], []]


def test_a_plan_run_out_short_of_the_goal_is_replanned_until_a_replan_finds_a_way():
    # The box starts 0.9 m to the side, so the first plan's push misses it. The first two replans find
    # nothing (the one at the start, and the first when the plan has run out); the third plans for real and
    # pushes the box into the goal.
    scene = krex_scene(objects=(BOX,))
    calls = []

    def planner(scene, options, physics, from_state, warm_start=()):
        from rearrange.pipeline import Solution
        from rearrange.planner import PlanResult, PlanStats

        if from_state is not None:
            calls.append(options.seed)
            if len(calls) <= 2:
                return Solution(False, {}, PlanResult(False, from_state, [], PlanStats()), None, None)
        return _fixed_push_then_solve(scene, options, physics, from_state, warm_start)

    run = execute(scene, OPTIONS, _world((0.0, 0.9, 0.0)), replan=True, planner=planner)
    assert run.goal_reached, run.failure
    assert [r["solved"] for r in run.replans] == [False, False, True]
    assert run.replans[0]["before_edge"] == 0 and run.replans[1]["before_edge"] == run.replans[2]["before_edge"]
    assert math.dist(_box_end(run), (12.0, 5.0)) <= 0.5
    calls.clear()  # the same planner, with two replans allowed: both find nothing and the box stays put
    without_retries = execute(scene, OPTIONS, _world((0.0, 0.9, 0.0)), replan=True, planner=planner, max_replans=2)
    assert not without_retries.goal_reached and _box_end(without_retries) == pytest.approx((6.0, 5.9), abs=1e-3)


def _drive_into_wall(wall_x: float):
    """A scene with a wall across the car's way at `wall_x`, and a planner whose plan drives the car 6 m straight
    ahead (planned without the wall) and whose replans find nothing: (scene, physics, robot, start, drive,
    planner)."""
    from rearrange.pipeline import Solution
    from rearrange.planner import Edge, PlanResult, PlanStats
    from rearrange.robots import Action, make_robot, start_configuration
    from rearrange.world import physics_for

    box = MovableObject("box", "box", (0.5, 0.5), (5.0, 8.5, 0.0), 10.0)  # off to the side of the car's way
    scene = krex_scene(objects=(box,), obstacles=(Obstacle("wall", "box", (0.3, 4.0), (wall_x, 5.0, 0.0)),))
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    start = start_configuration(scene, robot)
    drive = Action("random", {"v": 1.0, "steer": 0.0}, round(6.0 / physics.timestep))
    through = start.copy()
    through[0] += 6.0
    plan = Solution(True, {}, PlanResult(True, start, [Edge((drive,), through)], PlanStats()), None, robot)

    def planner(scene, options, physics, from_state, warm_start=()):
        if from_state is None:
            return plan
        return Solution(False, {}, PlanResult(False, from_state, [], PlanStats()), None, robot)

    return scene, physics, robot, start, drive, planner


def test_an_edge_predicted_to_hit_a_wall_stops_short_of_it_when_no_replan_replaces_it():
    # The box stands 5 cm from where the plan expects it, so the drift is seen at once, the rest of the plan is
    # predicted to hit the wall, and the replanner finds nothing. The car then runs only as far as a candidate
    # truncated before the wall would, and stops there, short of the wall, instead of driving into it.
    from rearrange.world import World

    scene, physics, robot, start, drive, planner = _drive_into_wall(8.0)
    with World(scene, robot, physics) as world:  # the drive as a planner's candidate: cut before the wall
        candidate = world.simulate(start[None], [robot.controls([drive], start[:3])])
    kept, cut_end = int(candidate.valid_steps[0]), candidate.end[0]
    assert 0 < kept < drive.steps
    run = execute(scene, OPTIONS, _world((0.0, 0.05, 0.0)), replan=True, max_replans=1, planner=planner)
    assert run.stops == [
        {"edge": 0, "step": kept - 1, "cause": "predicted invalid", "problem": run.stops[0]["problem"]}
    ]
    assert "predicted invalid" in run.stops[0]["problem"] and "(obstacle)" in run.stops[0]["problem"]
    # the true world's steps were all valid: the car stopped short of the wall and the goal was not reached
    assert not run.goal_reached and "goal condition does not hold" in run.failure
    assert run.document["execution"]["edges_executed"] == 1
    car_x = [point["robot"][0] for point in run.document["trajectory"]]
    assert car_x[-1] == pytest.approx(cut_end[0], abs=0.01)  # where the truncated candidate ends
    assert 6.0 < max(car_x) < 8.0 - 0.15  # most of the way, and its centre never reached the wall's face


def test_an_edge_predicted_to_fail_too_soon_to_stop_short_is_not_run():
    # The wall so close ahead that the drive is predicted to touch it before the physics' back-off (0.05 s,
    # 5 steps of the car's 0.01 s): nothing of it can run, so the execution stops without moving the car.
    scene, physics, robot, start, drive, planner = _drive_into_wall(2.78)
    run = execute(scene, OPTIONS, _world((0.0, 0.05, 0.0)), replan=True, max_replans=1, planner=planner)
    assert run.failure.startswith("stopped before edge 0: it is predicted invalid at its step ")
    assert "(obstacle), too soon to stop short of it" in run.failure and run.stops == []
    assert run.document["execution"]["edges_executed"] == 0 and not run.goal_reached
