"""Action-choice policies: the paper's fixed mix and the adaptive planner's bandit."""

from __future__ import annotations

import json
import math
import sqlite3

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rearrange.cli import main
from rearrange.planner import planner_options
from rearrange.policy import ARMS, DiscountedBandit, FixedMix, make_policy

UNIFORM = [1.0, 1.0, 1.0, 1.0, 1.0]


def feed(bandit: DiscountedBandit, rng: np.random.Generator, reward_of: dict[str, float], extensions: int) -> None:
    """`extensions` rounds of 10 candidates drawn by the bandit, each rewarded by its arm (cost 100 steps)."""
    for _ in range(extensions):
        arms = [bandit.choose(rng, (0,))[0] for _ in range(10)]
        bandit.update(arms, np.array([reward_of[a] for a in arms]), np.full(10, 100.0))


def test_the_bandit_moves_probability_to_the_rewarded_arm():
    bandit = DiscountedBandit(UNIFORM, n_objects=3)
    assert np.allclose(bandit.probabilities(), 0.2)
    feed(
        bandit,
        np.random.default_rng(1),
        {"random": 0.05, "transit": 0.8, "push-target": 0.05, "push-other": 0.05, "push-goal": 0.05},
        30,
    )
    p = dict(zip(ARMS, bandit.probabilities()))
    assert p["transit"] > 0.4  # from 0.2
    assert max(v for a, v in p.items() if a != "transit") < 0.15


def test_the_same_reward_per_step_is_worth_the_same_whatever_the_length():
    # one arm earns 0.2 per 100 steps, another 0.8 per 400: the same rate, so neither wins
    bandit = DiscountedBandit(UNIFORM, n_objects=3, exploration=0.0)
    for _ in range(20):
        bandit.update(["random", "transit"], np.array([0.2, 0.8]), np.array([100.0, 400.0]))
    p = bandit.probabilities()
    assert p[0] == pytest.approx(p[1], rel=1e-9)


@pytest.mark.parametrize("discount", [0.95, 1.0])
def test_forgetting_lets_it_recover_when_the_rewards_change(discount):
    bandit = DiscountedBandit(UNIFORM, n_objects=3, discount=discount)
    rng = np.random.default_rng(2)
    feed(bandit, rng, {"random": 0.0, "transit": 0.8, "push-target": 0.0, "push-other": 0.0, "push-goal": 0.0}, 100)
    assert bandit.probabilities()[1] > 0.4
    feed(bandit, rng, {"random": 0.0, "transit": 0.0, "push-target": 0.8, "push-other": 0.0, "push-goal": 0.0}, 15)
    p = bandit.probabilities()
    if discount < 1:  # 15 extensions later the new best arm leads
        assert p[2] > 0.35 and p[2] > p[1] + 0.1
    else:  # without forgetting, 100 extensions of history still outweigh them
        assert p[1] > 0.4 and p[2] < 0.2


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["random", "transit", "push-target", "push-goal"]),
            st.floats(0.0, 1.0),
            st.floats(1.0, 5000.0),
        ),
        min_size=0,
        max_size=60,
    ),
    st.floats(0.0, 0.2),
)
def test_probabilities_sum_to_one_and_stay_above_the_floor(observations, floor):
    # one object: pushing "another" object is impossible, so that arm has probability 0
    bandit = DiscountedBandit([0.5, 0.1, 0.4, 0.0, 0.1], n_objects=1, floor=floor)
    for arm, reward, cost in observations:
        bandit.update([arm], np.array([reward]), np.array([cost]))
        p = bandit.probabilities()
        assert math.isclose(p.sum(), 1.0, rel_tol=0, abs_tol=1e-12)
        assert p[3] == 0.0
        assert min(p[0], p[1], p[2], p[4]) >= floor - 1e-12


def test_a_push_of_another_object_never_picks_the_goal_object():
    bandit = DiscountedBandit([0.0, 0.0, 0.0, 1.0, 0.0], n_objects=4)
    rng = np.random.default_rng(3)
    picked = [bandit.choose(rng, (2,)) for _ in range(3000)]
    assert {arm for arm, _ in picked} == {"push-other"}
    counts = np.bincount([i for _, i in picked], minlength=4)
    assert counts[2] == 0
    assert all(abs(c - 1000) < 4 * math.sqrt(3000 * (1 / 3) * (2 / 3)) for c in counts[[0, 1, 3]])


@pytest.mark.parametrize("p_rand", [0.0, 0.3, 1.0])
def test_the_fixed_mix_draws_random_controls_in_binomial_bounds(p_rand):
    options = planner_options("hybrid", p_rand=p_rand, transit_probability=0.2, target_probability=0.7)
    policy = FixedMix(options, n_objects=3)
    rng = np.random.default_rng(4)
    n = 10_000
    arms = [policy.choose(rng, (0,))[0] for _ in range(n)]
    randoms = arms.count("random")
    assert abs(randoms - n * p_rand) <= 4 * math.sqrt(n * p_rand * (1 - p_rand))
    primitives = n - randoms
    if primitives:
        transits = arms.count("transit")
        assert abs(transits - 0.2 * primitives) <= 4 * math.sqrt(primitives * 0.2 * 0.8)


