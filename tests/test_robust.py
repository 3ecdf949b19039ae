"""Robust planning (`rearrange.robust`, `plan --robust`): margins in the validity check, the goal margin, the
funnel test and selection over perturbed worlds (successive rejects among rejected solutions)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from conftest import krex_scene, run_cli, scene_toml
from rearrange.ensemble import Ensemble, draw_worlds
from rearrange.options import OptionsError
from rearrange.planner import Search, planner_options
from rearrange.robots import Action, make_robot
from rearrange.robust import (
    FUNNEL_SEED,
    SELECTION_SEED,
    RobustOptions,
    _retire_subtree,
    solve_robust,
    successive_rejects,
)
from rearrange.robustness import count_successes
from rearrange.scene import MovableObject, Obstacle
from rearrange.world import World, physics_for

BOX = MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0)


def _drive(scene, physics, steps: int):
    """The car at (2, 5) driving straight ahead at 0.5 m/s for `steps` steps."""
    robot = make_robot(scene, physics.timestep)
    with World(scene, robot, physics) as world:
        start = world.start_config()
        controls = robot.controls([Action("random", {"v": 0.5, "steer": 0.0}, steps)], start[:3])
        return world.simulate(start[None], [controls])


def test_a_clearance_makes_passing_close_to_a_wall_invalid():
    # a wall along the lane whose face is 3 cm above the car's side (the car is 0.8 m wide, at y = 5)
    wall = Obstacle("wall", "box", (4.0, 0.3), (5.0, 5.4 + 0.03 + 0.15, 0.0))
    scene = krex_scene(objects=(MovableObject("box", "box", (0.5, 0.5), (12.0, 8.0, 0.0)),), obstacles=(wall,))
    physics = physics_for(scene)
    assert _drive(scene, physics, 600).valid_steps[0] == 600
    near = _drive(scene, replace(physics, clearance=0.05), 600)
    assert near.valid_steps[0] < 600
    assert near.reason[0] == 1  # "obstacle"
    assert _drive(scene, replace(physics, clearance=0.02), 600).valid_steps[0] == 600


def test_a_surface_clearance_keeps_the_arm_off_the_table_and_leaves_the_scene_obstacles_alone():
    from rearrange.loader import load_scene

    herb = load_scene("herb-easy-1")  # the arm's tool 7 cm above the table, held still
    physics = replace(physics_for(herb), nthread=1)
    robot = make_robot(herb, physics.timestep)

    def held(physics):
        with World(herb, robot, physics) as world:
            start = world.start_config()
            return world.simulate(start[None], [robot.hold_control(start[: robot.dof])[None]])

    assert held(physics).ok[0]
    assert held(replace(physics, clearance=0.08)).ok[0]  # the table is not one of the scene's obstacles
    over = held(replace(physics, surface_clearance=0.08))  # more than the tool's height above the table
    assert not over.ok[0] and over.reason[0] == 1  # "obstacle"
    # the car's scene has no surface: a wall 3 cm from the car's side is passed as without a margin
    wall = Obstacle("wall", "box", (4.0, 0.3), (5.0, 5.4 + 0.03 + 0.15, 0.0))
    scene = krex_scene(objects=(MovableObject("box", "box", (0.5, 0.5), (12.0, 8.0, 0.0)),), obstacles=(wall,))
    assert _drive(scene, replace(physics_for(scene), surface_clearance=0.05), 600).valid_steps[0] == 600


def test_a_tracking_share_counts_a_car_slowed_by_a_heavy_box_as_blocked_and_not_one_with_a_light_box():
    def push(mass, share):
        scene = krex_scene(objects=(MovableObject("box", "box", (0.5, 0.5), (3.5, 5.0, 0.0), mass),))
        return _drive(scene, replace(physics_for(scene), tracking_share=share), 800)

    assert push(150.0, 1.0).valid_steps[0] == 800  # slowed, within the physical tolerance
    heavy = push(150.0, 0.2)
    assert heavy.valid_steps[0] < 800 and heavy.reason[0] == 5  # "robot": it lags more than a fifth of it
    assert push(10.0, 0.2).valid_steps[0] == 800


def test_a_clearance_keeps_footprints_away_from_the_bounds():
    scene = krex_scene(objects=(MovableObject("box", "box", (0.5, 0.5), (8.0, 8.0, 0.0)),))
    physics = physics_for(scene)
    # 12.2 m ahead from x = 2, the car's front (0.6 m ahead of its centre) stops at 14.8, 0.2 m inside the bounds
    assert _drive(scene, physics, 2440).valid_steps[0] == 2440
    out = _drive(scene, replace(physics, clearance=0.3), 2440)
    assert out.valid_steps[0] < 2440 and out.reason[0] == 2  # "bounds"


def test_a_share_of_the_travel_is_given_up_when_truncated():
    # the wall's face is 2 m ahead of the car's front: it touches after 400 steps of 5 mm
    wall = Obstacle("wall", "box", (0.3, 4.0), (4.6 + 0.15, 5.0, 0.0))
    scene = krex_scene(objects=(MovableObject("box", "box", (0.5, 0.5), (12.0, 8.0, 0.0)),), obstacles=(wall,))
    physics = physics_for(scene)
    plain = _drive(scene, physics, 600).valid_steps[0]
    shared = _drive(scene, replace(physics, backoff_share=0.1), 600).valid_steps[0]
    assert 390 <= plain <= 400  # 5 steps of back-off before the first touching step
    assert shared == pytest.approx(plain - 0.1 * (plain + 5), abs=2)


def test_robust_options_are_checked():
    with pytest.raises(OptionsError, match="clearance"):
        RobustOptions(clearance=-0.1)
    with pytest.raises(OptionsError, match="worlds"):
        RobustOptions(worlds=2.5)
    with pytest.raises(OptionsError, match="goal_margin"):
        RobustOptions(goal_margin=1.0)


def test_the_goal_margin_ends_the_box_well_inside_the_goal():
    scene = krex_scene(objects=(BOX,))
    options = planner_options("hybrid", seed=1, time_limit=30.0)
    solution = solve_robust(scene, options, robust=RobustOptions(goal_margin=0.5, worlds=0))
    assert solution.solved
    x, y = solution.replay.configs[-1][3:5]
    assert math.hypot(x - 12.0, y - 5.0) <= 0.25  # half the 0.5 m radius
    physics = solution.document["planner"]["physics"]
    assert physics["clearance"] == 0.05 and physics["backoff_share"] == 0.1


def test_the_chosen_solution_is_scored_on_its_own_worlds():
    scene = krex_scene(objects=(BOX,))
    options = planner_options("hybrid", seed=2, time_limit=30.0)
    solution = solve_robust(scene, options, robust=RobustOptions(worlds=8, solutions=0))
    assert solution.solved
    st = solution.stats
    assert st.robust_solutions >= 1
    # without successive rejects, replayed again in the worlds it was scored on (4 or all 8), drawn
    # independently here, the path scores what the planner says
    assert st.robust_worlds in (4, 8)
    edges = [list(e.actions) for e in solution.result.edges]
    starts = [solution.result.start] + [e.config for e in solution.result.edges[:-1]]
    draws = draw_worlds(scene, scene.uncertainty, st.robust_worlds, SELECTION_SEED + 2)
    with Ensemble(scene, solution.robot, draws, physics_for(scene)) as ensemble:
        assert count_successes(ensemble, edges, starts) == st.robust_successes


def test_the_same_seed_gives_the_same_robust_plan():
    scene = krex_scene(objects=(BOX,), obstacles=(Obstacle("wall", "box", (0.3, 3.0), (9.0, 6.0, 0.0)),))
    # budgets are counts: no time limit reached, so the plan cannot depend on the machine's load
    options = planner_options("hybrid", seed=4, time_limit=1e9, max_iterations=3000)
    robust = RobustOptions(worlds=4, accept=1.0, extra_search=2.0)
    one, other = (solve_robust(scene, options, robust=robust) for _ in range(2))
    assert one.document["actions"] == other.document["actions"]
    assert one.stats.iterations == other.stats.iterations < 3000


def test_a_start_close_to_a_wall_lowers_the_clearance():
    # the car's side is 2 cm from a wall: a 5 cm clearance would make its start invalid
    wall = Obstacle("wall", "box", (4.0, 0.3), (2.0, 5.4 + 0.02 + 0.15, 0.0))
    scene = krex_scene(objects=(BOX,), obstacles=(wall,))
    options = planner_options("hybrid", seed=0, time_limit=30.0)
    solution = solve_robust(scene, options, robust=RobustOptions(worlds=0))
    clearance = solution.document["planner"]["physics"]["clearance"]
    assert 0.0 < clearance < 0.02
    assert solution.solved


def test_cli_plan_robust_and_replay(tmp_path, capsys):
    scene_file = tmp_path / "scene.toml"
    scene_file.write_text(scene_toml(krex_scene(objects=(BOX,))))
    out = tmp_path / "p.json"
    code, stdout, _ = run_cli(capsys, "plan", str(scene_file), "--robust", "--seed", "3", "--out", str(out), "--quiet")
    assert code == 0, stdout
    doc = json.loads(out.read_text())
    assert doc["planner"]["robust"]["worlds"] == 16
    assert doc["planner"]["robust"]["solutions"] == 4 and doc["planner"]["robust"]["budget"] == 64
    assert doc["stats"]["robust_worlds"] >= 8
    code, _, _ = run_cli(capsys, "replay", str(out))
    assert code == 0
    code, stdout, _ = run_cli(capsys, "robustness", str(out), "--trials", "4")
    assert code == 0 and "/4 perturbed worlds" in stdout


def test_a_retired_subtree_is_never_nearest():
    scene = krex_scene(objects=(BOX,))
    robot = make_robot(scene, 0.01)
    search = Search(scene, robot, None, planner_options("hybrid"))
    tree = search.new_tree(np.array([2.0, 5.0, 0.0, 6.0, 5.0, 0.0]))
    middle = tree.add(np.array([8.0, 5.0, 0.0, 9.0, 5.0, 0.0]), 0, ())
    below = tree.add(np.array([11.0, 5.0, 0.0, 12.0, 5.0, 0.0]), middle, ())
    beside = tree.add(np.array([8.0, 2.0, 0.0, 9.0, 2.0, 0.0]), 0, ())
    assert tree.nearest(np.array([11.0, 5.0, 0.0, 12.0, 5.0, 0.0])) == below
    _retire_subtree(tree, middle)
    assert tree.nearest(np.array([11.0, 5.0, 0.0, 12.0, 5.0, 0.0])) == beside
    assert tree.nearest(np.array([8.0, 5.0, 0.0, 9.0, 5.0, 0.0])) in (0, beside)


def test_controls_that_end_early_give_up_the_share_too():
    scene = krex_scene(objects=(MovableObject("box", "box", (0.5, 0.5), (12.0, 8.0, 0.0)),))
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)

    class EndsEarly:
        """100 steps asked for, but the plan ends after 60 (as an arm's does at a joint limit)."""

        steps = 100

        def __init__(self, rows):
            self._rows = rows

        def segment(self, begin, end):
            return self._rows[begin : min(end, 60)]

    start = np.array([2.0, 5.0, 0.0, 12.0, 8.0, 0.0])
    rows = robot.controls([Action("random", {"v": 0.5, "steer": 0.0}, 100)], start[:3])
    for share, kept in ((0.0, 60), (0.1, 54)):
        with World(scene, robot, replace(physics, backoff_share=share)) as world:
            assert world.simulate(start[None], [EndsEarly(rows)]).valid_steps[0] == kept


def _scripted(rates: list[float]):
    """Arms that succeed on pull j iff (j * 7) % 10 < 10 * rate (each rate a multiple of 0.1): exactly
    `rate` of every 10 consecutive pulls, the same whichever pulls are asked for; and the calls made."""
    calls: list[tuple[int, int, int]] = []

    def pull(arm: int, first: int, count: int) -> int:
        calls.append((arm, first, count))
        return sum((j * 7) % 10 < round(10 * rates[arm]) for j in range(first, first + count))

    return pull, calls


def test_successive_rejects_keeps_the_best_arm_and_spends_the_budget_by_phases():
    pull, calls = _scripted([0.5, 0.9, 0.2, 0.7])
    out = successive_rejects(pull, 4, 100)
    assert out.chosen == 1
    # logbar(4) = 1/2 + 1/2 + 1/3 + 1/4 = 19/12; n_k = ceil(96 / (19/12 (5 - k))): 16, 21, 31
    assert sorted(out.pulls) == [16, 21, 31, 31]
    assert out.pulls[2] == 16 and out.pulls[0] == 21  # the worst dropped first, then the next worst
    assert out.spent == 99 <= 100
    assert out.successes[1] == sum((j * 7) % 10 < 9 for j in range(31))
    # every arm's pulls asked for once each, in order
    for arm in range(4):
        asked = [(first, count) for a, first, count in calls if a == arm]
        assert [f for f, _ in asked] == [0, *np.cumsum([c for _, c in asked])[:-1].tolist()]


def test_successive_rejects_counts_the_pulls_made_before():
    pull, calls = _scripted([0.3, 0.6])
    # logbar(2) = 1: n_1 = ceil((40 - 2) / 2) = 19; 8 pulls of each were made already
    out = successive_rejects(pull, 2, 40, pulled=[8, 8], won=[2, 5])
    assert out.pulls == [19, 19] and out.spent == 22
    assert calls == [(0, 8, 11), (1, 8, 11)]
    assert out.chosen == 1
    assert out.successes[0] == 2 + sum((j * 7) % 10 < 3 for j in range(8, 19))


def test_successive_rejects_drops_the_later_of_equal_arms():
    pull, _ = _scripted([0.5, 0.5, 0.5])
    assert successive_rejects(pull, 3, 30).chosen == 0
    assert successive_rejects(pull, 1, 30).chosen == 0  # one arm: nothing to pull
    assert successive_rejects(pull, 2, 1).pulls == [0, 0]  # a budget below the arms' count pulls nothing


@pytest.mark.parametrize(
    ("key", "value"),
    [("solutions", -1), ("budget", 2.5), ("funnel", True), ("funnel_accept", 1.5), ("goal_push", -0.1)],
)
def test_the_selection_and_funnel_options_are_checked(key, value):
    with pytest.raises(OptionsError, match=key) as err:
        RobustOptions(**{key: value})
    assert "\n" not in str(err.value)


def test_successive_rejects_chooses_among_the_rejected_solutions_and_the_last_edge_funnels():
    scene = krex_scene(objects=(BOX,), obstacles=(Obstacle("wall", "box", (0.3, 3.0), (9.0, 6.0, 0.0)),))
    options = planner_options("hybrid", seed=0, time_limit=30.0)
    robust = RobustOptions(
        worlds=4, accept=1.0, extra_search=3.0, solutions=2, budget=20, funnel=4, funnel_accept=1.0, goal_push=0.0
    )
    solution = solve_robust(scene, options, robust=robust)
    assert solution.solved
    st = solution.stats
    assert st.robust_solutions == 2  # both rejected (accept 1.0), so successive rejects chose between them
    assert st.robust_worlds == 9  # two arms: logbar(2) = 1, n_1 = ceil((20 - 2) / 2)
    edges = [list(e.actions) for e in solution.result.edges]
    starts = [solution.result.start] + [e.config for e in solution.result.edges[:-1]]
    draws = draw_worlds(scene, scene.uncertainty, 9, SELECTION_SEED + 0)
    with Ensemble(scene, solution.robot, draws, physics_for(scene)) as ensemble:
        assert count_successes(ensemble, edges, starts) == st.robust_successes
    # the last edge, replayed from its start in the 4 funnel worlds with their object offsets, ends in the goal
    parent = starts[-1]
    draws = draw_worlds(scene, scene.uncertainty, 4, FUNNEL_SEED + 0)
    with Ensemble(scene, solution.robot, draws, physics_for(scene)) as ensemble:
        configs = np.repeat(parent[None], 4, axis=0)
        configs[:, 3:6] += np.stack([d.offsets[0] for d in draws])
        out = ensemble.run(np.arange(4), configs, edges[-1], planned=parent)
    assert out.ok.all()
    assert all(math.hypot(x - 12.0, y - 5.0) <= 0.5 for x, y in out.end[:, 3:5])
    assert st.robust_funnel_rejects is not None
