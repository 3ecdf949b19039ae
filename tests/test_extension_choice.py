"""The extension step against hand-built batches whose answer is known, and the planner's random choices
(p_rand, goal bias, transit and target shares) within binomial bounds."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from conftest import krex_scene
from rearrange import planner_options
from rearrange.options import CLOCKS
from rearrange.planner import (
    MetricWeights,
    Search,
    closest_candidate,
    draw_candidates,
    extend,
    plan_with,
    primitive_candidate,
    sample_configuration,
)
from rearrange.policy import ARMS
from rearrange.robots import make_robot, start_configuration
from rearrange.scene import MovableObject
from rearrange.world import Rollouts
from test_goals import config as goal_config
from test_goals import scene_with


def batch(ends, ok, valid_steps=None, qpos=None, reasons=None, seconds=(0.0, 0.0)):
    """A hand-built roll-out batch: candidate i ends at `ends[i]` (valid if `ok[i]`)."""
    ends = np.asarray(ends, float)
    n = len(ends)
    valid_steps = np.asarray(valid_steps if valid_steps is not None else [10 * bool(k) for k in ok], int)
    if qpos is None:
        qpos = [np.repeat(ends[i][None], max(int(valid_steps[i]), 1), axis=0) for i in range(n)]
    return Rollouts(
        valid_steps=valid_steps,
        reason=np.array(reasons if reasons is not None else [0 if k else 1 for k in ok]),
        ok=np.asarray(ok, bool),
        end=ends,
        qpos=qpos,
        steps_simulated=int(valid_steps.sum()),
        physics_seconds=seconds[0],
        thread_seconds=seconds[1],
    )


def recording(rollouts, columns):
    """`rollouts` as a propagator asked to record only the configuration `columns` of each step gives them."""
    if columns is None:
        return rollouts
    return dataclasses.replace(rollouts, qpos=[np.asarray(q)[:, columns] for q in rollouts.qpos])


def identity(configs):
    return np.asarray(configs, float)


def test_the_valid_candidate_nearest_x_rand_is_chosen_not_the_first():
    ends = [[5.0, 5.0], [2.1, 2.0], [1.0, 9.0], [2.4, 2.3], [3.0, 3.0]]
    x_rand = np.array([2.0, 2.0])
    # candidate 1 is nearest of all but invalid; of the valid ones 3 is nearest (0.5 away), 4 next (1.41)
    assert closest_candidate(identity, batch(ends, [True, False, True, True, True]), x_rand) == 3
    assert closest_candidate(identity, batch(ends, [True, True, True, True, True]), x_rand) == 1
    assert closest_candidate(identity, batch(ends, [True, False, True, False, True]), x_rand) == 4
    assert closest_candidate(identity, batch(ends, [False] * 5), x_rand) is None


def test_the_choice_is_made_in_the_metric_it_is_given():
    ends = [[0.0, 3.0], [2.0, 0.0]]  # from x_rand = (0, 0): 3 along y, 2 along x
    x_rand = np.zeros(2)
    assert closest_candidate(identity, batch(ends, [True, True]), x_rand) == 1
    assert closest_candidate(lambda c: c * [1.0, 0.1], batch(ends, [True, True]), x_rand) == 0  # y counts little
    # nearest by difference, not by anything else: x_rand on the second of two ends
    assert closest_candidate(identity, batch([[0.0, 0.0], [3.0, 3.0]], [True, True]), np.array([3.0, 3.0])) == 1


class ScriptedWorld:
    """A propagator that answers each batch with the next hand-built roll-outs, and records what it got."""

    reason_names = ("ok", "obstacle", "bounds", "penetration", "unstable", "robot")

    def __init__(self, *answers):
        self.answers = list(answers)
        self.batches = []

    def simulate(self, starts, controls, deadline=None, clock=None, *, columns=None):
        self.batches.append([c.steps if hasattr(c, "steps") else len(c) for c in controls])
        self.lazy = all(hasattr(c, "segment") for c in controls)
        self.deadline = deadline
        answer = self.answers.pop(0)
        self.returned = recording(answer(self.batches[-1]) if callable(answer) else answer, columns)
        return self.returned


GOAL = (12.0, 5.0)


def planned(world, keep="nearest", goal_test="end", k=5, max_iterations=1, scene=None, **extra):
    """One extension of the robot-centric planner (every candidate a random control) on `world`."""
    scene = scene or krex_scene()
    robot = make_robot(scene, 0.01)
    start = start_configuration(scene, robot)
    options = planner_options(
        "robot-centric",
        seed=3,
        k=k,
        keep=keep,
        goal_test=goal_test,
        goal_bias=0.0,
        max_iterations=max_iterations,
        **{key: value for key, value in extra.items() if key not in ("progress", "should_stop")},
    )
    hooks = {key: extra[key] for key in ("progress", "should_stop") if key in extra}
    return plan_with(scene, robot, world, start, options, **hooks), start


def config(car, box):
    return [*car, *box, 0.0]


FAR = config((1000.0, 1000.0, 0.0), (1000.0, 1000.0))  # nearer to no x_rand in the bounds than anything inside


@pytest.mark.parametrize("keep", ["nearest", "valid"])
def test_the_plan_takes_the_candidate_nearest_x_rand_and_cuts_it_where_it_became_invalid(keep):
    at_goal = config((10.5, 5.0, 0.0), GOAL)
    world = ScriptedWorld(batch([FAR, at_goal, FAR, at_goal, FAR], [True, False, True, True, True], [40, 0, 40, 7, 40]))
    result, start = planned(world, keep=keep)
    assert result.solved and len(result.edges) == 1
    (edge,) = result.edges
    assert edge.config == pytest.approx(at_goal)
    assert sum(a.steps for a in edge.actions) == 7  # cut after its 7 valid steps
    assert {a.type for a in edge.actions} == {"random"}
    assert result.stats.truncated_candidates == 1 and result.stats.discarded_candidates == 1
    assert result.stats.nodes == 2  # the goal node ends the search before the others join


def test_keep_valid_adds_every_valid_candidate_that_moved_and_keep_nearest_only_one():
    scene = krex_scene()
    still = start_configuration(scene, make_robot(scene, 0.01))  # x_near: the tree's only node
    far = [config((1000.0 + d, 1000.0, 0.0), (1000.0, 1000.0)) for d in range(3)]
    # the candidate that stays where it started is the only one inside the bounds, so it is the nearest
    for keep, nodes in (("nearest", 2), ("valid", 1 + 1 + 3)):
        world = ScriptedWorld(batch([far[0], still, far[1], FAR, far[2]], [True, True, True, False, True]))
        result, _ = planned(world, keep=keep)
        assert not result.solved
        assert result.stats.nodes == nodes, keep
        assert result.stats.best_distance == pytest.approx(5.5)  # the box at x = 6, the goal disk from 11.5
    # a candidate that did not move joins the tree only if it is the chosen one
    world = ScriptedWorld(batch([still, still, far[0], still], [True, True, True, True]))
    result, _ = planned(world, keep="valid", k=4)
    assert result.stats.nodes == 1 + 1 + 1


def test_a_candidate_that_passes_through_the_goal_wins_and_is_cut_where_it_enters():
    # Candidate 1 is the nearest; candidate 3 ends past the goal but passes through it at its 4th step. With
    # goal_test "all" the planner takes 3, cut after those 4 steps, and rolls the cut out again to check it.
    passing = np.array([config((9.0 + 0.1 * t, 5.0, 0.0), (10.9 + 0.2 * t, 5.0)) for t in range(10)])
    nearest = config((4.0, 5.0, 0.0), (6.0, 5.0))
    ends = [FAR, nearest, FAR, passing[-1], FAR]
    qpos = [np.array([e]) for e in ends[:3]] + [passing, np.array([FAR])]
    cut_end = config((9.3, 5.0, 0.0), GOAL)
    world = ScriptedWorld(
        batch(ends, [True, True, True, True, True], [1, 1, 1, 10, 1], qpos),
        batch([cut_end], [True], [4]),
    )
    result, _ = planned(world, goal_test="all")
    assert result.solved and len(result.edges) == 1
    assert result.edges[0].config == pytest.approx(cut_end)
    assert sum(a.steps for a in result.edges[0].actions) == 4
    assert world.batches[1] == [4]  # the cut candidate alone, 4 steps

    # with the paper's rule (the goal test at the chosen candidate's end) the nearest one is taken instead
    world = ScriptedWorld(batch(ends, [True, True, True, True, True], [1, 1, 1, 10, 1], qpos))
    result, _ = planned(world, goal_test="end")
    assert not result.solved and result.stats.nodes == 2


def test_an_extension_with_no_valid_candidate_adds_nothing():
    world = ScriptedWorld(batch([FAR] * 5, [False] * 5), batch([FAR] * 5, [False] * 5))
    result, _ = planned(world, max_iterations=2)
    assert not result.solved
    assert result.stats.nodes == 1 and result.stats.failed_extensions == 2
    assert result.stats.candidates == 10 and result.stats.discarded_candidates == 10


def binomial_bounds(n, p, sigmas=5.0):
    sd = math.sqrt(n * p * (1 - p))
    return n * p - sigmas * sd, n * p + sigmas * sd


def two_box_scene():
    return krex_scene(
        objects=(
            MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0),
            MovableObject("other", "cylinder", (0.3,), (8.0, 2.0, 0.0), 5.0),
        )
    )


@pytest.mark.parametrize("p_rand", [0.0, 0.3, 1.0])
def test_the_share_of_random_candidates_is_p_rand(p_rand):
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(5)
    options = planner_options("hybrid", p_rand=p_rand)
    x_near = start_configuration(scene, robot)
    total = random = 0
    for _ in range(300):
        x_rand = sample_configuration(rng, robot, scene, 0.0, 0)
        candidates, n_random = draw_candidates(rng, robot, scene, x_near, x_rand, 0, options)
        assert len(candidates) == 10  # k
        assert n_random == sum(len(c) == 1 and c[0].type == "random" for c in candidates)
        total += len(candidates)
        random += n_random
    low, high = binomial_bounds(3000, p_rand)
    assert low <= random <= high


def primitive_kind(candidate, target: str) -> tuple[bool, bool]:
    """Whether a primitive candidate is a push (else a transit) and whether it pushes `target`; its form is
    checked: a single transit, or a push after at most one transit."""
    if candidate[-1].type == "push":
        assert [a.type for a in candidate[:-1]] in (["transit"], [])
        return True, candidate[-1].object == target
    assert [a.type for a in candidate] == ["transit"]
    return False, False


def test_primitive_candidates_are_transits_and_pushes_in_the_set_shares():
    # transit_probability 0.2; a push aims at the goal's object with probability 0.7, else at a uniformly
    # chosen object (this one again half the time): 0.7 + 0.3 / 2 = 0.85 of the pushes
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(6)
    options = planner_options("object-centric")
    x_near = start_configuration(scene, robot)
    transits = pushes = target_pushes = 0
    for _ in range(300):
        x_rand = sample_configuration(rng, robot, scene, 0.0, 0)
        candidates, n_random = draw_candidates(rng, robot, scene, x_near, x_rand, 0, options)
        assert n_random == 0
        for c in candidates:
            if c:
                push, hit = primitive_kind(c, "box")
                pushes, transits, target_pushes = pushes + push, transits + (not push), target_pushes + hit
    n = transits + pushes
    assert n >= 2990  # an empty candidate needs x_rand on x_near
    low, high = binomial_bounds(n, 0.2)
    assert low <= transits <= high
    low, high = binomial_bounds(pushes, 0.85)
    assert low <= target_pushes <= high


def test_goal_biased_samples_put_the_goal_object_uniformly_in_the_goal_disk():
    # With goal bias 0.3 the box lands in the goal disk (radius 0.5 in 15 x 10 m) by the bias or by chance:
    # 0.3 + 0.7 * pi 0.5^2 / 150 = 0.30367 of the samples. Uniform over the disk: half of those within
    # 0.5 / sqrt(2) of the centre.
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(7)
    n = 4000
    samples = np.array([sample_configuration(rng, robot, scene, 0.3, 0) for _ in range(n)])
    assert samples.shape == (n, 3 + 3 * 2)
    distance = np.hypot(samples[:, 3] - 12.0, samples[:, 4] - 5.0)
    inside = distance <= 0.5
    low, high = binomial_bounds(n, 0.30367)
    assert low <= inside.sum() <= high
    low, high = binomial_bounds(int(inside.sum()), 0.5)
    assert low <= np.sum(distance <= 0.5 / math.sqrt(2)) <= high
    # everything else uniform over the bounds and the circle
    for column, (lo, hi) in ((0, (0, 15)), (1, (0, 10)), (6, (0, 15)), (7, (0, 10))):
        values = samples[:, column]
        assert values.min() >= lo and values.max() <= hi
        low, high = binomial_bounds(n, 0.5)
        assert low <= np.sum(values < (lo + hi) / 2) <= high
    for column in (2, 5, 8):  # headings
        assert samples[:, column].min() >= -math.pi and samples[:, column].max() <= math.pi
        assert low <= np.sum(samples[:, column] < 0) <= high
    # the other object is never biased
    assert np.sum(np.hypot(samples[:, 6] - 12.0, samples[:, 7] - 5.0) <= 0.5) < 40


def test_no_goal_bias_places_the_goal_object_in_the_disk_only_by_chance():
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(8)
    samples = np.array([sample_configuration(rng, robot, scene, 0.0, 0) for _ in range(4000)])
    inside = np.hypot(samples[:, 3] - 12.0, samples[:, 4] - 5.0) <= 0.5
    low, high = binomial_bounds(4000, math.pi * 0.25 / 150)
    assert max(low, 0) <= inside.sum() <= high


ROBOT_ONLY = MetricWeights(robot=1.0, robot_heading=0.0, objects=0.0, object_heading=0.0, target=0.0)


def test_the_search_counts_what_it_did():
    # Three extensions of five random candidates each, the first always chosen (the only car in the bounds).
    # Batch 1: candidates 1 (obstacle) and 2 (bounds) discarded, 0 and 3 cut at an obstacle; batch 2: 4
    # discarded (robot), 0 cut; batch 3: all whole.
    def first(lengths):
        steps = [7, 0, 0, 20, 20]
        return batch(
            [config((5.0, 5.0, 0.0), (6.0, 5.0)), FAR, FAR, FAR, FAR],
            [True, False, False, True, True],
            steps,
            reasons=[1, 1, 2, 1, 0],
            seconds=(0.25, 0.375),
        )

    def second(lengths):
        steps = [3, 1, 1, lengths[3], 0]
        return batch(
            [config((6.0, 5.0, 0.0), (7.0, 5.0)), FAR, FAR, FAR, FAR],
            [True, True, True, True, False],
            steps,
            reasons=[1, 0, 0, 0, 5],
            seconds=(0.5, 0.625),
        )

    def third(lengths):
        return batch([config((7.0, 5.0, 0.0), (7.0, 5.0)), FAR, FAR, FAR, FAR], [True] * 5, lengths)

    world = ScriptedWorld(first, second, third)
    reports = []
    result, _ = planned(world, keep="nearest", max_iterations=3, progress=reports.append, weights=ROBOT_ONLY)
    stats = result.stats.to_json()
    assert not result.solved
    assert stats["iterations"] == 3 and stats["candidates"] == 15
    assert stats["random_candidates"] == 15 and stats["primitive_candidates"] == 0
    assert stats["discarded_candidates"] == 3 and stats["failed_extensions"] == 0
    assert stats["truncated_candidates"] == 2  # candidate 0 twice (a random action is 50 steps or more)
    assert stats["invalid_reasons"] == {"obstacle": 4, "bounds": 1, "robot": 1}  # cut ones count too
    assert stats["physics_steps"] == (7 + 20 + 20) + (3 + 1 + 1 + world.batches[1][3]) + sum(world.batches[2])
    assert stats["physics_time"] == pytest.approx(0.75) and stats["physics_thread_time"] == pytest.approx(1.0)
    assert stats["nodes"] == 4 and stats["best_distance"] == pytest.approx(12.0 - 7.0 - 0.5)
    assert world.lazy  # the car makes its controls lazily
    assert world.deadline is not None and 0 < world.deadline - time.perf_counter() <= 60.0
    # progress: at the start (iteration 0, the root alone) and at the end (what the stats say)
    assert reports[0].iterations == 0 and reports[0].nodes == 1 and reports[0].best_distance == pytest.approx(5.5)
    assert reports[0].elapsed >= 0.0
    last = reports[-1]
    assert (last.iterations, last.nodes, last.best_distance) == (3, 4, pytest.approx(4.5))
    assert last.elapsed == stats["plan_time"]


def test_the_search_stops_at_its_time_limit_or_when_asked():
    result, _ = planned(ScriptedWorld(), time_limit=0.0, max_iterations=None)
    assert not result.solved and result.stats.iterations == 0 and result.stats.nodes == 1
    calls = []
    world = ScriptedWorld(*[batch([FAR] * 5, [False] * 5)] * 3)
    result, _ = planned(world, max_iterations=None, should_stop=lambda: calls.append(1) or len(calls) > 3)
    assert result.stats.iterations == 3 and not result.solved


class SleepyWorld(ScriptedWorld):
    """A propagator whose every roll-out takes 0.1 s of wall time and no CPU time, and whose candidates all
    end invalid at once; it records the clock it was given."""

    def simulate(self, starts, controls, deadline=None, clock=None, *, columns=None):
        self.clock = clock
        time.sleep(0.1)
        return batch([FAR] * len(controls), [False] * len(controls))


@pytest.mark.parametrize("clock", ["wall", "cpu"])
def test_the_time_limit_is_measured_on_the_chosen_clock(clock):
    # 20 extensions sleep 2 s in all: on the wall clock a 0.45 s limit stops the search after at most 5 of them; on
    # the CPU clock the sleeps do not count, so it runs all 20 (each costs far less than 0.45 s / 20 of CPU)
    world = SleepyWorld()
    result, _ = planned(world, time_limit=0.45, max_iterations=20, clock=clock)
    if clock == "wall":
        assert 1 <= result.stats.iterations <= 5 and result.stats.plan_time >= 0.45
        assert world.clock is time.perf_counter
    else:
        assert result.stats.iterations == 20 and result.stats.plan_time < 0.45
        assert world.clock is time.process_time


def test_a_valid_candidate_beside_the_chosen_one_that_reaches_the_goal_ends_the_search():
    # Only the robot's position counts: the chosen candidate is the one whose car stays in the bounds; another
    # (its car far off) pushed the box into the goal, and with keep "valid" it joins the tree and solves.
    at_goal_far = config((1000.0, 1000.0, 0.0), GOAL)
    chosen = config((3.0, 5.0, 0.0), (6.0, 5.0))
    world = ScriptedWorld(batch([FAR, chosen, at_goal_far, FAR, FAR], [True] * 5))
    result, _ = planned(world, keep="valid", goal_test="chosen", weights=ROBOT_ONLY)
    assert result.solved and len(result.edges) == 1
    assert result.edges[0].config == pytest.approx(at_goal_far)


def test_with_the_goal_test_at_the_end_a_candidate_passing_through_the_goal_is_not_cut():
    passing = np.array([config((9.0 + 0.1 * t, 5.0, 0.0), (10.9 + 0.2 * t, 5.0)) for t in range(10)])
    ends = [FAR, passing[-1], FAR, FAR, FAR]
    qpos = [np.array([FAR]), passing, *[np.array([FAR])] * 3]
    world = ScriptedWorld(batch(ends, [True] * 5, [1, 10, 1, 1, 1], qpos))
    result, _ = planned(world, goal_test="end", weights=ROBOT_ONLY)
    assert not result.solved and len(world.batches) == 1  # no second roll-out of a cut candidate
    world = ScriptedWorld(
        batch(ends, [True] * 5, [1, 10, 1, 1, 1], qpos), batch([config((9.3, 5.0, 0.0), GOAL)], [True], [4])
    )
    result, _ = planned(world, goal_test="chosen", weights=ROBOT_ONLY)
    assert result.solved and world.batches[1] == [4]


def test_the_goal_test_reads_the_goal_object_wherever_it_is_in_the_configuration():
    # the goal's object is the second of two: its columns are 6 and 7 of (car x, y, yaw, other x, y, yaw, box ...)
    scene = krex_scene(
        objects=(
            MovableObject("other", "cylinder", (0.3,), (3.0, 8.0, 0.0), 5.0),
            MovableObject("box", "box", (0.5, 0.5), (6.0, 5.0, 0.0), 10.0),
        )
    )
    box_at_goal = [5.0, 5.0, 0.0, 3.0, 8.0, 0.0, 12.2, 5.1, 0.0]
    other_at_goal = [5.0, 5.0, 0.0, 12.0, 5.0, 0.0, 6.0, 5.0, 0.0]
    for end, solved in ((box_at_goal, True), (other_at_goal, False)):
        world = ScriptedWorld(batch([end], [True]))
        result, _ = planned(world, scene=scene, k=1)
        assert result.solved is solved
        expected = 0.0 if solved else 12.0 - 6.0 - 0.5
        assert result.stats.best_distance == pytest.approx(expected)
    moved = dataclasses.replace(
        scene, objects=(scene.objects[0], dataclasses.replace(scene.objects[1], pose=(11.6, 5.0, 0.0)))
    )
    result, _ = planned(ScriptedWorld(), scene=moved, max_iterations=0)
    assert result.solved and result.edges == []


def test_noisy_primitives_aim_near_x_rand_and_push_from_behind_the_object():
    # The default noise: 0.1 m on target positions, 0.15 rad on transit headings. A push starts on the ray
    # from the pushed object through its (noisy) target, behind the object.
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(9)
    options = planner_options("object-centric")
    x_near = start_configuration(scene, robot)
    transit_errors, push_errors = [], []
    for _ in range(300):
        x_rand = sample_configuration(rng, robot, scene, 0.0, 0)
        candidates, _ = draw_candidates(rng, robot, scene, x_near, x_rand, 0, options)
        for c in candidates:
            if c and c[-1].type == "transit":
                target = np.array(c[-1].params["target"])
                heading = (target[2] - x_rand[2] + math.pi) % (2 * math.pi) - math.pi
                transit_errors.append([*(target[:2] - x_rand[:2]), heading])
            elif c:
                push = c[-1]
                i = 0 if push.object == "box" else 1
                pose = x_near[3 + 3 * i : 5 + 3 * i]
                start, aim = np.array(push.params["start"][:2]), np.array(push.params["target"])
                push_errors.append(aim - x_rand[3 + 3 * i : 5 + 3 * i])
                ray = (aim - pose) / np.linalg.norm(aim - pose)
                behind = pose - start
                assert abs(ray[0] * behind[1] - ray[1] * behind[0]) < 1e-6  # on the ray's line
                assert behind @ ray > 0.5  # behind the object, the car's front and a standoff away
    transit_errors, push_errors = np.array(transit_errors), np.array(push_errors)
    assert transit_errors[:, :2].std(axis=0) == pytest.approx([0.1, 0.1], rel=0.25)
    assert transit_errors[:, 2].std() == pytest.approx(0.15, rel=0.25)
    assert push_errors.std(axis=0) == pytest.approx([0.1, 0.1], rel=0.15)
    assert np.abs(push_errors.mean(axis=0)).max() < 0.02


def test_a_cut_that_fails_on_its_second_roll_out_is_not_taken():
    # the chosen candidate passes through the goal, but rolled out again cut short it is discarded: the plan
    # keeps the whole candidate (ending past the goal) instead
    passing = np.array([config((9.0 + 0.1 * t, 5.0, 0.0), (10.9 + 0.2 * t, 5.0)) for t in range(10)])
    ends = [FAR, passing[-1], FAR, FAR, FAR]
    qpos = [np.array([FAR]), passing, *[np.array([FAR])] * 3]
    cut = batch([config((9.3, 5.0, 0.0), GOAL)], [False], [0])
    world = ScriptedWorld(batch(ends, [True] * 5, [1, 10, 1, 1, 1], qpos), cut)
    result, _ = planned(world, goal_test="chosen", weights=ROBOT_ONLY)
    assert not result.solved and result.stats.nodes == 2
    assert result.stats.best_distance == pytest.approx(10.9 + 1.8 - 12.0 - 0.5)


def test_the_hybrid_planner_counts_random_and_primitive_candidates_apart():
    world = ScriptedWorld(*[batch([FAR] * 10, [False] * 10)] * 3)
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    start = start_configuration(scene, robot)
    options = planner_options("hybrid", seed=4, max_iterations=3, goal_bias=0.0)
    stats = plan_with(scene, robot, world, start, options).stats.to_json()
    assert stats["candidates"] == 30
    assert stats["random_candidates"] + stats["primitive_candidates"] == 30
    assert 0 < stats["random_candidates"] < 30


class NothingValid(ScriptedWorld):
    """A propagator whose every candidate ends invalid at once."""

    def simulate(self, starts, controls, deadline=None, clock=None, *, columns=None):
        return batch([FAR] * len(controls), [False] * len(controls))


def test_the_adaptive_planner_logs_its_arm_probabilities_at_growing_intervals_and_at_the_end(monkeypatch):
    ticks = iter(range(10_000))
    monkeypatch.setitem(CLOCKS, "wall", lambda: next(ticks) / 3)  # a clock in thirds of a second
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    options = planner_options("adaptive", seed=2, k=3, max_iterations=12, goal_bias=0.0)
    reports = []
    result = plan_with(scene, robot, NothingValid(), start_configuration(scene, robot), options, reports.append)
    stats = result.stats
    assert stats.arm_names == list(ARMS)
    rows = stats.arm_probabilities
    # at 0 extensions, then each next at least 1.25 times the last (0, 1, 2, 3, 4, 5, 7, 9), then at the end (12)
    assert [r[0] for r in rows] == [0, 1, 2, 3, 4, 5, 7, 9, 12]
    times = [r[1] for r in rows]
    assert times == sorted(times) and times[-1] == round(stats.plan_time, 4)
    assert all(t in {round(n / 3, 4) for n in range(100)} for t in times)  # seconds to 4 decimals
    for row in rows:
        assert len(row) == 2 + len(ARMS)
        assert all(p == round(p, 4) for p in row[2:]) and math.isclose(sum(row[2:]), 1.0, abs_tol=5e-4)
    # progress shows the probabilities while planning, and as they are at the end
    assert all(r.arm_probabilities is not None and len(r.arm_probabilities) == len(ARMS) for r in reports)
    assert reports[-1].arm_probabilities == pytest.approx(rows[-1][2:], abs=5e-5)
    assert len(reports[-1].arm_probabilities) == len(ARMS)
    fixed = plan_with(
        scene,
        robot,
        NothingValid(),
        start_configuration(scene, robot),
        planner_options("hybrid", seed=2, k=3, max_iterations=2),
        reports.append,
    )
    assert fixed.stats.arm_probabilities is None and reports[-1].arm_probabilities is None


def test_a_primitive_candidate_is_a_transit_or_a_push_in_the_set_shares():
    # transit_probability 0.2; a push aims at the target ("other", object 1) with probability 0.7, else at a
    # uniformly chosen object (the target again half the time): 0.7 + 0.3 / 2 = 0.85 of the pushes
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(11)
    options = planner_options("object-centric")
    x_near = start_configuration(scene, robot)
    transits = pushes = target_pushes = 0
    for i in range(600):
        x_rand = sample_configuration(rng, robot, scene, 0.0, 0)
        target = (1, np.int64(1), [1])[i % 3]
        candidate = primitive_candidate(rng, robot, scene, x_near, x_rand, target, options)
        assert candidate
        push, hit = primitive_kind(candidate, "other")
        pushes, transits, target_pushes = pushes + push, transits + (not push), target_pushes + hit
    low, high = binomial_bounds(600, 0.2)
    assert low <= transits <= high
    low, high = binomial_bounds(pushes, 0.85)
    assert low <= target_pushes <= high


def three_goal_search(**changes):
    scene = scene_with(**changes)
    return Search(scene, make_robot(scene, 0.01), NothingValid(), planner_options("hybrid"))


def test_pushes_aimed_at_the_goal_move_the_objects_of_the_unmet_conditions():
    # objects box (0), crate (1), can (2); box in its disk, crate in its rectangle at yaw 0 +- 0.3, can clear of
    # the disk (9, 5) r 1
    search = three_goal_search()
    scene = search.scene
    met = {"box": (12.0, 2.5, 0.0), "crate": (12.0, 7.5, 0.0), "can": (9.0, 6.3, 0.0)}
    assert search.push_targets(goal_config(scene, met)) == (0, 1, 2)  # all met: every condition's object
    assert search.push_targets(goal_config(scene, {**met, "box": (6.0, 3.0, 0.0)})) == (0,)
    assert search.push_targets(goal_config(scene, {**met, "crate": (12.0, 7.5, 0.5)})) == (1,)  # heading off
    assert search.push_targets(goal_config(scene, {**met, "can": (9.0, 5.5, 0.0)})) == (2,)
    assert search.push_targets(goal_config(scene, {**met, "can": (9.0, 5.5, 0.0), "crate": (6.0, 7.0, 0.0)})) == (
        1,
        2,
    )
    assert search.push_targets(goal_config(scene, {})) == (0, 1, 2)  # the start: nothing met
    # a region both objects must keep clear of: the crate is pushed too when the can is in it
    both = three_goal_search(keep_clear=[{"center": [9.0, 5.0], "radius": 1.0, "objects": ["can", "crate"]}])
    assert both.push_targets(goal_config(both.scene, {**met, "can": (9.0, 5.5, 0.0)})) == (1, 2)
    assert both.push_targets(goal_config(both.scene, {**met, "box": (6.0, 3.0, 0.0)})) == (0,)
    # a region naming no object keeps every object out
    anything = three_goal_search(keep_clear=[{"center": [9.0, 5.0], "radius": 1.0}])
    assert anything.push_targets(goal_config(anything.scene, {**met, "can": (9.0, 5.5, 0.0)})) == (0, 1, 2)
    assert anything.push_targets(goal_config(anything.scene, {**met, "crate": (12.0, 7.5, 0.5)})) == (1,)
    # two object goals: the object of the one unmet
    two = three_goal_search(keep_clear=None)
    assert two.push_targets(goal_config(two.scene, met)) == (0, 1)
    assert two.push_targets(goal_config(two.scene, {**met, "crate": (6.0, 7.0, 0.0)})) == (1,)
    # one object goal: its object, wherever the objects are
    single = three_goal_search(keep_clear=[], goals=[{"object": "can", "center": [3.0, 3.0], "radius": 0.5}])
    assert single.push_targets(goal_config(single.scene, met)) == (2,)
    assert single.push_targets(goal_config(single.scene, {"can": (3.0, 3.0, 0.0)})) == (2,)


def test_a_scene_without_conditions_lets_a_push_aim_at_any_object():
    scene = dataclasses.replace(two_box_scene(), goals=())
    search = Search(scene, make_robot(scene, 0.01), NothingValid(), planner_options("hybrid"))
    assert search.push_targets(start_configuration(scene, make_robot(scene, 0.01))) == (0, 1)


def boxes_along_x(xs):
    return np.array([config((9.0 + 0.1 * t, 5.0, 0.0), (x, 5.0)) for t, x in enumerate(xs)])


def test_a_candidate_in_the_goal_only_at_its_last_valid_step_is_not_rolled_out_again():
    # the goal disk (12, 5) r 0.5: the box is in it only at the 10th and last valid step and has slid out
    # when the candidate has settled; no cut can be shorter, so there is no second roll-out (the world
    # has no second answer) and the whole candidate joins the tree
    passing = boxes_along_x([10.0 + 0.1 * t for t in range(9)] + [11.6])
    end = config((9.9, 5.0, 0.0), (11.4, 5.0))
    qpos = [np.array([FAR]), passing, *[np.array([FAR])] * 3]
    world = ScriptedWorld(batch([FAR, end, FAR, FAR, FAR], [True] * 5, [1, 10, 1, 1, 1], qpos))
    result, _ = planned(world, goal_test="all")
    assert not result.solved and result.stats.nodes == 2 and len(world.batches) == 1
    assert result.stats.best_distance == pytest.approx(12.0 - 0.5 - 11.4)


def test_a_candidate_in_the_goal_one_step_before_its_last_valid_step_is_cut_there():
    # in the goal disk at the 9th of 10 valid steps only: cut after 9 steps and rolled out again
    passing = boxes_along_x([10.0 + 0.1 * t for t in range(8)] + [11.6, 12.6])
    qpos = [np.array([FAR]), passing, *[np.array([FAR])] * 3]
    cut_end = config((9.8, 5.0, 0.0), (11.7, 5.0))
    world = ScriptedWorld(
        batch([FAR, passing[-1], FAR, FAR, FAR], [True] * 5, [1, 10, 1, 1, 1], qpos), batch([cut_end], [True], [9])
    )
    result, _ = planned(world, goal_test="all")
    assert result.solved and world.batches[1] == [9]
    assert sum(a.steps for a in result.edges[0].actions) == 9
    assert result.edges[0].config == pytest.approx(cut_end)


def test_draw_candidates_takes_its_targets_as_one_index_or_several():
    # object-centric: every candidate a primitive; of the pushes 0.7 + 0.3 / 2 = 0.85 aim at the target
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    rng = np.random.default_rng(12)
    options = planner_options("object-centric")
    x_near = start_configuration(scene, robot)
    pushes = target_pushes = 0
    for i in range(60):
        x_rand = sample_configuration(rng, robot, scene, 0.0, 0)
        candidates, n_random = draw_candidates(
            rng, robot, scene, x_near, x_rand, ([1], (1,), np.int64(1))[i % 3], options
        )
        assert n_random == 0 and len(candidates) == 10
        for c in candidates:
            if c and c[-1].type == "push":
                pushes += 1
                target_pushes += c[-1].object == "other"
    low, high = binomial_bounds(pushes, 0.85)
    assert pushes > 300 and low <= target_pushes <= high


class StandStill(ScriptedWorld):
    """A propagator whose every candidate is valid and ends where it started."""

    def simulate(self, starts, controls, deadline=None, clock=None, *, columns=None):
        self.batches.append([c.steps if hasattr(c, "steps") else len(c) for c in controls])
        self.lazy = all(hasattr(c, "segment") for c in controls)
        return recording(batch([starts[0]] * len(controls), [True] * len(controls)), columns)


def test_the_adaptive_planner_learns_from_valid_candidates():
    # every candidate valid but going nowhere: each arm is rewarded 0 and pays its steps, so the bandit moves
    # away from its prior; the tree grows by one node per extension
    scene = two_box_scene()
    robot = make_robot(scene, 0.01)
    options = planner_options("adaptive", seed=5, k=4, max_iterations=6, goal_bias=0.0)
    result = plan_with(scene, robot, StandStill(), start_configuration(scene, robot), options)
    rows = result.stats.arm_probabilities
    assert [r[0] for r in rows] == [0, 1, 2, 3, 4, 5, 6] and result.stats.nodes == 7
    assert rows[-1][2:] != rows[0][2:]
    assert sum(result.stats.arm_candidates.values()) == result.stats.candidates == 24


def test_one_extension_reports_its_sample_node_candidates_and_roll_outs():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    answer = batch([FAR] * 3, [False] * 3)
    world = ScriptedWorld(answer)
    search = Search(scene, robot, world, planner_options("robot-centric", k=3))
    tree = search.new_tree(start_configuration(scene, robot))
    x_rand = np.array([7.0, 2.0, 0.5, 9.0, 8.0, 0.0])
    step = extend(search, tree, np.random.default_rng(0), x_rand=x_rand)
    assert step.x_rand is x_rand and step.near == 0 and step.rollouts is world.returned
    assert np.array_equal(step.rollouts.end, answer.end)
    assert len(step.candidates) == 3 and all(len(c) == 1 and c[0].type == "random" for c in step.candidates)
    assert (step.chosen, step.added, step.goal_node, step.expired) == (None, [], None, False)
    # a batch abandoned at the deadline: the extension is marked expired and counts no candidate
    late = dataclasses.replace(batch([FAR] * 3, [False] * 3), expired=True)
    search.propagator = world = ScriptedWorld(late)
    step = extend(search, tree, np.random.default_rng(0), x_rand=x_rand)
    assert step.expired is True and step.added == [] and step.rollouts is world.returned
    assert search.stats.iterations == 2 and search.stats.candidates == 3 and tree.size == 1


class EagerCar:
    """The car without lazy controls: a robot that makes each candidate's rows at once."""

    def __init__(self, car):
        self._car = car

    def __getattr__(self, name):
        if name == "lazy_controls":
            raise AttributeError(name)
        return getattr(self._car, name)


