"""The OMPL baselines (ompl-rrt, ompl-kpiece, ompl-est): solved paths verify by replay, seeds reproduce, limits hold."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import krex_scene, wall
from rearrange.baselines import BASELINES, control_ranges, plan_baseline
from rearrange.cli import main
from rearrange.pipeline import solve
from rearrange.planner import PLANNERS, PlanResult, planner_options
from rearrange.robots import make_robot
from rearrange.scene import MovableObject, Obstacle
from rearrange.world import World

NAMES = list(BASELINES)


def easy_scene():
    """The box 1.5 m in front of the car's bumper, the goal 1.5 m further: random controls reach it."""
    box = MovableObject("box", "box", (0.5, 0.5), (4.35, 5.0, 0.0), 10.0)
    return krex_scene(objects=(box,), goal=("box", (5.85, 5.0), 0.5), name="easy-push")


def sealed_scene():
    """The box boxed in by walls the car may not touch: no plan exists."""
    walls = (
        wall(5.4, 5.0, 1.6, "w1"),
        wall(6.6, 5.0, 1.6, "w2"),
        Obstacle("w3", "box", (1.5, 0.3), (6.0, 4.1, 0.0)),
        Obstacle("w4", "box", (1.5, 0.3), (6.0, 5.9, 0.0)),
    )
    return krex_scene(obstacles=walls)


def strip(doc: dict) -> dict:
    return {k: v for k, v in doc["stats"].items() if "time" not in k and k != "physics_share"}


def test_named_options_and_cli_choices():
    for name in NAMES:
        assert name in PLANNERS
        options = planner_options(name, seed=3)
        assert options.name == name and options.p_rand == 1.0 and options.k == 1 and options.seed == 3


@pytest.mark.parametrize("name", NAMES)
def test_solves_an_easy_push_and_the_path_verifies(name):
    scene = easy_scene()
    for seed in range(
        4
    ):  # a few seeds, each capped by iterations (not time, so the outcome is the same on any machine)
        solution = solve(scene, planner_options(name, seed=seed, max_iterations=300, time_limit=120.0))
        if solution.solved:
            break
    assert isinstance(solution.result, PlanResult)
    assert solution.solved and solution.result.solved
    stats = solution.document["stats"]
    assert stats["replay_error"] == 0.0  # the replay reproduces the propagated states bit for bit
    assert stats["ompl_status"] == "Exact solution" and stats["best_distance"] == 0.0
    assert stats["iterations"] == stats["candidates"] >= len(solution.result.edges) > 0
    assert stats["nodes"] >= 2 and stats["physics_steps"] > 0 and 0 < stats["physics_share"] <= 1
    assert stats["primitive_actions"] == 0 and stats["random_actions"] == len(solution.document["actions"])
    assert all(len(e.actions) == 1 and e.actions[0].type == "random" for e in solution.result.edges)
    assert solution.replay.reached_goal and solution.document["solved"]


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_result(name):
    scene = easy_scene()
    runs = [solve(scene, planner_options(name, seed=s, max_iterations=40, time_limit=30)) for s in (5, 5, 6)]
    a, b, c = (r.document for r in runs)
    assert a["actions"] == b["actions"] and a["trajectory"] == b["trajectory"] and strip(a) == strip(b)
    assert strip(a) != strip(c)


@pytest.mark.parametrize("name", NAMES)
def test_time_limit_is_honoured_on_an_unsolvable_scene(name):
    t0 = time.perf_counter()
    solution = solve(sealed_scene(), planner_options(name, seed=0, time_limit=1.5))
    assert time.perf_counter() - t0 < 1.5 + 1.0
    assert not solution.solved and not solution.result.edges
    stats = solution.document["stats"]
    assert stats["ompl_status"] != "Exact solution" and stats["best_distance"] > 0
    assert stats["iterations"] > 0 and solution.document["actions"] == []


