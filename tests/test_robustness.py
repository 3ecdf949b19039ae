"""Perturbed worlds (`rearrange.ensemble`) and open-loop robustness (`rearrange.robustness`, `rearrange
robustness`): hand-made paths whose fate under perturbation is known."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from conftest import krex_scene, run_cli, scene_toml
from rearrange.ensemble import Ensemble, draw_worlds, retime
from rearrange.loader import load_scene
from rearrange.path import path_document, replay, write_path
from rearrange.planner import Edge
from rearrange.robots import Action, make_robot, start_configuration
from rearrange.robustness import evaluate, success_interval
from rearrange.scene import MovableObject, Obstacle, Uncertainty
from rearrange.world import World, perturbed_model, physics_for

BOX = MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0)


def _push_path(scene):
    """The car's straight push of the box from (6, 5) to the goal at (12, 5), without primitive noise."""
    robot = make_robot(scene, 0.01)
    start = start_configuration(scene, robot)
    actions = robot.push(np.random.default_rng(0), start[:3], 0, start[3:6], np.array([12.0, 5.0]), None)
    return robot, [actions]


def _wall_stop_scene():
    """The car faces a wall whose face is 2.02 m ahead of its front; the box sits in its goal, out of the way."""
    box = MovableObject("box", "box", (0.5, 0.5), (8.0, 8.0, 0.0), 10.0)
    wall = Obstacle("wall", "box", (0.3, 4.0), (4.62 + 0.15, 5.0, 0.0))
    return krex_scene(objects=(box,), obstacles=(wall,), goal=("box", (8.0, 8.0), 0.5))


# 4 s at 0.5 m/s: the car's front stops 2 cm short of the wall
WALL_STOP = [[Action("random", {"v": 0.5, "steer": 0.0}, 400)]]


def test_a_push_in_open_floor_succeeds_in_nearly_every_world():
    scene = krex_scene(objects=(BOX,))
    robot, edges = _push_path(scene)
    report = evaluate(scene, edges, 30, seed=0, robot=robot)
    assert report.nominal_success
    assert report.invalid_starts == 0
    assert report.successes >= 28, report.summary()


def test_stopping_two_centimetres_short_of_a_wall_fails_in_many_worlds():
    # A random action is a velocity held for a duration: at U[0.95, 1.05] x its speed, the 2 m drive ends up
    # to 10 cm further or shorter; the car touches the wall when the factor exceeds about 1.01, in about 40%
    # of the worlds.
    scene = _wall_stop_scene()
    report = evaluate(scene, WALL_STOP, 40, seed=0)
    assert report.nominal_success
    failed = [w for w in report.worlds if not w.success]
    assert 8 <= len(failed) <= 28, report.summary()
    assert {w.reason for w in failed} == {"obstacle"}
    assert {w.action for w in failed} == {0}
    # the touch comes at the end of the drive: at 1.05 x 0.5 m/s the 2.02 m take 3.85 s
    assert min(w.time for w in failed) > 3.8
    # without actuation noise the drive ends where planned in every world
    calm = evaluate(scene, WALL_STOP, 20, seed=0, uncertainty=replace(scene.uncertainty, actuation=0.0))
    assert calm.successes == 20


def test_no_perturbation_gives_the_nominal_outcome_in_every_world():
    scene = krex_scene(objects=(BOX,))
    robot, edges = _push_path(scene)
    nominal = replay(scene, start_configuration(scene, robot), edges, robot=robot)
    report = evaluate(scene, edges, 5, seed=3, uncertainty=Uncertainty.none(), robot=robot)
    end = nominal.configs[-1][3:6].tolist()
    assert report.successes == 5
    assert all(w.objects["box"] == end for w in report.worlds)


