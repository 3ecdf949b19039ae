"""The report's sections for particular studies: success against p_rand (the paper's Fig. 14) and our
planners against OMPL's baselines, scene by scene."""

from __future__ import annotations

import math
from pathlib import Path

from rearrange.bench import survival
from rearrange.bench.atomic import save_figure
from rearrange.bench.report_tables import (
    ALPHA,
    DEFAULT_MARGIN,
    _kind,
    _median_cell,
    _options,
    _ordered,
    _Pair,
    _table,
    _time_or_open,
)
from rearrange.bench.stats import format_p


def _p_rand_section(runs: list[dict], out: Path, written: list) -> list[str]:
    """Success at the limit against p_rand (the paper's Fig. 14) for hybrid planners that differ only in
    p_rand; writes p_rand.png. Empty if the database holds no such family."""
    families: dict[tuple, dict[float, str]] = {}
    for name in dict.fromkeys(r["planner"] for r in runs):
        options = _options(name)
        if _kind(name) != "hybrid" or "p_rand" not in options:
            continue
        try:
            value = float(options.pop("p_rand"))
        except ValueError:
            continue
        families.setdefault(tuple(sorted(options.items())), {})[value] = name
    families = {k: v for k, v in families.items() if len(v) >= 2}
    if not families:
        return []
    from matplotlib.figure import Figure

    md = ["## Success against p_rand", ""]
    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for key, values in families.items():
        order = sorted(values)
        family = ", ".join(f"{k}={v}" for k, v in key) or "defaults otherwise"
        rows = []
        for experiment in _ordered(r["experiment"] for r in runs if r["planner"] in values.values()):
            e_runs = [r for r in runs if r["experiment"] == experiment]
            cells, rates, lows, highs = [], [], [], []
            for v in order:
                rs = [r for r in e_runs if r["planner"] == values[v]]
                k, n = sum(1 for r in rs if r["solved"]), len(rs)
                cells.append(f"{k}/{n}" if n else "–")
                if n:
                    low, high = survival.wilson(k, n)
                    rates.append(100 * k / n)
                    lows.append(100 * (k / n - low))
                    highs.append(100 * (high - k / n))
                else:
                    rates.append(math.nan)
                    lows.append(0.0)
                    highs.append(0.0)
            limit = max(r["timelimit"] for r in e_runs)
            rows.append([f"{experiment} ({limit:g} s)", *cells])
            label = experiment if len(families) == 1 else f"{experiment} ({family})"
            ax.errorbar(order, rates, yerr=[lows, highs], marker="o", capsize=3, label=label)
        md += [
            f"Hybrid planner ({family}): runs solved within the time limit, per p_rand value; the figure shows "
            "the success rate with 95% Wilson intervals.",
            "",
            _table(["scene (time limit)", *(f"p_rand = {v:g}" for v in order)], rows),
            "",
        ]
        tests = [
            row
            for experiment in _ordered(r["experiment"] for r in runs if r["planner"] in values.values())
            for row in _p_rand_tests(experiment, [r for r in runs if r["experiment"] == experiment], values)
        ]
        if tests:
            md += [
                "Each value against the scene's best (the most runs solved, then the soonest Kaplan–Meier "
                "median): Fisher's exact test on success at the limit and the log-rank test on time to "
                "solution, each Holm-adjusted over every pair of the scene's values (the best is picked after "
                "the fact, so the adjustment covers all the pairs it could have been). A value is *separated* "
                f"from the best when either adjusted p is below {ALPHA:g}.",
                "",
                _table(_P_RAND_TEST_HEADERS, tests),
                "",
            ]
    ax.set_xlabel("p_rand")
    ax.set_ylabel("success rate at the time limit (%)")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(0, 102)
    ax.set_title("Success rate vs p_rand (95% Wilson intervals)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    png = out / "p_rand.png"
    save_figure(fig, png)
    written.append(png)
    return [*md, f"![Success rate vs p_rand]({png.name})", ""]


_P_RAND_TEST_HEADERS = [
    "scene",
    "p_rand",
    "solved",
    "Kaplan–Meier median",
    "Fisher p against the best (Holm)",
    "log-rank p against the best (Holm)",
    "against the best",
]


def _p_rand_tests(experiment: str, e_runs: list[dict], values: dict[float, str]) -> list[list[str]]:
    """Table rows for one scene of a p_rand study: every value's success and Kaplan–Meier median, and its
    tests against the scene's best value (see `_p_rand_section`)."""
    data = {}  # p_rand as shown -> (times, solved) of its runs
    for v in sorted(values):
        rs = [r for r in e_runs if r["planner"] == values[v]]
        if rs:
            data[f"{v:g}"] = survival.survival_data(rs)
    if len(data) < 2:
        return []
    limit = max(float(r["timelimit"]) for r in e_runs)

    def rank(value: str) -> tuple[float, float]:
        times, events = data[value]
        return float(events.mean()), -survival.median_time(times, events)

    best = max(data, key=rank)
    # every pair, adjusted together: the best is chosen after seeing the data, and Holm over all pairs
    # holds the family-wise error for any pairs picked from them
    others = [v for v in data if v != best]
    pairs = {v: _Pair(best, v, data, DEFAULT_MARGIN) for v in others}
    rest = [_Pair(a, b, data, DEFAULT_MARGIN) for i, a in enumerate(others) for b in others[i + 1 :]]
    family = [*pairs.values(), *rest]
    fisher_holm = survival.holm([p.fisher for p in family])
    logrank_holm = survival.holm([p.logrank.p if p.logrank else None for p in family])
    for p, f, lr in zip(family, fisher_holm, logrank_holm):
        p.fisher_holm, p.logrank_holm = f, lr
    rows = []
    for value, (times, events) in data.items():
        cells = [experiment, value, f"{int(events.sum())}/{len(events)}", _median_cell(times, events, limit)]
        pair = pairs.get(value)
        if pair is None:
            rows.append([*cells, "–", "–", "the best"])
            continue
        fewer = pair.fisher_holm is not None and pair.fisher_holm < ALPHA and pair.k_b * pair.n_a < pair.k_a * pair.n_b
        slower = pair.sooner() == best
        verdict = " and ".join(word for word, hit in (("fewer solved", fewer), ("slower", slower)) if hit)
        rows.append([*cells, format_p(pair.fisher_holm), format_p(pair.logrank_holm), verdict or "not separated"])
    return rows


def _ratio_cell(ours: float, best: float, limit: float) -> tuple[str, float]:
    """The ratio of two Kaplan–Meier medians as shown, and its upper bound (inf if none): a median not
    reached lies beyond the limit, so the ratio is then a bound."""
    if math.isfinite(ours) and math.isfinite(best):
        return f"{ours / best:.3g}", ours / best
    if math.isfinite(ours):
        return f"< {ours / limit:.3g}", ours / limit
    if math.isfinite(best):
        return f"> {limit / best:.3g}", math.inf
    return "—", math.inf


def _baseline_section(runs: list[dict], planner_order) -> list[str]:
    """Per scene, each of our planners' Kaplan–Meier median time against that of the OMPL baseline with the
    lowest one there; empty unless the runs hold both kinds."""
    planners = _ordered([r["planner"] for r in runs], planner_order)
    baselines = [p for p in planners if _kind(p).startswith("ompl-")]
    ours = [p for p in planners if p not in baselines]
    if not baselines or not ours:
        return []
    rows: list[list] = []
    bounds: dict[str, list[float]] = {p: [] for p in ours}
    for experiment in sorted({r["experiment"] for r in runs}):
        e_runs = [r for r in runs if r["experiment"] == experiment]
        limit = max(r["timelimit"] for r in e_runs)
        medians = {}
        for p in planners:
            rs = [r for r in e_runs if r["planner"] == p]
            if rs:
                medians[p] = survival.median_time(*survival.survival_data(rs))
        present = [p for p in baselines if p in medians]
        if not present:
            continue
        best = min(present, key=lambda p: medians[p])
        reached = math.isfinite(medians[best])
        for p in (p for p in ours if p in medians):
            shown, bound = _ratio_cell(medians[p], medians[best], limit)
            bounds[p].append(bound)
            rows.append(
                [
                    experiment,
                    p,
                    _time_or_open(medians[p], limit),
                    best if reached else "none reached its median",
                    _time_or_open(medians[best], limit),
                    shown,
                ]
            )
    if not rows:
        return []
    summary = []
    for p in ours:
        if bounds[p]:
            n = len(bounds[p])
            below = sum(b < 1.0 for b in bounds[p])
            fifth = sum(b <= 0.2 for b in bounds[p])
            summary.append(
                f"- {p}: sooner than every baseline on {below} of {n} scenes, five times sooner or more on {fifth}."
            )
    return [
        "## Against OMPL's planners",
        "",
        "Per scene, the Kaplan–Meier median time to solution of each of our planners and of the OMPL baseline "
        "with the lowest median there (runs not solved are censored at the limit; `> limit` where fewer than "
        "half solved); ratio = ours / that baseline's, a bound where one median is not reached. A ratio counts "
        "below 1, or at most 0.2, only where its bound shows it.",
        "",
        _table(["scene", "planner", "median", "best baseline", "its median", "ratio"], rows),
        "",
        *summary,
        "",
    ]