def test_a_robot_without_lazy_controls_gives_the_world_whole_arrays():
    scene = krex_scene()
    car = make_robot(scene, 0.01)
    world = StandStill()
    search = Search(scene, EagerCar(car), world, planner_options("robot-centric", k=3))
    tree = search.new_tree(start_configuration(scene, car))
    step = extend(search, tree, np.random.default_rng(1))
    assert not world.lazy
    assert world.batches[0] == [sum(a.steps for a in c) for c in step.candidates]


def test_goal_biased_extensions_keep_the_objects_of_some_unmet_conditions_at_the_anchor():
    # all three conditions unmet at the best node; each goal-biased sample keeps each one with probability
    # 1/2 (at least one): the box's is left out, and the box stays at the anchor, with probability
    # 1/2 * 3/4 + 1/8 * 2/3 = 11/24; otherwise it lands in its goal disk (12, 2.5) r 0.5
    scene = scene_with()
    robot = make_robot(scene, 0.01)
    search = Search(scene, robot, NothingValid(), planner_options("robot-centric", k=1, goal_bias=1.0))
    tree = search.new_tree(start_configuration(scene, robot))
    search.unmet = np.array([True, True, True])
    search.anchor = np.array([[1.5, 8.5, 0.25], [2.5, 8.5, 0.0], [3.5, 8.5, 0.0]])
    rng = np.random.default_rng(8)
    n, anchored = 400, 0
    for _ in range(n):
        box = extend(search, tree, rng).x_rand[3:6]
        if np.array_equal(box, search.anchor[0]):
            anchored += 1
        else:
            assert math.hypot(box[0] - 12.0, box[1] - 2.5) <= 0.5
    low, high = binomial_bounds(n, 11 / 24)
    assert low <= anchored <= high