def test_an_impossible_start_is_counted_apart():
    # The box's top face is 5 mm below a wall: a 5 mm shift or a 1.2 degree turn makes it overlap the wall.
    box = MovableObject("box", "box", (0.5, 0.5), (8.0, 8.0, 0.0), 10.0)
    wall = Obstacle("wall", "box", (4.0, 0.3), (8.0, 8.25 + 0.005 + 0.15, 0.0))
    scene = krex_scene(objects=(box,), obstacles=(wall,), goal=("box", (8.0, 8.0), 0.5))
    report = evaluate(scene, [[Action("random", {"v": -0.5, "steer": 0.0}, 100)]], 40, seed=0)
    assert 8 <= report.invalid_starts < 40
    assert all(w.start_problem == "box starts overlapping wall" for w in report.worlds if w.failure == "start")
    assert report.valid_worlds == 40 - report.invalid_starts
    assert report.successes == report.valid_worlds  # the car backs away from everything
    assert report.success_rate == 1.0
    doc = report.to_json()
    assert doc["success_rate_all_worlds"] == pytest.approx(report.valid_worlds / 40)


def test_the_same_seed_gives_the_same_worlds_and_report():
    scene = _wall_stop_scene()
    a = evaluate(scene, WALL_STOP, 12, seed=7).to_json()
    b = evaluate(scene, WALL_STOP, 12, seed=7).to_json()
    for doc in (a, b):
        doc.pop("seconds")
    assert a == b
    one, other = draw_worlds(scene, scene.uncertainty, 3, 7), draw_worlds(scene, scene.uncertainty, 3, 8)
    assert not np.array_equal(one[0].offsets, other[0].offsets)
    assert one[0].actuation_factor(0) != other[0].actuation_factor(0)


def test_world_i_does_not_depend_on_how_many_are_drawn():
    scene = krex_scene(objects=(BOX,))
    few, many = draw_worlds(scene, scene.uncertainty, 3, 1), draw_worlds(scene, scene.uncertainty, 10, 1)
    later = draw_worlds(scene, scene.uncertainty, 2, 1, first=2)
    for a, b in ((few[2], many[2]), (few[2], later[0])):
        assert np.array_equal(a.offsets, b.offsets)
        assert np.array_equal(a.mass_scale, b.mass_scale)
        assert [a.actuation_factor(j) for j in range(5)] == [b.actuation_factor(j) for j in range(5)]
    assert many[3].actuation_factor(100) == draw_worlds(scene, scene.uncertainty, 4, 1)[3].actuation_factor(100)


def test_drawn_perturbations_stay_in_their_ranges():
    scene = krex_scene(objects=(BOX,))
    draws = draw_worlds(scene, scene.uncertainty, 200, 0)
    mass = np.array([d.mass_scale[0] for d in draws])
    speed = np.array([d.actuation_factor(j) for d in draws for j in range(3)])
    xy = np.array([d.offsets[0, :2] for d in draws])
    assert mass.min() >= 0.8 and mass.max() <= 1.2
    assert speed.min() >= 0.95 and speed.max() <= 1.05
    assert 0.008 < xy.std() < 0.012  # 1 cm standard deviation, from 400 samples


def test_a_heavier_box_has_proportionally_more_sliding_resistance():
    scene = krex_scene(objects=(BOX,))
    physics = physics_for(scene)
    with World(scene, make_robot(scene, physics.timestep), physics) as world:
        model = world.model
        heavy = perturbed_model(model, scene, np.array([1.2]), np.array([0.9]))
        dof = model.joint("object_0_x").dofadr[0]
        body = model.body("object_0").id
        assert heavy.body_mass[body] == pytest.approx(12.0)
        assert heavy.dof_damping[dof] / model.dof_damping[dof] == pytest.approx(1.08)
        assert heavy.dof_frictionloss[dof] / model.dof_frictionloss[dof] == pytest.approx(1.08)
        assert model.body_mass[body] == pytest.approx(10.0)  # the nominal model is left alone


