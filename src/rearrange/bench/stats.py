"""Statistics of benchmark runs: censored plan times, success-rate curves, one-way ANOVA with Tukey HSD.

Censoring rule: a run that did not solve (not found within the limit, crashed, killed, or failed
verification) counts with the time limit as its plan time; a solved run counts with its plan time clipped
to the limit (the planner checks the limit between extensions, so its last extension can end slightly
after it). ANOVA and Tukey HSD then compare mean censored plan times, as the paper does.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Comparison", "censored_time", "compare_times", "format_p", "success_curve", "success_rate"]


def censored_time(time: float | None, solved: bool, limit: float) -> float:
    """The plan time a run counts with: min(time, limit) if solved, else the limit."""
    if not solved or time is None or not math.isfinite(time):
        return float(limit)
    return float(min(time, limit))


def success_curve(solve_times: Sequence[float], n_runs: int, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """Step curve (for `drawstyle="steps-post"`) of the fraction of `n_runs` solved by time t, 0 <= t <= limit;
    `solve_times` are the plan times of the solved runs."""
    t = np.sort(np.minimum(np.asarray(solve_times, float), limit))
    n = max(int(n_runs), 1)
    xs = np.concatenate([[0.0], t, [limit]])
    ys = np.concatenate([[0.0], np.arange(1, len(t) + 1) / n, [len(t) / n]])
    return xs, ys


def success_rate(solve_times: Sequence[float], n_runs: int, t: float) -> float:
    """Fraction of `n_runs` solved within `t` seconds."""
    return float(np.sum(np.asarray(solve_times, float) <= t) / n_runs) if n_runs else float("nan")


@dataclass
class Comparison:
    """One-way ANOVA over planners' samples and Tukey HSD p-values for every pair (None where undefined)."""

    planners: list[str]
    n: list[int]
    means: list[float]
    f: float | None = None
    p: float | None = None
    pairs: dict[tuple[str, str], float | None] = field(default_factory=dict)
    mean_differences: dict[tuple[str, str], float] = field(default_factory=dict)
    note: str | None = None


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def compare_times(samples: Mapping[str, Sequence[float]]) -> Comparison:
    """`scipy.stats.f_oneway` and `scipy.stats.tukey_hsd` on the planners' samples (e.g. censored plan
    times). Planners with fewer than 2 samples are left out; with fewer than 2 planners left there is no test."""
    from scipy import stats

    kept = {name: np.asarray(v, float) for name, v in samples.items() if len(v) >= 2}
    dropped = [name for name in samples if name not in kept]
    result = Comparison(list(kept), [len(v) for v in kept.values()], [float(v.mean()) for v in kept.values()])
    notes = [f"left out (fewer than 2 runs): {', '.join(dropped)}"] if dropped else []
    if len(kept) < 2:
        result.note = "; ".join(notes + ["fewer than 2 planners with at least 2 runs: no test"])
        return result
    groups = list(kept.values())
    if all(np.ptp(g) == 0 for g in groups):
        notes.append("no variance within any planner (e.g. every run censored at the limit): no test")
        result.note = "; ".join(notes)
        return result
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        anova = stats.f_oneway(*groups)
        tukey = stats.tukey_hsd(*groups)
    result.f, result.p = _finite(anova.statistic), _finite(anova.pvalue)
    names = result.planners
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            result.pairs[(names[i], names[j])] = _finite(tukey.pvalue[i, j])
            result.mean_differences[(names[i], names[j])] = float(tukey.statistic[i, j])
    result.note = "; ".join(notes) or None
    return result


def format_p(p: float | None) -> str:
    """A p-value for tables: 4 decimals, `< 0.0001` below that, `n/a` if undefined."""
    if p is None or not math.isfinite(p):
        return "n/a"
    return "< 0.0001" if p < 0.0001 else f"{p:.4f}"