def test_each_node_records_the_extension_that_added_it():
    # keep "valid": both valid candidates of each of two extensions join the tree (the third is discarded)
    answer = batch([config((3.0, 4.0, 0.0), (6.0, 5.0)), config((3.5, 4.0, 0.0), (6.0, 5.0)), FAR], [True, True, False])
    world = ScriptedWorld(answer, answer)
    result, _ = planned(world, keep="valid", k=3, max_iterations=2)
    tree = result.tree
    assert tree.size == 5 and tree.extensions[: tree.size].tolist() == [-1, 0, 0, 1, 1]
    # the chosen candidate of an extension is named by its index in the batch
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    near_x_rand = config((7.1, 2.0, 0.5), (6.0, 5.0))
    answer = batch([FAR, config((3.0, 4.0, 0.0), (6.0, 5.0)), near_x_rand], [True, True, True])
    search = Search(scene, robot, ScriptedWorld(answer), planner_options("robot-centric", k=3, keep="nearest"))
    step = extend(
        search,
        search.new_tree(start_configuration(scene, robot)),
        np.random.default_rng(0),
        x_rand=np.array([7.0, 2.0, 0.5, 6.0, 5.0, 0.0]),
    )
    assert step.chosen == 2 and step.added == [1]


def test_a_search_weighs_the_headings_of_objects_with_a_heading_goal_as_targets():
    # the crate's goal has a heading, the box's none: turning the crate round moves it 2 * target weight in
    # the metric, the box 2 * object_heading
    weights = MetricWeights(robot=1.0, robot_heading=0.5, objects=0.25, object_heading=0.125, target=2.0)
    scene = scene_with()
    search = Search(scene, make_robot(scene, 0.01), NothingValid(), planner_options("hybrid", weights=weights))
    start = start_configuration(scene, search.robot)
    crate_turned, box_turned = start.copy(), start.copy()
    crate_turned[3 + 3 + 2] += math.pi
    box_turned[3 + 2] += math.pi
    a, b, c = search.embed(np.stack([start, crate_turned, box_turned]))
    assert np.linalg.norm(b - a) == pytest.approx(4.0) and np.linalg.norm(c - a) == pytest.approx(0.25)
    tree = search.new_tree(start.tolist())
    assert tree.size == 1 and tree.parents[0] == -1 and tree.edges[0] == () and tree.path_to(0) == [0]
    np.testing.assert_array_equal(tree.configs[0], start)


