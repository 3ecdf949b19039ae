"""Survival statistics of benchmark runs: time to the first verified solution, right-censored.

A run is an *event* at its plan time if it solved (path verified by replay); every other run (no path
within the limit, crashed, killed, or failed verification) is *censored* at its time limit: we know only
that it did not solve by then. Censoring, rather than counting the limit as a plan time, is what keeps
the tests valid when many runs hit the limit (a cell of runs all at the limit has no variance, and a mean
of censored times is biased toward the limit).

- `kaplan_meier`: the Kaplan–Meier estimate of the success probability by time t (1 - S(t), from
  `scipy.stats.ecdf`) with a pointwise 95% band (Greenwood variance, log-log transform).
- `logrank`: the two-sample log-rank test (`scipy.stats.logrank`), as chi-square with 1 degree of freedom.
- `holm`: Holm's step-down adjustment of a family of p-values.
- `fisher`, `wilson`: Fisher's exact test and the Wilson score interval on success at the limit.
- `median_time`, `bootstrap_median`: the time by which half the runs solved (Kaplan–Meier median) and a
  percentile-bootstrap interval for it (`scipy.stats.bootstrap`, resampling runs, seeded).
- `equivalence`: two one-sided tests (TOST) that two success rates differ by less than a margin, on
  Agresti–Caffo adjusted Wald statistics.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "Equivalence",
    "KaplanMeier",
    "LogRank",
    "bootstrap_median",
    "equivalence",
    "fisher",
    "holm",
    "kaplan_meier",
    "logrank",
    "median_time",
    "survival_data",
    "wilson",
]


def survival_data(runs: Sequence[dict]) -> tuple[np.ndarray, np.ndarray]:
    """(times, solved) of benchmark runs (dicts with `time`, `solved`, `timelimit`): a solved run's plan
    time clipped to its limit (the last extension can end just after it), an unsolved run's limit."""
    times, events = [], []
    for r in runs:
        limit = float(r["timelimit"])
        t = r["time"]
        solved = bool(r["solved"]) and t is not None and math.isfinite(t)
        times.append(min(float(t), limit) if solved else limit)
        events.append(solved)
    return np.asarray(times, float), np.asarray(events, bool)


def _censored(times, events):
    from scipy.stats import CensoredData

    times, events = np.asarray(times, float), np.asarray(events, bool)
    return CensoredData(uncensored=times[events], right=times[~events])


@dataclass
class KaplanMeier:
    """Step function of the success probability: `success[i]` holds from `times[i]` on (until the next
    time); 0 before `times[0]`. `low`, `high`: the pointwise 95% band."""

    times: np.ndarray
    success: np.ndarray
    low: np.ndarray
    high: np.ndarray

    def at(self, t: float) -> tuple[float, float, float]:
        """(success, low, high) at time t."""
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        if i < 0:
            return 0.0, 0.0, 0.0
        return float(self.success[i]), float(self.low[i]), float(self.high[i])


def kaplan_meier(times: ArrayLike, events: ArrayLike, confidence: float = 0.95) -> KaplanMeier:
    """Kaplan–Meier success curve 1 - S(t) with a log-log Greenwood band (`scipy.stats.ecdf`). Where S(t)
    reaches 0 the log-log band is undefined; there the band keeps its last defined bound and reaches 1."""
    from scipy import stats

    t_all, solved = np.asarray(times, float), np.asarray(events, bool)
    if not solved.any():  # nothing solved: success 0 throughout, no band to speak of
        t = np.unique(t_all)
        zero = np.zeros(len(t))
        return KaplanMeier(t, zero, zero, zero.copy())
    sf = stats.ecdf(_censored(t_all, solved)).sf
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ci = sf.confidence_interval(confidence, method="log-log")
    s = np.asarray(sf.probabilities, float)
    s_low, s_high = np.array(ci.low.probabilities, float), np.array(ci.high.probabilities, float)
    for i in range(len(s)):
        if not math.isfinite(s_low[i]) or not math.isfinite(s_high[i]):
            s_low[i] = 0.0
            s_high[i] = s_high[i - 1] if i > 0 and math.isfinite(s_high[i - 1]) else 1.0
    return KaplanMeier(np.asarray(sf.quantiles, float), 1.0 - s, 1.0 - s_high, 1.0 - s_low)


