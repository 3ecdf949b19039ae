"""The goal-count study's table from runs of known outcome: success with its Wilson interval, and the
Kaplan–Meier median with unsolved runs censored at the limit."""

import csv
import math

import pytest

from rearrange.bench.experiments import goal_count
from rearrange.bench.spec import PlannerSpec
from rearrange.bench.store import Status

LIMIT = 120.0
# plan time per (goal count, planner, trial); None: not solved within the limit
KNOWN = {
    (1, "hybrid"): [1.0, 2.0, 3.0, 4.0],
    (1, "sequential"): [5.0, None, 7.0, None],
    (2, "hybrid"): [10.0, None, 30.0, 20.0],
    (2, "sequential"): [None, None, None, 8.0],
}


class KnownExecutor:
    """Answers each run with its outcome from KNOWN instead of planning."""

    def run(self, todo, on_done, tick):
        for spec in todo:
            n = int(spec.scene.name.rsplit("-", 1)[1])
            t = KNOWN[(n, spec.planner.name)][spec.trial]
            solved = t is not None
            status = Status.EXACT_SOLUTION if solved else Status.TIMEOUT
            on_done(spec, {"status": int(status), "solved": solved, "stats": {"plan_time": t if solved else LIMIT}})


def test_goal_count_table_counts_unsolved_runs_as_censored(tmp_path):
    planners = (PlannerSpec("hybrid"), PlannerSpec("sequential"))
    written = goal_count([1, 2], planners, 4, LIMIT, tmp_path / "gc.db", tmp_path / "out", KnownExecutor())
    assert [p.name for p in written] == ["goal_count.csv", "goal_count.png"]
    assert written[1].stat().st_size > 0
    rows = {(int(r["goals"]), r["planner"]): r for r in csv.DictReader(written[0].open())}
    assert set(rows) == set(KNOWN)

    def number(row, key):
        return float(row[key])

    # 4 of 4 solved: the median is the 2nd smallest time, 2 s; Wilson's interval for 4/4 at z = 1.96 is
    # [n / (n + z^2), 1] = [0.5102, 1]
    z = 1.959963984540054
    one = rows[(1, "hybrid")]
    assert (int(one["runs"]), int(one["solved"])) == (4, 4)
    assert number(one, "median_time") == 2.0 and number(one, "median_time_solved") == 2.5
    assert number(one, "success_low") == pytest.approx(4 / (4 + z * z)) and number(one, "success_high") == 1.0
    # 2 of 4 solved (5 s and 7 s): S drops to 3/4 at 5 s and to 3/4 * 2/3 = 1/2 at 7 s, so the median is 7 s
    half = rows[(1, "sequential")]
    assert number(half, "median_time") == 7.0 and number(half, "median_time_solved") == 6.0
    centre, spread = (2 + z * z / 2) / (4 + z * z), z / (4 + z * z) * math.sqrt(4 * 0.25 + z * z / 4)
    assert number(half, "success_low") == pytest.approx(centre - spread)
    assert number(half, "success_high") == pytest.approx(centre + spread)
    # 3 of 4 solved (10, 20, 30 s): S is 3/4 at 10 s and 1/2 at 20 s
    assert number(rows[(2, "hybrid")], "median_time") == 20.0
    # 1 of 4 solved: S never reaches 1/2 within the limit, however fast the one solution
    few = rows[(2, "sequential")]
    assert math.isinf(number(few, "median_time")) and number(few, "median_time_solved") == 8.0
    assert number(few, "success_rate") == 0.25 and number(few, "time_limit") == LIMIT
