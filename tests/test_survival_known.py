"""The survival statistics (`rearrange.bench.survival`) called directly on a few runs whose answers are worked
out by hand here: Kaplan–Meier steps and their log-log bands, the log-rank test, Holm's adjustment, Fisher's
exact test, Wilson intervals, the Kaplan–Meier median and its bootstrap interval, and the equivalence test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rearrange.bench.survival import (
    bootstrap_median,
    equivalence,
    fisher,
    holm,
    kaplan_meier,
    logrank,
    median_time,
    survival_data,
    wilson,
)

Z95 = 1.959963984540054  # the 97.5% point of the standard normal
Z90 = 1.6448536269514722  # the 95% point


def phi_sf(z: float) -> float:
    return 0.5 * math.erfc(z / math.sqrt(2))


def loglog_band(s: float, greenwood_sum: float, z: float = Z95) -> tuple[float, float]:
    """The band of a survival estimate s on the log-log scale (Kalbfleisch & Prentice), as success = 1 - s."""
    se = math.sqrt(greenwood_sum) / abs(math.log(s))
    return 1 - s ** math.exp(-z * se), 1 - s ** math.exp(z * se)


def test_survival_data_clips_solved_runs_to_their_limit_and_censors_the_rest_at_it():
    runs = [
        {"time": 7.0, "solved": True, "timelimit": 6.0},  # the last extension ended after the limit
        {"time": 2.0, "solved": False, "timelimit": 6.0},
        {"time": None, "solved": True, "timelimit": 5.0},
        {"time": math.inf, "solved": 1, "timelimit": 4.0},
        {"time": 1.5, "solved": 1, "timelimit": 6.0},
    ]
    times, events = survival_data(runs)
    assert times.tolist() == [6.0, 6.0, 5.0, 4.0, 1.5]
    assert events.tolist() == [True, False, False, False, True]


# Four runs: solved at 1 s, censored at 2 s, solved at 3 s and at 4 s. At risk 4, 3, 2, 1: S(1) = 3/4,
# S(3) = 3/4 x 1/2 = 3/8, S(4) = 0. Greenwood's sum d / (n (n - d)): 1/12 at 1 s, 1/12 + 1/2 at 3 s.
KM_TIMES, KM_EVENTS = [1.0, 2.0, 3.0, 4.0], [True, False, True, True]


def test_kaplan_meier_steps_and_bands_match_the_hand_computation():
    km = kaplan_meier(KM_TIMES, KM_EVENTS)
    assert km.times.tolist() == KM_TIMES
    assert km.success.tolist() == pytest.approx([1 / 4, 1 / 4, 5 / 8, 1.0])
    low1, high1 = loglog_band(3 / 4, 1 / 12)
    low3, high3 = loglog_band(3 / 8, 1 / 12 + 1 / 2)
    assert km.at(1.0) == pytest.approx((1 / 4, low1, high1))  # a step holds from its own time on
    assert km.at(2.5) == pytest.approx((1 / 4, low1, high1))
    assert km.at(3.0) == pytest.approx((5 / 8, low3, high3))
    # at 4 s S = 0, where the log-log band is undefined: it keeps its last lower bound and reaches 1
    assert km.at(4.0) == pytest.approx((1.0, low3, 1.0))
    assert km.at(99.0) == pytest.approx((1.0, low3, 1.0))
    assert km.at(0.999) == (0.0, 0.0, 0.0)


def test_kaplan_meier_band_at_another_confidence_and_where_the_first_step_reaches_zero():
    km = kaplan_meier(KM_TIMES, KM_EVENTS, confidence=0.90)
    assert km.at(1.0) == pytest.approx((1 / 4, *loglog_band(3 / 4, 1 / 12, Z90)))
    one = kaplan_meier([2.0], [True])  # S = 0 from the first step: no bound to keep, the band is [0, 1]
    assert one.at(2.0) == pytest.approx((1.0, 0.0, 1.0))
    two = kaplan_meier([1.0, 2.0], [True, True])  # S(1) = 1/2, then 0: the band keeps the lower bound at 1 s
    low, high = loglog_band(1 / 2, 1 / 2)
    assert two.at(1.0) == pytest.approx((1 / 2, low, high))
    assert two.at(2.0) == pytest.approx((1.0, low, 1.0))


def test_kaplan_meier_of_runs_that_never_solved_is_zero_at_each_distinct_time():
    km = kaplan_meier([2.0, 1.0, 2.0], [False, False, False])
    assert km.times.tolist() == [1.0, 2.0]
    for values in (km.success, km.low, km.high):
        assert values.tolist() == [0.0, 0.0]
    assert km.at(5.0) == (0.0, 0.0, 0.0)


def test_logrank_of_two_small_samples_matches_the_hand_computation():
    # a solves at 1 and 2 s, b at 3 and 4 s. At 1 s: 4 at risk, 2 of them a, E_a = 1/2, V = 1/4; at 2 s: 3 at
    # risk, 1 of a, E_a = 1/3, V = 2/9; later no a at risk. O_a - E_a = 2 - 5/6 = 7/6, V = 17/36, z = 7/sqrt(17).
    result = logrank([1.0, 2.0], [True, True], [3.0, 4.0], [True, True])
    assert result is not None
    assert result.z == pytest.approx(7 / math.sqrt(17))
    assert result.chi2 == pytest.approx(49 / 17)
    assert result.p == pytest.approx(2 * phi_sf(7 / math.sqrt(17)))
    assert result.sooner == 0
    swapped = logrank([3.0, 4.0], [True, True], [1.0, 2.0], [True, True])
    assert swapped is not None and swapped.z == pytest.approx(-7 / math.sqrt(17)) and swapped.sooner == 1


def test_logrank_is_undefined_without_solutions_or_variance_and_level_on_equal_samples():
    assert logrank([1.0, 2.0], [False, False], [3.0], [False]) is None
    assert logrank([1.0], [True], [1.0], [True]) is None  # both solve at once: no variance
    only_b = logrank([5.0, 5.0], [False, False], [1.0, 2.0], [True, True])
    assert only_b is not None and only_b.sooner == 1
    only_a = logrank([1.0, 2.0], [True, True], [5.0, 5.0], [False, False])
    assert only_a is not None and only_a.sooner == 0
    equal = logrank([1.0, 2.0], [True, True], [1.0, 2.0], [True, True])
    assert equal is not None and equal.z == 0.0 and equal.sooner == -1 and equal.p == pytest.approx(1.0)


def test_logrank_reads_solved_flags_given_as_0_and_1_as_the_database_stores_them():
    # a: solved at 1 and 3 s, censored at 2 s; b: solved at 2 and 4 s. At 1 s: 5 at risk (3 of a), E_a = 3/5,
    # V = 6/25; at 2 s: 4 at risk (2 of a), one solution (b's), E_a = 1/2, V = 1/4; at 3 s: 2 at risk (1 of a),
    # E_a = 1/2, V = 1/4; at 4 s no a at risk. O_a - E_a = 2 - 8/5 = 2/5, V = 37/50, chi-square = 8/37.
    flags = logrank([1.0, 2.0, 3.0], [1, 0, 1], [2.0, 4.0], [1, 1])
    assert flags is not None and flags.chi2 == pytest.approx(8 / 37) and flags.z > 0


def test_holm_adjusts_in_input_order_skipping_missing_values():
    # sorted 0.01, 0.03, 0.04 of 3: 3 x 0.01, 2 x 0.03, then max(0.06, 1 x 0.04)
    assert holm([0.01, 0.04, None, 0.03]) == pytest.approx([0.03, 0.06, None, 0.06])
    assert holm([0.6, 0.7]) == [1.0, 1.0]  # 2 x 0.6 is capped at 1, and the larger stays at 1
    assert holm([None]) == [None]
    assert holm([]) == []


def test_fisher_exact_test_on_hand_counted_tables():
    # 3 of 4 against 0 of 2: margins 4 / 2 and 3 / 3; P(x solved in the first) = C(3, x) C(3, 4 - x) / C(6, 4)
    # is 3/15, 9/15, 3/15 for x = 1, 2, 3; two-sided p sums the tables no likelier than x = 3: 6/15
    assert fisher(3, 4, 0, 2) == pytest.approx(6 / 15)
    assert fisher(0, 2, 3, 4) == pytest.approx(6 / 15)
    assert fisher(3, 3, 0, 3) == pytest.approx(2 / 20)  # 2 of the C(6, 3) tables are as extreme
    assert fisher(2, 4, 1, 2) == pytest.approx(1.0)


@pytest.mark.parametrize(("k", "n", "confidence", "z"), [(3, 10, 0.95, Z95), (0, 8, 0.95, Z95), (7, 7, 0.90, Z90)])
def test_wilson_interval_matches_the_formula(k, n, confidence, z):
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    low, high = wilson(k, n) if confidence == 0.95 else wilson(k, n, confidence)
    assert (low, high) == pytest.approx((centre - half, centre + half))


def test_median_time_is_where_the_success_estimate_first_reaches_one_half():
    assert median_time([4.0, 3.0, 2.0, 1.0], [True] * 4) == 2.0  # S(2) = 1/2 exactly
    assert median_time([1.0, 2.0, 3.0], [True] * 3) == 2.0  # S(2) = 1/3
    # censored at 2 s: S(1) = 4/5, S(3) = 8/15, S(4) = 4/15
    assert median_time([1.0, 2.0, 3.0, 4.0, 5.0], [True, False, True, True, True]) == 4.0
    # a solution and a censoring at 1 s: the solution counts first, with 3 at risk: S(1) = 2/3, S(2) = 0
    assert median_time([1.0, 1.0, 2.0], [False, True, True]) == 2.0
    assert median_time([1.0, 2.0], [True, False]) == 1.0  # S(1) = 1/2
    assert median_time([1.0, 2.0, 3.0], [True, False, False]) == math.inf
    assert median_time([], []) == math.inf


def test_bootstrap_median_interval_of_known_resample_distributions():
    # two runs solved at 1 and 2 s: a resample's median is 2 only for (2, 2), a quarter of resamples
    assert bootstrap_median([1.0, 2.0], [True, True], resamples=999) == (1.0, 2.0)
    assert bootstrap_median([1.0, 2.0], [True, True]) == (1.0, 2.0)
    # at 30% confidence the bounds are the 35% and 65% points: both 1 s (3 in 4 resamples have median 1)
    assert bootstrap_median([1.0, 2.0], [True, True], confidence=0.3, resamples=999) == (1.0, 1.0)
    assert bootstrap_median([2.0, 2.0, 2.0], [True] * 3, resamples=99) == (2.0, 2.0)
    low, high = bootstrap_median([1.0, 5.0], [True, False], resamples=999)
    assert (low, high) == (1.0, math.inf)  # (5, 5) never reaches one half
    assert all(math.isnan(x) for x in bootstrap_median([1.0], [True]))
    # resampled in pairs: a censored time never comes back as a solution (at 30% confidence, 1 s and 1 s)
    assert bootstrap_median([1.0, 2.0], [True, False], confidence=0.3, resamples=999) == (1.0, 1.0)


def test_bootstrap_median_resamples_runs_as_scipy_does_with_the_given_seed():
    from scipy import stats

    times, events = [1.0, 2.0, 3.0], [True, True, True]
    for seed in (3, 5):
        # the 50% interval of three runs' medians lies on a boundary, so it depends on every resample drawn
        reference = stats.bootstrap(
            (times, events), median_time, paired=True, vectorized=False, n_resamples=999, confidence_level=0.5,
            method="percentile", rng=np.random.default_rng(seed),
        ).confidence_interval  # fmt: skip
        got = bootstrap_median(times, events, confidence=0.5, resamples=999, seed=seed)
        assert got == (reference.low, reference.high)


def test_equivalence_of_success_rates_against_the_written_out_tost():
    # 45 of 50 against 44 of 50: adjusted 46/52 and 45/52
    pa, pb = 46 / 52, 45 / 52
    se = math.sqrt(pa * (1 - pa) / 52 + pb * (1 - pb) / 52)
    d = pa - pb
    result = equivalence(45, 50, 44, 50)
    assert result.difference == pytest.approx(0.02)
    assert result.margin == 0.10
    assert (result.low, result.high) == pytest.approx((d - Z90 * se, d + Z90 * se))
    assert result.p == pytest.approx(max(phi_sf((d + 0.10) / se), phi_sf((0.10 - d) / se)))
    # the other way round the lower test is the larger one
    back = equivalence(44, 50, 45, 50, margin=0.2, alpha=0.025)
    assert back.difference == pytest.approx(-0.02) and back.margin == 0.2
    assert (back.low, back.high) == pytest.approx((-d - Z95 * se, -d + Z95 * se))
    assert back.p == pytest.approx(phi_sf((0.2 - d) / se))
    # 0 of 10 against 10 of 10 stays defined and far from equivalent
    apart = equivalence(0, 10, 10, 10)
    assert apart.difference == -1.0 and apart.p == pytest.approx(
        phi_sf((0.1 - 10 / 12) / math.sqrt(2 * (11 / 144) / 12))
    )