def test_a_fresh_search_samples_every_condition_until_it_knows_which_are_unmet():
    # no best node yet: every goal-biased sample puts the box in its disk and the crate in its rectangle
    scene = scene_with()
    robot = make_robot(scene, 0.01)
    search = Search(scene, robot, NothingValid(), planner_options("robot-centric", k=1, goal_bias=1.0))
    tree = search.new_tree(start_configuration(scene, robot))
    rng = np.random.default_rng(3)
    for _ in range(20):
        x_rand = extend(search, tree, rng).x_rand
        assert math.hypot(x_rand[3] - 12.0, x_rand[4] - 2.5) <= 0.5
        assert 11.0 <= x_rand[6] <= 13.0 and 7.0 <= x_rand[7] <= 8.0
    # unmet conditions but no anchor: the objects of those left out keep their uniform samples
    search.unmet = np.array([True, True, True])
    xs = np.array([extend(search, tree, rng).x_rand for _ in range(40)])
    outside = np.hypot(xs[:, 3] - 12.0, xs[:, 4] - 2.5) > 0.5
    assert 5 <= outside.sum() <= 35


def test_the_plan_starts_from_the_conditions_its_start_meets():
    # the box starts in its goal disk, the crate and the can do not meet theirs (3 conditions, 1 met): the
    # goal-biased samples keep the box's condition, and keep each unmet one with probability 1/2 (at least
    # one); the crate stays at its start (the anchor) when its condition is left out, 1/4 + 1/4 * 1/2 = 3/8
    scene = scene_with()
    robot = make_robot(scene, 0.01)
    start = goal_config(scene, {"box": (12.0, 2.5, 0.0)})
    reports = []
    options = planner_options("robot-centric", k=1, goal_bias=1.0, max_iterations=200, seed=4)
    result = plan_with(scene, robot, NothingValid(), start, options, reports.append)
    assert (reports[0].conditions_met, reports[0].conditions) == (1, 3)
    samples = result.samples
    assert len(samples) == 200
    assert np.all(np.hypot(samples[:, 3] - 12.0, samples[:, 4] - 2.5) <= 0.5)
    crate_at_start = np.all(samples[:, 6:9] == start[6:9], axis=1).sum()
    low, high = binomial_bounds(200, 3 / 8)
    assert low <= crate_at_start <= high


