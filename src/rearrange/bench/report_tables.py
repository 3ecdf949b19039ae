"""Building blocks of `rearrange report`: markdown tables and cells, planner names' kinds and options,
and the tests between two planners of a group (`_Pair`: log-rank, Fisher, the equivalence test)."""

from __future__ import annotations

import math
import re
import statistics

from rearrange.bench import survival
from rearrange.bench.stats import format_p

DEFAULT_MARGIN = 0.10  # equivalence margin on success at the limit: 10 percentage points
ALPHA = 0.05


def _ordered(values, order=()) -> list:
    seen = list(dict.fromkeys(values))
    return [v for v in order if v in seen] + [v for v in seen if v not in order]


def _table(headers: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _pct(k: int, n: int) -> str:
    return f"{100 * k / n:.1f}% ({k}/{n})" if n else "n/a"


def _seconds(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.2f} s"


def _median(xs) -> float | None:
    xs = list(xs)
    return statistics.median(xs) if xs else None


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "group"


def _ci_pct(low: float, high: float) -> str:
    return f"{100 * low:.1f}–{100 * high:.1f}%"


def _time_or_open(t: float, limit: float) -> str:
    return f"> {limit:g} s" if not math.isfinite(t) else f"{t:.2f} s"


def _median_cell(times, events, limit: float) -> str:
    median = survival.median_time(times, events)
    low, high = survival.bootstrap_median(times, events)
    if not math.isfinite(median):
        shown = f"not reached (> {limit:g} s)"
    else:
        shown = f"{median:.2f} s"
    if math.isnan(low):
        return shown
    return f"{shown} [{_time_or_open(low, limit)}, {_time_or_open(high, limit)}]"


def _kind(planner: str) -> str:
    """The planner's base name (`hybrid` of `hybrid:preset=paper`)."""
    return planner.split(":", 1)[0]


def _options(planner: str) -> dict[str, str]:
    rest = planner.split(":", 1)[1] if ":" in planner else ""
    return dict(item.split("=", 1) for item in rest.split(",") if "=" in item)


class _Pair:
    """The tests between two planners of one group."""

    def __init__(self, a: str, b: str, data: dict, margin: float):
        self.a, self.b = a, b
        (ta, ea), (tb, eb) = data[a], data[b]
        self.k_a, self.n_a, self.k_b, self.n_b = int(ea.sum()), len(ea), int(eb.sum()), len(eb)
        self.logrank = survival.logrank(ta, ea, tb, eb)
        self.fisher = survival.fisher(self.k_a, self.n_a, self.k_b, self.n_b)
        self.tost = survival.equivalence(self.k_a, self.n_a, self.k_b, self.n_b, margin, ALPHA)
        self.logrank_holm: float | None = None
        self.fisher_holm: float | None = None

    def sooner(self) -> str | None:
        """The planner that solves sooner by the log-rank test (Holm-adjusted p < alpha), else None."""
        if self.logrank is None or self.logrank_holm is None or self.logrank_holm >= ALPHA:
            return None
        return {0: self.a, 1: self.b}.get(self.logrank.sooner)

    def equivalent(self) -> bool:
        return self.tost.p < ALPHA


def _pairs(planners: list[str], data: dict, margin: float) -> list[_Pair]:
    pairs = [_Pair(a, b, data, margin) for i, a in enumerate(planners) for b in planners[i + 1 :]]
    for p, adjusted in zip(pairs, survival.holm([p.logrank.p if p.logrank else None for p in pairs])):
        p.logrank_holm = adjusted
    for p, adjusted in zip(pairs, survival.holm([p.fisher for p in pairs])):
        p.fisher_holm = adjusted
    return pairs


def _pair_rows(pairs: list[_Pair], margin: float) -> list[list]:
    rows = []
    for p in pairs:
        lr = p.logrank
        rows.append(
            [
                p.a,
                p.b,
                f"{100 * p.tost.difference:+.1f} pp",
                format_p(p.fisher),
                format_p(p.fisher_holm),
                "n/a" if lr is None else f"{lr.chi2:.3f}",
                "n/a" if lr is None else format_p(lr.p),
                format_p(p.logrank_holm),
                p.sooner() or "no difference shown",
                f"[{100 * p.tost.low:+.1f}, {100 * p.tost.high:+.1f}] pp",
                format_p(p.tost.p),
                "yes" if p.equivalent() else "not shown",
            ]
        )
    return rows


_PAIR_HEADERS = [
    "planner A",
    "planner B",
    "success A - B",
    "Fisher p",
    "Fisher p (Holm)",
    "log-rank chi²",
    "log-rank p",
    "log-rank p (Holm)",
    "solves sooner (log-rank)",
    "90% CI of A - B (adjusted)",
    "TOST p",
    "equivalent",
]


def _p_clause(p: float | None) -> str:
    """ "= 0.0123" or "< 0.0001" (so a sentence never reads "p = < 0.0001")."""
    text = format_p(p)
    return text if text.startswith("<") else f"= {text}"
