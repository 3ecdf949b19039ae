"""MuJoCo's island sleeping (`PhysicsOptions.sleep`): roll-outs that do not depend on what ran before, on the
thread or on the batch, for the car and the arm, in planning, in perturbed worlds and on replay."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import krex_scene, run_cli, scene_toml
from rearrange.loader import load_scene
from rearrange.robots import make_robot
from rearrange.scene import MovableObject, Uncertainty
from rearrange.world import PhysicsOptions, World

SLEEP = PhysicsOptions(nthread=1, sleep=True)


def crowd():
    """The car behind a row of boxes 0.7 m apart: most candidates touch one or two, the rest stay asleep."""
    boxes = tuple(MovableObject(f"box{i}", "box", (0.5, 0.5), (4.0, 2.5 + 0.7 * i, 0.0), 5.0) for i in range(8))
    return krex_scene(objects=boxes, goal=("box0", (12.0, 5.0), 0.5))


def candidates(robot, start, seed):
    rng = np.random.default_rng(seed)
    pushes = [robot.push(rng, start[:3], i, start[3 + 3 * i : 6 + 3 * i], np.array([7.0, 5.0]), None) for i in (1, 4)]
    return [[a] for a in robot.random_actions(rng, 6)] + pushes


def search_tree(scene, iterations, monkeypatch=None, calls=None):
    """The configurations of a sleeping search's tree after `iterations` extensions (seed 3); with `calls`,
    every `World.simulate` call of the search as (starts, control rows, outcome)."""
    from rearrange.options import planner_options
    from rearrange.pipeline import solve

    simulate = World.simulate

    def recording(self, starts, controls, *args, columns=None, **kwargs):
        rows = [np.asarray(c.segment(0, c.steps)) if hasattr(c, "segment") else np.asarray(c) for c in controls]
        out = simulate(self, starts, rows, *args, **kwargs)  # every column of every step, for the comparisons
        calls.append((np.atleast_2d(starts), rows, out))
        return out if columns is None else dataclasses.replace(out, qpos=[q[:, columns] for q in out.qpos])

    if calls is not None:
        monkeypatch.setattr(World, "simulate", recording)
    options = planner_options("hybrid", seed=3, time_limit=1e9, max_iterations=iterations)
    tree = solve(scene, options, SLEEP, shortcut=None).result.tree
    if calls is not None:
        monkeypatch.setattr(World, "simulate", simulate)
    return np.asarray(tree.configs)[: tree.size]


def recorded_candidates(calls):
    """Each candidate of recorded `World.simulate` calls: (its start, its control rows, the batch's outcome, its
    index in the batch)."""
    for starts, rows, out in calls:
        for i, r in enumerate(rows):
            yield starts[min(i, len(starts) - 1)], r, out, i


def test_with_sleeping_every_candidate_of_a_search_rolls_out_as_it_would_alone(monkeypatch):
    # Which bodies sleep is not part of a MuJoCo state: an object a candidate left asleep, and did not move, would
    # otherwise stay asleep in the next candidate a thread rolls out, and the plan would depend on the thread.
    scene = load_scene("krex-difficult-2")
    calls: list = []
    search_tree(scene, 20, monkeypatch, calls)
    robot = make_robot(scene, SLEEP.timestep)
    compared = 0
    with World(scene, robot, SLEEP) as world:
        for start, r, out, i in recorded_candidates(calls):
            alone = world.simulate(start[None], [r])
            assert alone.valid_steps[0] == out.valid_steps[i]
            np.testing.assert_array_equal(alone.qpos[0], out.qpos[i])
            compared += 1
    assert compared >= 200


def test_with_sleeping_a_cut_candidate_ends_where_its_kept_steps_end_on_replay(monkeypatch):
    # A candidate cut before its first invalid step settles from the last kept step; a path replays only the
    # kept steps, so the settle must not depend on the steps the last chunk ran past the cut, while bodies
    # fell asleep (which bodies sleep is not part of the state the settle starts from). The arm in clutter
    # cuts many candidates while cans and crates around it sleep.
    scene = load_scene("herb-hard-clutter")
    calls: list = []
    search_tree(scene, 30, monkeypatch, calls)
    robot = make_robot(scene, SLEEP.timestep)
    compared = 0
    with World(scene, robot, SLEEP) as world:
        for start, r, out, i in recorded_candidates(calls):
            kept = int(out.valid_steps[i])
            if not out.ok[i] or kept == len(r):
                continue
            again = world.simulate(start[None], [r[:kept]])
            assert again.ok[0]
            np.testing.assert_array_equal(again.end[0], out.end[i])
            compared += 1
    assert compared >= 20


def test_with_sleeping_a_batch_rolls_out_the_same_on_two_threads():
    scene = crowd()
    robot = make_robot(scene, 0.01)
    outcomes = []
    for nthread in (1, 2):
        with World(scene, robot, PhysicsOptions(nthread=nthread, sleep=True)) as world:
            start = world.start_config()
            outcomes.append(
                world.simulate(start[None], [robot.controls(c, start[:3]) for c in candidates(robot, start, 9)])
            )
    one, two = outcomes
    assert one.valid_steps.tolist() == two.valid_steps.tolist()
    assert all(np.array_equal(a, b) for a, b in zip(one.qpos, two.qpos))


def test_sleeping_leaves_a_pushed_box_where_the_awake_physics_puts_it_within_a_millimetre():
    scene = crowd()
    robot = make_robot(scene, 0.01)
    ends = []
    for sleep in (False, True):
        with World(scene, robot, PhysicsOptions(nthread=1, sleep=sleep)) as world:
            start = world.start_config()
            push = robot.push(np.random.default_rng(2), start[:3], 3, start[12:15], np.array([7.0, 4.6]), None)
            out = world.simulate(start[None], [robot.controls(push, start[:3])])
            assert out.ok[0]
            ends.append(world.object_poses(out.end[0]))
    awake, asleep = ends
    assert abs(awake[3, 0] - world.object_poses(start)[3, 0]) > 1.0  # the push moved box3 more than a metre
    np.testing.assert_allclose(asleep[:, :2], awake[:, :2], atol=1e-3)


def test_with_sleeping_the_arm_pushes_a_box_into_its_goal_and_the_path_replays():
    from rearrange.options import planner_options
    from rearrange.pipeline import solve

    scene = load_scene("herb-easy-1")
    physics = PhysicsOptions(nthread=1, sleep=True, timestep=0.005)
    solution = solve(scene, planner_options("hybrid", seed=3, time_limit=1e9, max_iterations=5), physics, shortcut=None)
    assert solution.solved and solution.replay is not None and solution.replay.reached_goal
    start = solution.replay.configs[0]
    moved = np.hypot(*(solution.replay.configs[-1][7:9] - start[7:9]))
    assert moved > 0.1  # the box went more than 10 cm


def test_with_sleeping_each_perturbed_world_rolls_out_as_it_would_alone():
    # The worlds of an ensemble roll out one after another: what one left asleep must not carry over to the next.
    from rearrange.ensemble import Ensemble, draw_worlds

    scene = load_scene("krex-difficult-2")
    configs = search_tree(scene, 20)
    robot = make_robot(scene, SLEEP.timestep)
    rng = np.random.default_rng(0)
    with Ensemble(scene, robot, draw_worlds(scene, Uncertainty.none(), 8, 0), SLEEP) as ensemble:
        for _ in range(6):
            starts = configs[rng.choice(len(configs), 8)]
            actions = robot.random_actions(rng, 1)
            together = ensemble.run(np.arange(8), starts, actions, record=True)
            for k in range(8):
                alone = ensemble.run(np.array([k]), starts[k : k + 1], actions, record=True)
                np.testing.assert_array_equal(alone.qpos[0], together.qpos[k])


def test_a_path_planned_with_sleeping_records_it_and_replays_with_it(tmp_path, capsys):
    out = tmp_path / "p.json"
    code, _, err = run_cli(capsys, "plan", "krex-easy-1", "--sleep", "--seed", "1", "--quiet", "--out", str(out))
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert doc["planner"]["physics"]["sleep"] is True
    code, stdout, _ = run_cli(capsys, "replay", str(out))
    assert code == 0 and "reaches the goal" in stdout
    doc["planner"]["physics"]["sleep"] = "yes"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    code, _, err = run_cli(capsys, "replay", str(bad))
    assert code == 2
    assert err.strip() == f"rearrange replay: {bad}: planner.physics.sleep: must be true or false, got 'yes'"


@pytest.mark.parametrize("value", ["2", "yes"])
def test_a_planner_spec_turns_sleeping_on_with_1_only(value):
    from rearrange.bench.spec import BenchError, parse_planner_spec, reproduce_command

    spec = parse_planner_spec("hybrid:sleep=1")
    assert spec.name == "hybrid:sleep=1" and spec.physics() == {"sleep": True}
    assert spec.settings()["physics"] == {"sleep": True}
    assert parse_planner_spec("hybrid").physics() == {} and "physics" not in parse_planner_spec("hybrid").settings()
    assert reproduce_command("krex-easy-1", spec.name, 4, 10.0).endswith("--seed 4 --time-limit 10 --sleep")
    with pytest.raises(BenchError) as error:
        parse_planner_spec(f"hybrid:sleep={value}")
    assert str(error.value) == f"planner spec 'hybrid:sleep={value}': sleep must be 0 or 1, got {value!r}"


@pytest.mark.parametrize(
    ("scene", "flags", "sleeps"),
    [
        ("krex-hard-crowd", (), True),  # ten objects: clutter, where sleeping is the default (README)
        ("krex-hard-crowd", ("--no-sleep",), False),
        ("krex-easy-3", (), False),  # two objects
        ("krex-easy-3", ("--sleep",), True),
    ],
)
def test_sleeping_is_on_by_default_in_clutter_and_either_flag_overrides_it(tmp_path, capsys, scene, flags, sleeps):
    out = tmp_path / "p.json"
    run_cli(capsys, "plan", scene, *flags, "--max-iterations", "2", "--shortcut", "0", "--quiet", "--out", str(out))
    assert json.loads(out.read_text())["planner"]["physics"]["sleep"] is sleeps


def test_a_seven_object_scene_plans_asleep_its_path_replays_and_its_model_sleeps(tmp_path, capsys):
    boxes = tuple(MovableObject(f"box{i}", "box", (0.5, 0.5), (4.0, 2.5 + 0.8 * i, 0.0), 5.0) for i in range(7))
    scene_file = tmp_path / "seven.toml"
    scene_file.write_text(scene_toml(krex_scene(objects=boxes, goal=("box0", (5.5, 2.5), 0.6))))
    out = tmp_path / "p.json"
    code, _, err = run_cli(capsys, "plan", str(scene_file), "--seed", "1", "--quiet", "--out", str(out))
    assert code == 0, err
    assert json.loads(out.read_text())["planner"]["physics"]["sleep"] is True
    code, stdout, _ = run_cli(capsys, "replay", str(out))
    assert code == 0 and "reaches the goal" in stdout
    xml = tmp_path / "model.xml"
    assert run_cli(capsys, "export-mjcf", str(scene_file), str(xml))[0] == 0
    assert '<flag sleep="enable"/>' in xml.read_text()
    six = tmp_path / "six.toml"
    six.write_text(scene_toml(krex_scene(objects=boxes[:6], goal=("box0", (5.5, 2.5), 0.6))))
    assert run_cli(capsys, "export-mjcf", str(six), str(xml))[0] == 0
    assert "sleep" not in xml.read_text()