def first_valid(end):
    """A propagator whose first batch has one valid candidate, ending at `end`, and whose later ones none."""

    def answer(starts, controls, deadline=None, clock=None, *, columns=None):
        n, far = len(controls), np.full(len(end), 1000.0)
        first = not world.batches
        world.batches.append(n)
        out = batch([end, *[far] * (n - 1)], [first] + [False] * (n - 1)) if first else batch([far] * n, [False] * n)
        return recording(out, columns)

    world = ScriptedWorld()
    world.simulate = answer
    return world


@pytest.mark.parametrize(("keep_clear", "met"), [(True, 2), (False, 1)])
def test_the_plan_reports_the_conditions_met_at_its_best_node(keep_clear, met):
    # box, crate and (with the keep-clear region) can: none met at the start; the one node the search adds
    # has the box in its disk and the can clear, the crate still at its start
    scene = scene_with() if keep_clear else scene_with(keep_clear=None)
    robot = make_robot(scene, 0.01)
    start = start_configuration(scene, robot)
    node = goal_config(scene, {"box": (12.0, 2.5, 0.0), "can": (9.0, 6.3, 0.0)})
    reports = []
    options = planner_options("robot-centric", k=2, goal_bias=0.0, max_iterations=4, seed=1)
    result = plan_with(scene, robot, first_valid(node), start, options, reports.append)
    conditions = 3 if keep_clear else 2
    assert (reports[0].conditions_met, reports[0].conditions) == (0, conditions)
    assert (reports[-1].conditions_met, reports[-1].conditions) == (met, conditions)
    assert reports[-1].arm_probabilities is None and not result.solved
    # the search itself: its tree, its samples and the time each extension ended
    assert result.tree.size == 2 and result.tree.configs[1] == pytest.approx(node)
    assert result.samples.shape == (4, 3 + 3 * 3)
    times = result.sample_times
    assert len(times) == 4 and list(times) == sorted(times) and times[0] >= 0.0 and times[-1] <= result.stats.plan_time
    assert result.start == pytest.approx(start) and result.edges == []


