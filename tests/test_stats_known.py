"""Benchmark statistics against hand-computed values on a small database of known runs; resuming stores each
run once; every trial gets its own seed."""

from __future__ import annotations

import math

import pytest

from rearrange import load_scene
from rearrange.bench.benchmark import BenchmarkRequest, plan_runs, run_benchmark
from rearrange.bench.spec import PlannerSpec, run_seed
from rearrange.bench.stats import censored_time, compare_times, format_p, success_curve, success_rate
from rearrange.bench.store import Status, Store

# Two groups [1, 2, 3] and [4, 5, 6]: group means 2 and 5, grand mean 3.5, between-groups sum of squares
# 3 (1.5^2) + 3 (1.5^2) = 13.5 on 1 degree of freedom, within-groups 2 + 2 = 4 on 4: F = 13.5 / (4 / 4) = 13.5.
# With two groups F is t^2, so p is the two-sided p of t = sqrt(13.5) with 4 degrees of freedom, whose CDF is
# 1/2 + (3/4) x (1 - x^2 / 3) with x = t / sqrt(4 + t^2) = 0.878310: p = 2 (1 - 0.989344) = 0.021312. Tukey's
# HSD with two groups is the same t test.
F_TWO, P_TWO = 13.5, 0.021312


def test_one_way_anova_and_tukey_of_two_groups_match_the_hand_computation():
    result = compare_times({"a": [1.0, 2.0, 3.0], "b": [4.0, 5.0, 6.0]})
    assert result.planners == ["a", "b"] and result.n == [3, 3] and result.means == [2.0, 5.0]
    assert result.f == pytest.approx(F_TWO)
    assert result.p == pytest.approx(P_TWO, abs=1e-6)
    assert result.pairs[("a", "b")] == pytest.approx(P_TWO, abs=1e-4)
    assert result.mean_differences[("a", "b")] == pytest.approx(-3.0)
    assert result.note is None


def test_one_way_anova_of_three_groups_and_tukey_against_the_studentized_range_table():
    # means 2, 3, 7, grand mean 4: between 3 (4 + 1 + 9) = 42 on 2 df, within 6 on 6 df, F = 21 / 1 = 21, and
    # for F(2, 6) p = (1 + 2 F / 6)^-3 = 8^-3 = 1/512.
    result = compare_times({"a": [1.0, 2.0, 3.0], "b": [2.0, 3.0, 4.0], "c": [6.0, 7.0, 8.0]})
    assert result.f == pytest.approx(21.0)
    assert result.p == pytest.approx(1 / 512)
    assert result.mean_differences == pytest.approx({("a", "b"): -1.0, ("a", "c"): -5.0, ("b", "c"): -4.0})
    # q = |difference| / sqrt(MSE / n) = |difference| / sqrt(1/3): 1.73, 8.66, 6.93; the table's critical q for
    # 3 groups and 6 df is 4.34 at 0.05 and 6.33 at 0.01
    assert result.pairs[("a", "b")] > 0.05
    assert result.pairs[("a", "c")] < 0.01 and result.pairs[("b", "c")] < 0.01
    assert result.pairs[("a", "c")] < result.pairs[("b", "c")]


def test_comparisons_without_a_test_say_why():
    assert compare_times({"a": [1.0, 2.0]}).f is None  # one planner
    no_spread = compare_times({"a": [6.0, 6.0], "b": [6.0, 6.0]})
    assert no_spread.p is None and "no variance" in no_spread.note
    dropped = compare_times({"a": [1.0, 2.0, 3.0], "b": [4.0, 5.0, 6.0], "c": [1.0]})
    assert dropped.planners == ["a", "b"] and dropped.p == pytest.approx(P_TWO, abs=1e-6)
    assert dropped.note == "left out (fewer than 2 runs): c"


# Known runs with a 6 s limit: (planner, plan time, solved). Planner "b"'s third run did not solve (it
# crashed after 1.5 s) and its second solved in the extension that crossed the limit.
LIMIT = 6.0
KNOWN_RUNS = [
    ("a", 1.0, True),
    ("a", 2.0, True),
    ("a", 3.0, True),
    ("b", 4.0, True),
    ("b", 6.25, True),
    ("b", 1.5, False),
]


def known_database(path):
    with Store.open(path) as store:
        experiment = store.experiment("toy", LIMIT, 0, 3, {"scene": "toy", "group": "easy"})
        ids = {name: store.planner(name, {"p_rand": 0.5}) for name in ("a", "b")}
        for trial, (name, time, solved) in enumerate(KNOWN_RUNS):
            outcome = {
                "status": int(Status.EXACT_SOLUTION if solved else Status.CRASH),
                "solved": solved,
                "claimed": solved,
                "stats": {"plan_time": time, "nodes": 10 * (trial + 1)} if solved else {},
                "wall_time": time + 0.5,
                "progress": [(0.5, 3.0, 1, 1), (1.0, 2.0, 5, 2)],
            }
            assert store.add_run(experiment, ids[name], "toy", trial, 100 + trial, outcome) is not None
    return path


