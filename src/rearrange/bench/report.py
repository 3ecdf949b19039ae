"""`rearrange report`: figures and a markdown report from a benchmark database.

Per scene group ("easy", "difficult" from the scene tags or name, else "all"): the success rate as a
function of plan time per planner (the paper's Figs. 7a, 9, 11, 12) as a PNG, and a one-way ANOVA with
Tukey HSD post-hoc test on plan time between planners, unsolved runs censored at the time limit. Then the
share of solved paths that end in an object-centric primitive (the paper reports 89.2% for KRex's hybrid
planner), random vs primitive action counts, and success rate and median time per scene and planner.
"""

from __future__ import annotations

import datetime
import re
import statistics
from collections import Counter
from pathlib import Path

from rearrange.bench.atomic import atomic_write_text, save_figure
from rearrange.bench.spec import BenchError, reproduce_command
from rearrange.bench.stats import censored_time, compare_times, format_p, success_curve
from rearrange.bench.store import Store

__all__ = ["GROUP_ORDER", "write_report"]

GROUP_ORDER = ("easy", "difficult", "all")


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


def _success_figure(
    group: str, planners: list[str], by_planner: dict[str, list[dict]], limit: float, scenes: list[str]
):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for planner in planners:
        runs = by_planner[planner]
        times = [censored_time(r["time"], True, r["timelimit"]) for r in runs if r["solved"]]
        xs, ys = success_curve(times, len(runs), limit)
        ax.plot(xs, 100 * ys, drawstyle="steps-post", linewidth=1.8, label=f"{planner} (n={len(runs)})")
    ax.set_xlim(0, limit)
    ax.set_ylim(0, 102)
    ax.set_xlabel("plan time (s)")
    ax.set_ylabel("success rate (%)")
    shown = ", ".join(scenes[:4]) + (", ..." if len(scenes) > 4 else "")
    ax.set_title(f"{group} scenes: {shown}", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return fig


def _path_rows(planners: list[str], runs: list[dict]) -> list[list]:
    rows = []
    for planner in planners:
        solved = [r for r in runs if r["planner"] == planner and r["solved"]]
        ends = sum(1 for r in solved if r["ends_in_primitive"])
        n_random = sum(r["random_actions"] or 0 for r in solved)
        n_primitive = sum(r["primitive_actions"] or 0 for r in solved)
        total = n_random + n_primitive
        rows.append(
            [
                planner,
                len(solved),
                _pct(ends, len(solved)),
                n_random,
                n_primitive,
                f"{100 * n_primitive / total:.1f}%" if total else "n/a",
                f"{total / len(solved):.1f}" if solved else "n/a",
            ]
        )
    return rows


def write_report(db: str | Path, out_dir: str | Path, label: str | None = None) -> list[Path]:
    """Write `report.md` and one `success_GROUP.png` per scene group into `out_dir` (created if needed);
    returns the files written. `label` keeps only the experiments of that `--experiment` label."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise BenchError(f"--out {out}: exists and is not a folder")
    with Store.open(db, readonly=True) as store:
        runs = store.runs(label)
        planner_order = store.planner_order()
    if not runs:
        raise BenchError(f"{db}: no runs" + (f" with --experiment {label!r}" if label else ""))
    out.mkdir(parents=True, exist_ok=True)
    planners_all = _ordered([r["planner"] for r in runs], planner_order)
    groups = _ordered([r["group"] for r in runs], GROUP_ORDER)
    written: list[Path] = []
    md = [
        f"# Benchmark report: {Path(db).name}",
        "",
        f"{len(runs)} runs of {len(planners_all)} planners on {len({r['experiment'] for r in runs})} experiments"
        + (f" (label {label!r})" if label else "")
        + f"; generated {datetime.datetime.now():%Y-%m-%d %H:%M}.",
        "",
        "Plan time is the planner's time to its first solution; a run counts as solved only if the path was "
        "verified by replay in a fresh world. **Censoring:** runs that did not solve (no path within the time "
        "limit, crashed, killed after the limit plus grace, or failed verification) count with the time limit "
        "as their plan time in the ANOVA and Tukey HSD tests, and solved runs with their plan time clipped to "
        "the limit. The tests compare mean censored plan time between planners (one-way ANOVA, "
        "`scipy.stats.f_oneway`; Tukey HSD post-hoc, `scipy.stats.tukey_hsd`).",
        "",
    ]

    for group in groups:
        g_runs = [r for r in runs if r["group"] == group]
        scenes = _ordered([r["experiment"] for r in g_runs])
        planners = _ordered([r["planner"] for r in g_runs], planner_order)
        by_planner = {p: [r for r in g_runs if r["planner"] == p] for p in planners}
        limit = max(r["timelimit"] for r in g_runs)
        png = out / f"success_{_slug(group)}.png"
        save_figure(_success_figure(group, planners, by_planner, limit, scenes), png)
        written.append(png)

        md += [
            f"## {group.capitalize()} scenes",
            "",
            f"Scenes: {', '.join(scenes)}; time limit {limit:g} s.",
            "",
            f"![Success rate vs plan time, {group} scenes]({png.name})",
            "",
        ]
        rows = []
        censored = {}
        for p in planners:
            rs = by_planner[p]
            solved = [r for r in rs if r["solved"]]
            censored[p] = [censored_time(r["time"], r["solved"], r["timelimit"]) for r in rs]
            rows.append(
                [
                    p,
                    len(rs),
                    _pct(len(solved), len(rs)),
                    _seconds(_median(censored_time(r["time"], True, r["timelimit"]) for r in solved)),
                    _seconds(statistics.fmean(censored[p])),
                    _seconds(_median(censored[p])),
                ]
            )
        md += [
            _table(
                [
                    "planner",
                    "runs",
                    "success",
                    "median time (solved)",
                    "mean time (censored)",
                    "median time (censored)",
                ],
                rows,
            ),
            "",
        ]
        cmp = compare_times(censored)
        if cmp.f is not None:
            md += [
                f"One-way ANOVA on censored plan time: F = {cmp.f:.3f}, p {_p_clause(cmp.p)} "
                f"({', '.join(f'{p} n={n}' for p, n in zip(cmp.planners, cmp.n))}).",
                "",
                "Tukey HSD post-hoc:",
                "",
                _table(
                    ["planner A", "planner B", "mean A - mean B", "p"],
                    [[a, b, _seconds(cmp.mean_differences[(a, b)]), format_p(pv)] for (a, b), pv in cmp.pairs.items()],
                ),
                "",
            ]
        if cmp.note:
            md += [f"Statistics: {cmp.note}.", ""]

    md += [
        "## Paths that end in an object-centric primitive",
        "",
        "Of the solved (verified) paths, how many end in a primitive (transit or push) rather than a random "
        "action, and the actions they consist of. The paper reports 89.2% (207/232) for KRex's hybrid planner and 80.3% (155/193) for HERB's.",
        "",
    ]
    headers = [
        "planner",
        "solved paths",
        "end in a primitive",
        "random actions",
        "primitive actions",
        "primitive share",
        "actions per path",
    ]
    md += ["All scenes:", "", _table(headers, _path_rows(planners_all, runs)), ""]
    if len(groups) > 1:
        for group in groups:
            g_runs = [r for r in runs if r["group"] == group]
            md += [
                f"{group.capitalize()} scenes:",
                "",
                _table(headers, _path_rows(_ordered([r["planner"] for r in g_runs], planner_order), g_runs)),
                "",
            ]

    md += ["## Per scene", ""]
    rows = []
    for experiment in sorted(set(r["experiment"] for r in runs)):
        e_runs = [r for r in runs if r["experiment"] == experiment]
        for p in _ordered([r["planner"] for r in e_runs], planner_order):
            rs = [r for r in e_runs if r["planner"] == p]
            solved = [r for r in rs if r["solved"]]
            st = Counter(r["status_name"] for r in rs)
            rows.append(
                [
                    experiment,
                    p,
                    len(rs),
                    _pct(len(solved), len(rs)),
                    _seconds(_median(censored_time(r["time"], True, r["timelimit"]) for r in solved)),
                    _seconds(_median(censored_time(r["time"], r["solved"], r["timelimit"]) for r in rs)),
                    st["CRASH"],
                    sum(1 for r in rs if r["killed"]),
                    st["ABORT"],
                ]
            )
    md += [
        _table(
            [
                "scene",
                "planner",
                "runs",
                "success",
                "median time (solved)",
                "median time (censored)",
                "crashed",
                "killed",
                "failed verification",
            ],
            rows,
        ),
        "",
    ]

    bad = [r for r in runs if r["status_name"] in ("CRASH", "ABORT") or r["killed"]]
    if bad:
        md += [
            "## Runs that crashed, were killed or failed verification",
            "",
            "Each can be repeated alone with the command shown.",
            "",
        ]
        rows = []
        for r in bad[:50]:
            command = reproduce_command(r["setup"].get("source", r["scene"]), r["planner"], r["seed"], r["timelimit"])
            note = (r["note"] or "").replace("|", "/").replace("\n", " ")
            rows.append([r["experiment"], r["planner"], r["trial"], r["status_name"], note[:200], f"`{command}`"])
        md += [_table(["scene", "planner", "trial", "status", "note", "repeat with"], rows), ""]
        if len(bad) > 50:
            md += [f"... and {len(bad) - 50} more.", ""]

    report = out / "report.md"
    atomic_write_text(report, "\n".join(md))
    written.append(report)
    return written


def _p_clause(p: float | None) -> str:
    """ "= 0.0123" or "< 0.0001" (so a sentence never reads "p = < 0.0001")."""
    text = format_p(p)
    return text if text.startswith("<") else f"= {text}"