def test_a_single_goal_plan_reports_whether_its_goal_is_met():
    for end, solved in ((config((10.5, 5.0, 0.0), GOAL), True), (config((5.0, 5.0, 0.0), (7.0, 5.0)), False)):
        reports = []
        result, _ = planned(first_valid(end), max_iterations=2, progress=reports.append)
        assert result.solved is solved
        assert (reports[-1].conditions_met, reports[-1].conditions) == (int(solved), 1)
        assert reports[0].conditions_met == 0


def test_progress_comes_every_quarter_second_and_the_time_limit_is_inclusive(monkeypatch):
    # a clock that advances 0.125 s each time it is read: the loop reads it twice per extension, so each
    # extension starts exactly 0.25 s after the last and each one reports
    ticks = iter(range(10_000))
    monkeypatch.setitem(CLOCKS, "wall", lambda: next(ticks) * 0.125)
    reports = []
    planned(first_valid(FAR), max_iterations=4, progress=reports.append)
    assert [r.elapsed for r in reports[:-1]] == [0.125, 0.375, 0.625, 0.875]
    assert [r.iterations for r in reports] == [0, 1, 2, 3, 4]
    # a clock that stands still: no time passes, so a time limit of 0 s has been reached at once
    monkeypatch.setitem(CLOCKS, "wall", lambda: 5.0)
    result, _ = planned(first_valid(FAR), max_iterations=3, time_limit=0.0)
    assert result.stats.iterations == 0