def test_controls_follow_the_ranges_of_random_actions():
    scene = krex_scene()  # the goal 6 m away: no early solution cuts the sample short
    robot = make_robot(scene, 0.01)
    (params, (d_low, d_high)) = control_ranges(robot)
    assert set(params) == {"v", "steer"}
    # the hook describes what random_actions draws ...
    drawn = robot.random_actions(np.random.default_rng(0), 2000)
    for key, (low, high) in params.items():
        values = np.array([a.params[key] for a in drawn])
        assert values.min() >= low and values.max() <= high
        assert values.min() < low + 0.01 * (high - low) and values.max() > high - 0.01 * (high - low)
    steps = np.array([a.steps for a in drawn])
    assert steps.min() == round(d_low / 0.01) and steps.max() == round(d_high / 0.01)
    # ... and the OMPL planners propagate controls from the same box
    for name in NAMES:
        seen = []
        original = robot.controls

        def recording(actions, start, seen=seen, original=original):
            seen.extend(actions)
            return original(actions, start)

        robot.controls = recording
        with World(scene, robot) as world:
            plan_baseline(scene, robot, world, world.start_config(), planner_options(name, seed=1, max_iterations=150))
        del robot.controls
        assert len(seen) >= 100 and all(a.type == "random" for a in seen)
        for key, (low, high) in params.items():
            values = np.array([a.params[key] for a in seen])
            assert values.min() >= low and values.max() <= high
            assert values.min() < low + 0.1 * (high - low) and values.max() > high - 0.1 * (high - low)
            assert abs(values.mean() - (low + high) / 2) < 0.15 * (high - low)
        steps = np.array([a.steps for a in seen])
        assert steps.min() >= round(d_low / 0.01) and steps.max() <= round(d_high / 0.01)
        assert abs(steps.mean() * 0.01 - (d_low + d_high) / 2) < 0.4


def test_cli_plans_with_a_baseline(tmp_path, capsys):
    out = tmp_path / "path.json"
    code = main(
        ["plan", "krex-easy-1", "--planner", "ompl-kpiece", "--max-iterations", "5", "--out", str(out), "--quiet"]
    )
    text = capsys.readouterr().out
    assert code in (0, 1) and "ompl-kpiece" in text
    doc = json.loads(out.read_text())
    assert doc["planner"]["name"] == "ompl-kpiece" and doc["stats"]["iterations"] == 5


def test_vector_parameters_and_missing_hooks():
    from types import SimpleNamespace

    from rearrange.baselines import _Controls, _Layout

    arm = SimpleNamespace(
        type="arm",
        dof=7,
        angle_dims=(),
        planar_base=False,
        timestep=0.005,
        random_action_bounds=lambda: ({"qdot": ([-1.0] * 7, [1.0] * 7)}, (0.5, 5.0)),
    )
    controls = _Controls(arm)
    assert controls.n == 7 and controls.low == [-1.0] * 7
    action = controls.action([0.1 * i for i in range(7)] + [1.0])
    assert action.type == "random" and action.params == {"qdot": [0.1 * i for i in range(7)]} and action.steps == 200
    with pytest.raises(ValueError, match="config_bounds"):
        _Layout(krex_scene(), arm)
    with pytest.raises(ValueError, match="random_action_bounds"):
        _Controls(SimpleNamespace(type="bare", timestep=0.01))


class NoOpOrStep:
    """A stand-in world: a control driving forward moves the box 0.5 m toward the goal with all its steps
    valid; one driving backward is cut after its first step and settles exactly where it started (as an
    arm's random action that ramps up from rest does)."""

    reason_names = World.reason_names

    def simulate(self, starts, controls, deadline=None, clock=None):
        start, rows = np.array(starts[0], float), controls[0]
        forward = rows[0, 3] > 0  # the car's commanded x velocity at heading 0
        end = start.copy()
        if forward:
            end[3] += 0.5
        steps = len(rows) if forward else 1
        return SimpleNamespace(
            valid_steps=np.array([steps]),
            reason=np.array([0]),
            ok=np.array([True]),
            end=end[None],
            steps_simulated=len(rows),
            physics_seconds=0.0,
            thread_seconds=0.0,
        )


@pytest.mark.parametrize("name", NAMES)
def test_a_candidate_that_ends_where_it_started_leaves_the_path_untouched(name):
    scene = easy_scene()
    robot = make_robot(scene, 0.01)
    start = np.array([2.0, 5.0, 0.0, 4.35, 5.0, 0.0])
    result = plan_baseline(scene, robot, NoOpOrStep(), start, planner_options(name, seed=3, max_iterations=400))
    assert result.solved
    # every edge is a forward control, kept whole: none was given a no-op's single step
    for edge in result.edges:
        (action,) = edge.actions
        assert action.params["v"] > 0 and action.steps > 1
    assert result.stats.discarded_candidates > 0  # the backward candidates, which went nowhere


def test_sst_and_pdst_cannot_be_made_from_python():
    # Why there is no ompl-sst or ompl-pdst: OMPL's Python bindings export both classes without a
    # constructor. If a later OMPL can make them, this fails, and they can join BASELINES.
    from ompl import base as ob
    from ompl import control as oc

    space = ob.SE2StateSpace()
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    controls = oc.RealVectorControlSpace(space, 2)
    controls.setBounds(bounds)
    si = oc.SpaceInformation(space, controls)
    for made in ("RRT", "KPIECE1", "EST"):
        assert getattr(oc, made)(si).getName() == made
    for name in ("SST", "PDST"):
        with pytest.raises(TypeError):
            getattr(oc, name)(si)
    assert "ompl-sst" not in PLANNERS and "ompl-pdst" not in PLANNERS