@dataclass
class LogRank:
    """Log-rank test of two samples: chi-square (1 df), p-value, and which sample solves sooner."""

    chi2: float
    p: float
    z: float  # signed: > 0 when the first sample has more solutions than expected (solves sooner)

    @property
    def sooner(self) -> int:
        """0 if the first sample solves sooner, 1 if the second does, -1 if neither."""
        return 0 if self.z > 0 else 1 if self.z < 0 else -1


def logrank(times_a, events_a, times_b, events_b) -> LogRank | None:
    """`scipy.stats.logrank` of two samples; None if neither has a solution (the test is undefined)."""
    from scipy import stats

    if not (np.any(events_a) or np.any(events_b)):
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = stats.logrank(_censored(times_a, events_a), _censored(times_b, events_b))
    z = float(result.statistic)
    if not math.isfinite(z):
        return None
    return LogRank(z * z, float(result.pvalue), z)


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Holm's step-down adjusted p-values (family-wise error), in the input order; None stays None and
    does not count toward the family."""
    present = [(p, i) for i, p in enumerate(pvalues) if p is not None]
    m = len(present)
    adjusted: list[float | None] = [None] * len(pvalues)
    running = 0.0
    for rank, (p, i) in enumerate(sorted(present)):
        running = max(running, min(1.0, (m - rank) * p))
        adjusted[i] = running
    return adjusted


def fisher(k_a: int, n_a: int, k_b: int, n_b: int) -> float:
    """Two-sided p-value of Fisher's exact test on the 2x2 table of solved / unsolved runs."""
    from scipy import stats

    return float(stats.fisher_exact([[k_a, n_a - k_a], [k_b, n_b - k_b]]).pvalue)


def wilson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a success probability from k of n (`scipy.stats.binomtest`)."""
    from scipy import stats

    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def median_time(times, events) -> float:
    """Kaplan–Meier median: the earliest time by which the estimated success probability reaches 1/2
    (inf if it never does). With no censoring before the last solution this is the ceil(n/2)-th
    smallest time."""
    times, events = np.asarray(times, float), np.asarray(events, bool)
    order = np.lexsort((~events, times))  # by time, solutions before censorings at equal times
    t, e = times[order], events[order]
    at_risk = len(t) - np.arange(len(t))
    survival = np.cumprod(np.where(e, 1.0 - 1.0 / at_risk, 1.0))
    reached = np.nonzero(e & (survival <= 0.5 + 1e-12))[0]
    return float(t[reached[0]]) if len(reached) else math.inf


def bootstrap_median(
    times, events, confidence: float = 0.95, resamples: int = 9999, seed: int = 0
) -> tuple[float, float]:
    """Percentile-bootstrap interval of `median_time` (runs resampled with replacement; `seed` makes it
    reproducible). A bound of inf means the median is not reached in that share of resamples."""
    from scipy import stats

    times, events = np.asarray(times, float), np.asarray(events, bool)
    if len(times) < 2:
        return math.nan, math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        result = stats.bootstrap(
            (times, events),
            lambda t, e: median_time(t, e),
            paired=True,
            vectorized=False,
            n_resamples=resamples,
            confidence_level=confidence,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    ci = result.confidence_interval
    return float(ci.low), float(ci.high)


@dataclass
class Equivalence:
    """TOST on success rates A - B with margin +-`margin`: p < alpha means "equivalent within the margin"."""

    difference: float  # observed k_a/n_a - k_b/n_b
    low: float  # the (1 - 2 alpha) interval of the adjusted difference
    high: float
    p: float  # the larger of the two one-sided p-values
    margin: float


def equivalence(k_a: int, n_a: int, k_b: int, n_b: int, margin: float = 0.10, alpha: float = 0.05) -> Equivalence:
    """Two one-sided z-tests of H0: |p_a - p_b| >= margin, on the Agresti–Caffo adjusted proportions
    (one success and one failure added to each sample, which keeps the standard error positive at 0% and
    100%). Equivalent at level alpha iff p < alpha, i.e. iff the (1 - 2 alpha) interval lies inside the margin."""
    from scipy.stats import norm

    pa, pb = (k_a + 1) / (n_a + 2), (k_b + 1) / (n_b + 2)
    d = pa - pb
    se = math.sqrt(pa * (1 - pa) / (n_a + 2) + pb * (1 - pb) / (n_b + 2))
    p_lower = float(norm.sf((d + margin) / se))  # H0: d <= -margin
    p_upper = float(norm.sf((margin - d) / se))  # H0: d >= +margin
    z = float(norm.ppf(1 - alpha))
    return Equivalence(k_a / n_a - k_b / n_b, d - z * se, d + z * se, max(p_lower, p_upper), margin)