def test_retime_moves_along_the_same_path_at_the_scaled_speed():
    # one joint driven at 1 m/s for 10 steps of 0.1 s: rows are (position, velocity) after each step
    rows = np.column_stack([0.1 * np.arange(1, 11), np.ones(10)])
    start = np.zeros(1)
    # a velocity held for a duration: its 10 steps at 1.5 m/s go 1.5 m, past the last row at its velocity
    fast, lengths = retime(rows, start, [10], [1.5], [False], dof=1, dt=0.1)
    assert lengths == [10]
    assert fast[:, 0] == pytest.approx(0.15 * np.arange(1, 11))
    assert fast[:, 1] == pytest.approx(np.full(10, 1.5))
    slow, _ = retime(rows, start, [10], [0.5], [False], dof=1, dt=0.1)
    assert slow[:, 0] == pytest.approx(0.05 * np.arange(1, 11))
    # a primitive followed to its end: at double speed it takes 5 steps, at half speed 20, and ends at 1 m
    quick, lengths = retime(rows, start, [10], [2.0], [True], dof=1, dt=0.1)
    assert lengths == [5] and quick[:, 0] == pytest.approx([0.2, 0.4, 0.6, 0.8, 1.0])
    late, lengths = retime(rows, start, [10], [0.5], [True], dof=1, dt=0.1)
    assert lengths == [20] and late[-1, 0] == pytest.approx(1.0) and late[0, 0] == pytest.approx(0.05)
    # a complete action at double speed, then one held for its 5 steps at the commanded speed
    both, lengths = retime(rows, start, [5, 5], [2.0, 1.0], [True, False], dof=1, dt=0.1)
    assert lengths == [3, 5]
    assert both[:, 0] == pytest.approx([0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
    same, lengths = retime(rows, start, [10], [1.0], [False], dof=1, dt=0.1)
    assert same is rows and lengths == [10]


def test_the_ensemble_is_one_model_per_world():
    scene = krex_scene(objects=(BOX,))
    robot = make_robot(scene, 0.01)
    draws = draw_worlds(scene, scene.uncertainty, 4, 0)
    with Ensemble(scene, robot, draws) as ensemble:
        masses = {float(m.body_mass[m.body("object_0").id]) for m in ensemble.models}
        assert len(ensemble.models) == 4 and len(masses) == 4
        assert not np.array_equal(ensemble.starts[0], ensemble.starts[1])
        assert np.array_equal(ensemble.starts[:, :3], np.repeat([[2.0, 5.0, 0.0]], 4, axis=0))  # the robot's own


def test_wilson_interval():
    # 8 of 10: the Wilson 95% interval is 0.490 to 0.943 (hand-computed from the score formula)
    low, high = success_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-3) and high == pytest.approx(0.9433, abs=1e-3)
    assert success_interval(0, 0) == (0.0, 1.0)


# --- the command line ------------------------------------------------------------------------------------


def _write_path(tmp_path, scene_text: str, edges_of):
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(scene_text)
    scene = load_scene(str(scene_file))
    robot, edges = edges_of(scene)
    start = start_configuration(scene, robot)
    result = replay(scene, start, edges, robot=robot)
    planned = [Edge(tuple(e), end) for e, end in zip(edges, result.edge_ends)]
    doc = path_document(scene, {"name": "hand-made"}, {}, True, planned, result, robot)
    path = tmp_path / "path.json"
    write_path(doc, path)
    return path


def test_cli_writes_the_report(tmp_path, capsys):
    path = _write_path(tmp_path, scene_toml(krex_scene(objects=(BOX,))), _push_path)
    out = tmp_path / "r.json"
    code, stdout, _ = run_cli(capsys, "robustness", str(path), "--trials", "6", "--seed", "2", "--out", str(out))
    assert code == 0
    doc = json.loads(out.read_text())
    assert doc["trials"] == 6 and 0 <= doc["successes"] <= 6
    assert doc["success_rate"] == pytest.approx(doc["successes"] / doc["valid_worlds"])
    low, high = doc["interval"]
    assert 0.0 <= low <= doc["success_rate"] <= high <= 1.0
    assert len(doc["worlds"]) == 6
    assert "perturbed worlds reach the goal" in stdout


def test_cli_bad_input(tmp_path, capsys):
    path = _write_path(tmp_path, scene_toml(krex_scene(objects=(BOX,))), _push_path)
    code, _, err = run_cli(capsys, "robustness", str(path), "--trials", "0")
    assert code == 2 and "--trials" in err
    code, _, err = run_cli(capsys, "robustness", str(tmp_path / "missing.json"))
    assert code == 2 and "missing.json" in err
    unsolved = json.loads(path.read_text()) | {"solved": False, "actions": [], "trajectory": []}
    (tmp_path / "unsolved.json").write_text(json.dumps(unsolved))
    code, _, err = run_cli(capsys, "robustness", str(tmp_path / "unsolved.json"))
    assert code == 2 and "solved" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_cli(capsys, "robustness", str(path), "--out", str(tmp_path / "r.txt"))
    assert code == 2 and "--out" in err