def test_statistics_of_a_database_of_known_runs(tmp_path):
    with Store.open(known_database(tmp_path / "known.db"), readonly=True) as store:
        runs = store.runs()
        assert store.planner_order() == ["a", "b"]
    assert [(r["planner"], r["solved"], r["status_name"]) for r in runs] == [
        ("a", 1, "EXACT_SOLUTION"),
        ("a", 1, "EXACT_SOLUTION"),
        ("a", 1, "EXACT_SOLUTION"),
        ("b", 1, "EXACT_SOLUTION"),
        ("b", 1, "EXACT_SOLUTION"),
        ("b", 0, "CRASH"),
    ]
    assert [r["graph_states"] for r in runs] == [10, 20, 30, 40, 50, None]
    assert all(r["timelimit"] == LIMIT and r["experiment"] == "toy" and r["group"] == "easy" for r in runs)
    censored: dict[str, list[float]] = {}
    for r in runs:
        censored.setdefault(r["planner"], []).append(censored_time(r["time"], bool(r["solved"]), r["timelimit"]))
    assert censored == {"a": [1.0, 2.0, 3.0], "b": [4.0, 6.0, 6.0]}
    # b: mean 16/3, within-group sum of squares (4/3)^2 + 2 (2/3)^2 = 8/3; a: 2. Grand mean 11/3, between
    # 3 (5/3)^2 + 3 (5/3)^2 = 50/3 on 1 df, within 14/3 on 4 df: F = (50/3) / (14/12) = 100/7.
    result = compare_times(censored)
    assert result.f == pytest.approx(100 / 7)
    # as t = sqrt(100/7) with 4 df: x = t / sqrt(4 + t^2) = sqrt(100/128), p = 2 (1/2 - (3/4) x (1 - x^2/3))
    x = math.sqrt(100 / 128)
    assert result.p == pytest.approx(2 * (0.5 - 0.75 * x * (1 - x * x / 3)), abs=1e-9)
    solved_b = [r["time"] for r in runs if r["planner"] == "b" and r["solved"]]
    assert success_rate(solved_b, 3, 5.0) == pytest.approx(1 / 3)
    assert success_rate(solved_b, 3, LIMIT + 1) == pytest.approx(2 / 3)
    xs, ys = success_curve(solved_b, 3, LIMIT)
    assert list(xs) == [0.0, 4.0, 6.0, 6.0] and list(ys) == pytest.approx([0.0, 1 / 3, 2 / 3, 2 / 3])


def test_censoring_counts_unsolved_runs_and_late_solutions_at_the_limit():
    assert censored_time(2.5, True, 10.0) == 2.5
    assert censored_time(12.5, True, 10.0) == 10.0
    assert censored_time(2.5, False, 10.0) == 10.0
    assert censored_time(None, True, 10.0) == 10.0
    assert censored_time(math.inf, True, 10.0) == 10.0
    assert success_rate([], 0, 1.0) != success_rate([], 0, 1.0)  # NaN: no runs, no rate


def test_success_rate_and_curve_count_a_solution_at_exactly_t_and_a_single_run():
    assert success_rate([2.0], 1, 2.0) == 1.0  # solved at 2 s counts as solved within 2 s
    assert success_rate([2.0, 3.0], 4, 2.5) == 0.25
    assert math.isnan(success_rate([1.0], 0, 5.0))  # no runs: no rate, even with a solve time given
    xs, ys = success_curve([2.0], 1, 5.0)
    assert list(xs) == [0.0, 2.0, 5.0] and list(ys) == [0.0, 1.0, 1.0]
    xs, ys = success_curve([], 0, 5.0)
    assert list(xs) == [0.0, 5.0] and list(ys) == [0.0, 0.0]


def test_comparison_notes_say_in_full_what_was_left_out_and_why_there_is_no_test():
    one = compare_times({"a": [1.0, 2.0], "b": [3.0], "c": []})
    assert one.planners == ["a"] and one.f is None and one.pairs == {}
    assert one.note == "left out (fewer than 2 runs): b, c; fewer than 2 planners with at least 2 runs: no test"
    assert compare_times({}).note == "fewer than 2 planners with at least 2 runs: no test"
    flat = compare_times({"a": [6.0, 6.0], "b": [6.0, 6.0], "c": [2.0]})
    assert flat.note == (
        "left out (fewer than 2 runs): c; "
        "no variance within any planner (e.g. every run censored at the limit): no test"
    )
    assert compare_times({"a": [6.0, 6.0], "b": [6.0, 6.0]}).note == (
        "no variance within any planner (e.g. every run censored at the limit): no test"
    )