def test_the_fixed_mix_makes_the_papers_draws_in_the_papers_order():
    # The rule as the planner has always drawn it: random < p_rand, then transit < 0.2, then the goal's
    # object < 0.7, else a uniform object. The fixed mix must consume exactly these draws.
    options = planner_options("hybrid", p_rand=0.5, transit_probability=0.2, target_probability=0.7)
    policy = FixedMix(options, n_objects=5)
    a, b = np.random.default_rng(5), np.random.default_rng(5)
    for _ in range(2000):
        arm, obj = policy.choose(a, (1,))
        if b.random() < 0.5:
            expected = ("random", None)
        elif b.random() < 0.2:
            expected = ("transit", None)
        elif b.random() < 0.7:
            expected = ("push-target", 1)
        else:
            i = int(b.integers(5))
            expected = ("push-target" if i == 1 else "push-other", i)
        assert (arm, obj) == expected
    assert a.random() == b.random()


def test_only_the_adaptive_planner_adapts():
    assert not make_policy(planner_options("hybrid"), 3).adaptive
    bandit = make_policy(planner_options("adaptive"), 1)
    p = dict(zip(ARMS, bandit.probabilities()))
    assert bandit.adaptive and p["push-other"] == 0.0  # one object: there is no other to push
    # it starts from the hybrid planner's mix (random controls the likeliest arm), plus pushes at the goal
    assert p["random"] == max(p.values()) and p["push-goal"] > 0.0
    hybrid = make_policy(planner_options("hybrid"), 1)
    assert not hybrid.adaptive and dict(zip(ARMS, hybrid.probabilities()))["push-goal"] == 0.0


def test_plan_adaptive_solves_krex_easy_1_and_the_path_replays(tmp_path, capsys):
    out = tmp_path / "path.json"
    code = main(
        [
            "plan",
            "krex-easy-1",
            "--planner",
            "adaptive",
            "--seed",
            "3",
            "--time-limit",
            "60",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    capsys.readouterr()
    assert code == 0
    doc = json.loads(out.read_text())
    stats = doc["stats"]
    assert doc["planner"]["name"] == "adaptive" and stats["replay_error"] == 0.0
    assert stats["arm_names"] == list(ARMS)
    rows = stats["arm_probabilities"]
    assert rows[0][0] == 0 and rows[-1][0] == stats["iterations"]
    assert all(math.isclose(sum(r[2:]), 1.0, abs_tol=1e-3) for r in rows)
    assert sum(stats["arm_candidates"].values()) == stats["candidates"]
    assert main(["replay", str(out)]) == 0


def test_bench_stores_the_arm_probabilities_in_the_progress_table(tmp_path, capsys):
    db = tmp_path / "adaptive.db"
    argv = ["bench", "--scenes", "krex-easy-2", "--planners", "adaptive:max_iterations=3,hybrid:max_iterations=3"]
    argv += ["--trials", "1", "--time-limit", "30", "--db", str(db), "--workers", "1", "--threads", "1", "--quiet"]
    assert main(argv) == 0
    capsys.readouterr()
    with sqlite3.connect(db) as conn:
        rows = conn.execute(
            "SELECT p.name, g.arm_probabilities FROM progress g JOIN runs r ON g.runid = r.id "
            "JOIN plannerConfigs p ON r.plannerid = p.id"
        ).fetchall()
    # the rows of the search carry the mix; rows of the path's cost after a solution have none
    adaptive = [json.loads(a) for name, a in rows if name.startswith("adaptive") and a is not None]
    assert adaptive and all(len(a) == len(ARMS) and math.isclose(sum(a), 1.0, abs_tol=1e-3) for a in adaptive)
    assert all(a is None for name, a in rows if name.startswith("hybrid"))


def test_goal_pushes_take_their_share_of_the_goal_objects_pushes():
    # p_rand 0.5, transit 0.2, target 0.7, goal_push 0.5 over 3 objects: 0.5 * 0.8 * 0.7 * 0.5 = 0.14 of the
    # candidates push the goal's object at the goal; the uniform choice (0.5 * 0.8 * 0.3 = 0.12) never does
    options = planner_options("hybrid", p_rand=0.5, transit_probability=0.2, target_probability=0.7, goal_push=0.5)
    policy = FixedMix(options, n_objects=3)
    rng = np.random.default_rng(6)
    n = 10_000
    picked = [policy.choose(rng, (0,)) for _ in range(n)]
    goal = sum(arm == "push-goal" for arm, _ in picked)
    assert abs(goal - 0.14 * n) <= 4 * math.sqrt(n * 0.14 * 0.86)
    assert all(obj == 0 for arm, obj in picked if arm == "push-goal")