def test_a_goal_biased_sample_leaves_some_unmet_conditions_at_the_anchor():
    # sample_configuration on its own: all three conditions unmet, so the box's is left out (and the box put
    # at the anchor) with probability 11/24, as in the search
    scene = scene_with()
    robot = make_robot(scene, 0.01)
    anchor = np.array([[1.5, 8.5, 0.25], [2.5, 8.5, 0.0], [3.5, 8.5, 0.0]])
    rng = np.random.default_rng(10)
    unmet = np.array([True, True, True])
    boxes = np.array(
        [sample_configuration(rng, robot, scene, 1.0, unmet=unmet, anchor=anchor)[3:6] for _ in range(400)]
    )
    anchored = np.all(boxes == anchor[0], axis=1)
    assert np.all(np.hypot(boxes[~anchored, 0] - 12.0, boxes[~anchored, 1] - 2.5) <= 0.5)
    low, high = binomial_bounds(400, 11 / 24)
    assert low <= anchored.sum() <= high


def test_after_a_better_node_the_unmet_conditions_and_the_anchor_are_that_nodes():
    # the node the search adds has the box in its disk and the crate moved but not into its rectangle; the can
    # is still in the region it must keep clear of. From then on each goal-biased sample keeps the crate's
    # condition or the can's or both (each with probability 1/2, at least one), and leaves the crate at the
    # node's pose when it leaves the crate's out: 1/4 + 1/4 * 1/2 = 3/8
    scene = scene_with()
    robot = make_robot(scene, 0.01)
    node = goal_config(scene, {"box": (12.0, 2.5, 0.0), "crate": (5.0, 8.0, 0.1)})
    options = planner_options("robot-centric", k=1, goal_bias=1.0, max_iterations=201, seed=6)
    samples = plan_with(scene, robot, first_valid(node), start_configuration(scene, robot), options).samples[1:]
    crate_at_node = np.all(samples[:, 6:9] == node[6:9], axis=1).sum()
    low, high = binomial_bounds(200, 3 / 8)
    assert low <= crate_at_node <= high
    assert np.all(np.hypot(samples[:, 3] - 12.0, samples[:, 4] - 2.5) <= 0.5)  # the met box's goal sampled