def test_an_undefined_statistic_is_none_not_nan():
    result = compare_times({"a": [1.0, math.nan], "b": [2.0, 3.0]})
    assert result.f is None and result.p is None and result.pairs == {("a", "b"): None}


@pytest.mark.parametrize(
    ("p", "text"),
    [(None, "n/a"), (math.nan, "n/a"), (math.inf, "n/a"), (0.00005, "< 0.0001"), (0.0001, "0.0001"),
     (0.012345, "0.0123"), (1.0, "1.0000")],
)  # fmt: skip
def test_format_p(p, text):
    assert format_p(p) == text


class ScriptedExecutor:
    """Runs nothing: answers each run with a made-up outcome, and can be stopped after `stop_after` runs
    (as Ctrl-C stops a benchmark)."""

    def __init__(self, stop_after=None):
        self.stop_after = stop_after
        self.asked = []

    def run(self, todo, on_done, tick):
        for i, spec in enumerate(todo):
            if self.stop_after is not None and i == self.stop_after:
                raise KeyboardInterrupt
            self.asked.append((spec.planner.name, spec.trial, spec.seed))
            on_done(spec, {"status": int(Status.TIMEOUT), "solved": False, "stats": {"plan_time": 1.0}})


@pytest.fixture(scope="module")
def krex_easy_1():
    return load_scene("krex-easy-1")


def request_for(scene, trials, seed=0):
    return BenchmarkRequest((scene,), (PlannerSpec("hybrid"), PlannerSpec("robot-centric")), trials, 5.0, seed)


def test_a_resumed_benchmark_stores_each_run_once(tmp_path, krex_easy_1):
    db = tmp_path / "resume.db"
    first = ScriptedExecutor(stop_after=2)
    with pytest.raises(KeyboardInterrupt):
        run_benchmark(request_for(krex_easy_1, 3), db, first)
    second = ScriptedExecutor()
    summary = run_benchmark(request_for(krex_easy_1, 3), db, second)
    assert summary.total == 6 and summary.stored_before == 2 and summary.ran == 4
    assert not set(first.asked) & set(second.asked)  # nothing run twice
    third = ScriptedExecutor()
    summary = run_benchmark(request_for(krex_easy_1, 3), db, third)
    assert summary.stored_before == 6 and summary.ran == 0 and third.asked == []
    # two more trials later: only those run
    fourth = ScriptedExecutor()
    summary = run_benchmark(request_for(krex_easy_1, 5), db, fourth)
    assert summary.ran == 4 and sorted({t for _, t, _ in fourth.asked}) == [3, 4]
    with Store.open(db, readonly=True) as store:
        rows = [(r["planner"], r["trial"], r["seed"]) for r in store.runs()]
    assert len(rows) == 10 and len(set(rows)) == 10
    assert sorted(rows) == sorted(first.asked + second.asked + fourth.asked)
    assert {r[:2] for r in rows} == {(p, t) for p in ("hybrid", "robot-centric") for t in range(5)}


def test_every_trial_has_its_own_seed_and_the_same_one_in_a_longer_benchmark(krex_easy_1):
    runs = plan_runs(request_for(krex_easy_1, 40))
    assert len(runs) == 80
    seeds = [r.seed for r in runs]
    assert len(set(seeds)) == 80 and all(0 <= s < 2**31 for s in seeds)
    # trial-major order: each trial runs every planner before the next trial starts
    assert [(r.trial, r.planner.name) for r in runs[:4]] == [
        (0, "hybrid"),
        (0, "robot-centric"),
        (1, "hybrid"),
        (1, "robot-centric"),
    ]
    longer = plan_runs(request_for(krex_easy_1, 50))
    assert [r.seed for r in longer[:80]] == seeds
    other_base = plan_runs(request_for(krex_easy_1, 40, seed=1))
    assert not {r.seed for r in other_base} & set(seeds)
    assert run_seed(0, "krex-easy-1", "hybrid", 0) != run_seed(0, "krex-easy-1", "hybrid", 1)
    assert run_seed(0, "krex-easy-1", "hybrid", 0) != run_seed(0, "krex-easy-2", "hybrid", 0)
    # the options of a run carry its seed and the experiment's time limit
    assert runs[3].options().seed == runs[3].seed and runs[3].options().time_limit == 5.0