def test_a_start_given_as_integers_is_reported_as_floats():
    scene = krex_scene()
    robot = make_robot(scene, 0.01)
    options = planner_options("robot-centric", k=1, max_iterations=1, seed=0)
    result = plan_with(scene, robot, NothingValid(), [2, 5, 0, 6, 5, 0], options)
    assert result.start.dtype == np.float64 and result.start.tolist() == [2.0, 5.0, 0.0, 6.0, 5.0, 0.0]


def test_a_later_node_only_as_near_the_goal_as_the_best_does_not_replace_it():
    # node A: box in its disk, crate 0.5 m short of its rectangle; node B: box 0.5 m outside its disk, crate
    # in its rectangle; the can in the region to keep clear in both: equal gaps. A stays the best node, so
    # the samples after B keep the box's condition (met at A) and leave the crate at A's pose 3/8 of the time
    scene = scene_with()
    robot = make_robot(scene, 0.01)
    a = goal_config(scene, {"box": (12.0, 2.5, 0.0), "crate": (10.5, 7.5, 0.0)})
    b = goal_config(scene, {"box": (13.0, 2.5, 0.0), "crate": (12.0, 7.5, 0.0)})
    search = Search(scene, robot, NothingValid(), planner_options("hybrid"))
    assert search.goal_gap(a) == search.goal_gap(b)
    ends = [a, b]

    def answer(starts, controls, deadline=None, clock=None, *, columns=None):
        n, far = len(controls), np.full(len(a), 1000.0)
        valid = bool(ends)
        out = batch([ends.pop(0) if valid else far, *[far] * (n - 1)], [valid] + [False] * (n - 1))
        return recording(out, columns)

    world = ScriptedWorld()
    world.simulate = answer
    options = planner_options("robot-centric", k=1, goal_bias=1.0, max_iterations=202, seed=7)
    samples = plan_with(scene, robot, world, start_configuration(scene, robot), options).samples[2:]
    assert np.all(np.hypot(samples[:, 3] - 12.0, samples[:, 4] - 2.5) <= 0.5)
    crate_at_a = np.all(samples[:, 6:9] == a[6:9], axis=1).sum()
    low, high = binomial_bounds(200, 3 / 8)
    assert low <= crate_at_a <= high
