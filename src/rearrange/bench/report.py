"""`rearrange report`: figures and a markdown report from a benchmark database (`.db`, or `.db.gz`).

Per scene group ("easy", "difficult" from the scene tags or name, else "all", or "other" beside either):

- the success rate as a function of plan time per planner (the paper's Figs. 7a, 9, 11, 12) as a PNG;
- survival statistics (`rearrange.bench.survival`): Kaplan–Meier success curves with 95% bands (runs
  that did not solve are censored at their time limit) as a PNG and a CSV, success at the limit with
  Wilson intervals, Kaplan–Meier median times with bootstrap intervals, and for every pair of planners
  the log-rank test and Fisher's exact test (both Holm-adjusted within the group) and an equivalence test
  (TOST) on success at the limit with a stated margin;
- the paper's own analysis beside it: one-way ANOVA with Tukey HSD on plan time, with unsolved runs
  counted at the limit (with that caveat).

Then the paper's hypotheses H1 and H2 judged on those tests (when the three planners are there), the
share of solved paths that end in an object-centric primitive, success against p_rand (the paper's
Fig. 14, when the database holds a p_rand study), and success rate and times per scene and planner.
The report is a function of the database alone, so committed reports regenerate exactly.
"""

from __future__ import annotations

import contextlib
import gzip
import shutil
import statistics
import tempfile
import zlib
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path

from rearrange.bench import survival
from rearrange.bench.atomic import atomic_write_text, save_figure
from rearrange.bench.report_studies import _baseline_section, _p_rand_section
from rearrange.bench.report_tables import (
    _PAIR_HEADERS,
    DEFAULT_MARGIN,
    _ci_pct,
    _kind,
    _median,
    _median_cell,
    _ordered,
    _p_clause,
    _Pair,
    _pair_rows,
    _pairs,
    _pct,
    _seconds,
    _slug,
    _table,
)
from rearrange.bench.spec import BenchError, reproduce_command
from rearrange.bench.stats import censored_time, compare_times, format_p, success_curve
from rearrange.bench.store import Store

__all__ = ["DEFAULT_MARGIN", "GROUP_ORDER", "open_database", "write_report"]


GROUP_ORDER = ("easy", "difficult", "other", "all")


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
                _ci_pct(*survival.wilson(ends, len(solved))) if solved else "n/a",
                n_random,
                n_primitive,
                f"{100 * n_primitive / total:.1f}%" if total else "n/a",
                f"{total / len(solved):.1f}" if solved else "n/a",
            ]
        )
    return rows


@contextlib.contextmanager
def open_database(db: str | Path) -> Iterator[Store]:
    """The database read-only; a gzip-compressed one (`*.gz`) is decompressed to a temporary file first,
    removed afterwards. Errors name `db`, not the temporary file."""
    db = Path(db)
    if db.suffix != ".gz":
        with Store.open(db, readonly=True) as store:
            yield store
        return
    if not db.is_file():
        raise BenchError(f"{db}: no such database" if not db.exists() else f"{db}: not a file")
    with tempfile.TemporaryDirectory(prefix="rearrange-report-") as tmp:
        plain = Path(tmp) / db.stem
        try:
            with gzip.open(db, "rb") as src, open(plain, "wb") as dst:
                shutil.copyfileobj(src, dst, 1 << 20)
        except (OSError, EOFError, zlib.error) as exc:
            raise BenchError(f"{db}: not a readable gzip file ({exc})") from None
        try:
            store = Store.open(plain, readonly=True)
        except BenchError as exc:
            raise BenchError(str(exc).replace(str(plain), str(db))) from None
        with store:
            yield store


def _km_figure(group: str, curves: dict[str, survival.KaplanMeier], sizes: dict[str, int], limit: float):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for planner, km in curves.items():
        xs = [0.0, *km.times, limit]
        line = ax.step(xs, [0.0, *(100 * km.success), 100 * km.success[-1]], where="post", linewidth=1.8)[0]
        lows = [0.0, *(100 * km.low), 100 * km.low[-1]]
        highs = [0.0, *(100 * km.high), 100 * km.high[-1]]
        ax.fill_between(xs, lows, highs, step="post", alpha=0.18, color=line.get_color(), linewidth=0)
        line.set_label(f"{planner} (n={sizes[planner]})")
    ax.set_xlim(0, limit)
    ax.set_ylim(0, 102)
    ax.set_xlabel("plan time (s)")
    ax.set_ylabel("success (%), Kaplan–Meier")
    ax.set_title(f"{group} scenes: Kaplan–Meier success with 95% bands (unsolved runs censored)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return fig


def _km_csv(curves: dict[str, survival.KaplanMeier]) -> str:
    lines = ["planner,time,success,low,high"]
    for planner, km in curves.items():
        for t, s, lo, hi in zip(km.times, km.success, km.low, km.high):
            lines.append(f"{planner},{t:.6g},{s:.6f},{lo:.6f},{hi:.6f}")
    return "\n".join(lines) + "\n"


def _survival_section(group: str, planners, by_planner, limit: float, margin: float, out: Path, written: list):
    """Markdown lines of a group's survival analysis; writes km_GROUP.png and km_GROUP.csv."""
    data = {p: survival.survival_data(by_planner[p]) for p in planners}
    curves = {p: survival.kaplan_meier(*data[p]) for p in planners}
    png, csv = out / f"km_{_slug(group)}.png", out / f"km_{_slug(group)}.csv"
    save_figure(_km_figure(group, curves, {p: len(by_planner[p]) for p in planners}, limit), png)
    atomic_write_text(csv, _km_csv(curves))
    written += [png, csv]
    md = [
        "### Survival analysis",
        "",
        f"![Kaplan–Meier success vs plan time, {group} scenes]({png.name})",
        "",
        f"Time to the first verified solution; runs that did not solve are censored at their time limit. "
        f"The curves (data in [{csv.name}]({csv.name})) are Kaplan–Meier estimates of success by time t with "
        "pointwise 95% bands (Greenwood variance, log-log transform).",
        "",
    ]
    rows = []
    for p in planners:
        t, e = data[p]
        k, n = int(e.sum()), len(e)
        rows.append([p, n, _pct(k, n), _ci_pct(*survival.wilson(k, n)), _median_cell(t, e, limit)])
    md += [
        _table(
            ["planner", "runs", f"success at {limit:g} s", "95% CI (Wilson)", "median time [95% bootstrap CI]"],
            rows,
        ),
        "",
        "Median time: the Kaplan–Meier median (the time by which half the runs solved); its interval is a "
        "percentile bootstrap over runs (9999 resamples, seed 0).",
        "",
    ]
    checkpoints = [limit / 4, limit / 2, 3 * limit / 4, limit]
    rows = []
    for p in planners:
        cells = []
        for when in checkpoints:
            s, lo, hi = curves[p].at(when)
            cells.append(f"{100 * s:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]")
        rows.append([p, *cells])
    md += [
        "Kaplan–Meier success by time t [95% band]:",
        "",
        _table(["planner", *(f"t = {t:g} s" for t in checkpoints)], rows),
        "",
    ]
    pairs = _pairs(planners, data, margin)
    if pairs:
        md += [
            "Pairwise tests. Log-rank: do the success-vs-time curves differ (chi-square, 1 df; "
            "`scipy.stats.logrank`). Fisher: does success at the limit differ (`scipy.stats.fisher_exact`). "
            f"Both Holm-adjusted over the {len(pairs)} pair{'s' if len(pairs) > 1 else ''} of this group. "
            f"Equivalence (TOST): is |success A - success B| < {100 * margin:g} percentage points, by two "
            "one-sided z-tests at 5% on Agresti–Caffo adjusted proportions; equivalent when TOST p < 0.05, "
            "that is when the 90% interval lies within the margin. A non-significant difference is not "
            "evidence of equivalence; only the TOST column is.",
            "",
            _table(_PAIR_HEADERS, _pair_rows(pairs, margin)),
            "",
        ]
    return md, pairs


def _faster(by: dict[frozenset, _Pair], x: str, y: str) -> tuple[bool, str]:
    """Whether planner x solves sooner than y (Holm-adjusted log-rank), and the sentence saying so."""
    p = by[frozenset((x, y))]
    wins = p.sooner() == x
    lr = "n/a" if p.logrank is None else f"chi² = {p.logrank.chi2:.2f}, Holm p {_p_clause(p.logrank_holm)}"
    k = {p.a: f"{p.k_a}/{p.n_a}", p.b: f"{p.k_b}/{p.n_b}"}
    verdict = "yes" if wins else "not shown"
    return wins, f"{x} solves sooner than {y}: {verdict} (log-rank {lr}; solved {k[x]} vs {k[y]})"


def _hypotheses(group_pairs: dict[str, list[_Pair]], margin: float) -> list[str]:
    """Markdown judging the paper's H1 (easy) and H2 (difficult) on the log-rank and TOST results, when
    the group has exactly one planner of each of the paper's three kinds."""
    md: list[str] = []
    for group, hypothesis in (("easy", "H1"), ("difficult", "H2")):
        pairs = group_pairs.get(group)
        if not pairs:
            continue
        names = {n for p in pairs for n in (p.a, p.b)}
        kinds = Counter(_kind(n) for n in names)
        if any(kinds[k] != 1 for k in ("hybrid", "object-centric", "robot-centric")):
            continue
        who = {_kind(n): n for n in names if kinds[_kind(n)] == 1}
        hy, oc, rc = who["hybrid"], who["object-centric"], who["robot-centric"]
        by = {frozenset((p.a, p.b)): p for p in pairs}

        lines = []
        if hypothesis == "H1":
            p = by[frozenset((hy, oc))]
            sign = 1 if p.a == hy else -1
            low, high = sorted((sign * p.tost.low, sign * p.tost.high))
            equivalent = p.equivalent()
            lines.append(
                f"{hy} as good as {oc} on success at the limit (within ±{100 * margin:g} pp): "
                f"{'yes' if equivalent else 'not shown'} (TOST p {_p_clause(p.tost.p)}; 90% CI of the "
                f"difference [{100 * low:+.1f}, {100 * high:+.1f}] pp)"
            )
            results = [equivalent]
            slower = p.sooner() == oc
            lr = "n/a" if p.logrank is None else f"chi² = {p.logrank.chi2:.2f}, Holm p {_p_clause(p.logrank_holm)}"
            lines.append(
                f"{oc} solves sooner than {hy}: {'yes, against H1' if slower else 'not shown'} (log-rank {lr}"
                + ("; no difference shown either way, which is no proof of equal speed)" if p.sooner() is None else ")")
            )
            results[0] = equivalent and not slower  # "performs like": equal success, and not measurably slower
            for x in (hy, oc):
                ok, text = _faster(by, x, rc)
                results.append(ok)
                lines.append(text)
            claim = f"{hy} performs like {oc}, and both outperform {rc}"
        else:
            results = []
            for y in (oc, rc):
                ok, text = _faster(by, hy, y)
                results.append(ok)
                lines.append(text)
            claim = f"{hy} solves more, and sooner, than {oc} and {rc}"
        verdict = "supported" if all(results) else "partly supported" if any(results) else "not supported"
        md += [f"**{hypothesis}** ({group} scenes: {claim}): **{verdict}**.", ""] + [f"- {t}" for t in lines] + [""]
    if md:
        md = [
            "## The paper's hypotheses",
            "",
            "Judged on the survival tests above at the 5% level: 'solves sooner' needs a Holm-adjusted "
            "log-rank p below 0.05 in that direction; 'as good as' needs the equivalence test (TOST) to "
            f"reject a difference of {100 * margin:g} percentage points or more in success at the limit.",
            "",
            *md,
        ]
    return md


def write_report(
    db: str | Path | Sequence[str | Path],
    out_dir: str | Path,
    label: str | None = None,
    margin: float = DEFAULT_MARGIN,
) -> list[Path]:
    """Write `report.md`, and per scene group `success_GROUP.png`, `km_GROUP.png` and `km_GROUP.csv` (and
    `p_rand.png` for a p_rand study) into `out_dir` (created if needed); returns the files written.
    `db` is one database or several, read as one (so the planners of two studies are compared with each
    other: keep their planner names apart); each may be gzip-compressed (`.gz`). `label` keeps only the
    experiments of that `--experiment` label; `margin` is the equivalence margin on success at the limit (a
    fraction: 0.10 is 10 percentage points)."""
    if not 0.0 < margin < 1.0:
        raise BenchError(f"--margin: must be between 0 and 100 percentage points, got {100 * margin:g}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise BenchError(f"--out {out}: exists and is not a folder")
    dbs = [db] if isinstance(db, (str, Path)) else list(db)
    if not dbs:
        raise BenchError("no database given")
    runs: list[dict] = []
    planner_order: list[str] = []
    source: dict[tuple, str | Path] = {}  # (scene, planner, trial) -> the database that holds that run
    for one in dbs:
        with open_database(one) as store:
            found = store.runs(label)
            order = store.planner_order()
        if not found:
            raise BenchError(f"{one}: no runs" + (f" with --experiment {label!r}" if label else ""))
        keys = {(r["scene"], r["planner"], r["trial"]) for r in found}
        for key in sorted(keys & source.keys()):  # the same run (same seed) would count twice
            scene, planner, trial = key
            raise BenchError(
                f"{one}: the run of {planner} on {scene}, trial {trial}, is in {source[key]} too; a run is "
                "reported once, so give the planners of different studies different names"
            )
        source.update(dict.fromkeys(keys, one))
        runs += found
        planner_order += [p for p in order if p not in planner_order]
    out.mkdir(parents=True, exist_ok=True)
    groups = _ordered([r["group"] for r in runs], GROUP_ORDER)
    if len(groups) > 1 and "all" in groups:  # beside tagged groups, the untagged scenes are not all of them
        runs = [r | {"group": "other"} if r["group"] == "all" else r for r in runs]
        groups = _ordered([r["group"] for r in runs], GROUP_ORDER)
    written: list[Path] = []
    md = _introduction(" + ".join(Path(one).name for one in dbs), runs, planner_order, label, margin)
    group_pairs: dict[str, list[_Pair]] = {}
    for group in groups:
        g_runs = [r for r in runs if r["group"] == group]
        section, group_pairs[group] = _group_section(group, g_runs, planner_order, margin, out, written)
        md += section
    md += _hypotheses(group_pairs, margin)
    md += _primitive_section(runs, groups, planner_order)
    md += _p_rand_section(runs, out, written)
    md += _baseline_section(runs, planner_order)
    md += _per_scene_section(runs, planner_order)
    md += _failures_section(runs)
    report = out / "report.md"
    atomic_write_text(report, "\n".join(md))
    written.append(report)
    return written


def _introduction(name: str, runs: list[dict], planner_order, label: str | None, margin: float) -> list[str]:
    """The report's title and how to read it: what counts as solved, the two analyses, the clock."""
    planners = _ordered([r["planner"] for r in runs], planner_order)
    return [
        f"# Benchmark report: {name}",
        "",
        f"{len(runs)} runs of {len(planners)} planners on {len({r['experiment'] for r in runs})} experiments"
        + (f" (label {label!r})" if label else "")
        + ".",
        "",
        "Plan time is the planner's time to its first solution; a run counts as solved only if the path was "
        "verified by replay in a fresh world. Two analyses are shown. **Survival analysis** (the primary one): "
        "a run that did not solve (no path within the time limit, crashed, killed after the limit plus grace, "
        "or failed verification) is censored at its time limit, so it says only 'not solved by then'; curves "
        "are Kaplan–Meier estimates, planners are compared by log-rank tests on time to solution and Fisher's "
        "exact test on success at the limit (Holm-adjusted), and 'as good as' is claimed only from an "
        f"equivalence test (TOST, margin ±{100 * margin:g} percentage points on success at the limit). "
        "**The paper's analysis** beside it: one-way ANOVA and Tukey HSD on plan time with unsolved runs "
        "counted at the time limit (`scipy.stats.f_oneway`, `scipy.stats.tukey_hsd`). That treatment violates "
        "both tests' assumptions when many runs hit the limit (a cell of runs all at the limit has no "
        "variance, and the limit is not a plan time), so read its p-values as a comparison with the paper's.",
        "",
        _clock_sentence({r["setup"].get("clock", "wall") for r in runs}),
        "",
    ]


def _group_section(
    group: str, g_runs: list[dict], planner_order, margin: float, out: Path, written: list
) -> tuple[list[str], list[_Pair]]:
    """One scene group: its success figure and table, the survival analysis, and the paper's ANOVA and
    Tukey HSD; with the group's pairwise comparisons, for the hypotheses."""
    scenes = _ordered([r["experiment"] for r in g_runs])
    planners = _ordered([r["planner"] for r in g_runs], planner_order)
    by_planner = {p: [r for r in g_runs if r["planner"] == p] for p in planners}
    limit = max(r["timelimit"] for r in g_runs)
    png = out / f"success_{_slug(group)}.png"
    save_figure(_success_figure(group, planners, by_planner, limit, scenes), png)
    written.append(png)
    md = [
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
            ["planner", "runs", "success", "median time (solved)", "mean time (censored)", "median time (censored)"],
            rows,
        ),
        "",
        "Mean and median 'censored' count each unsolved run at the time limit (the paper's convention).",
        "",
    ]
    section, pairs = _survival_section(group, planners, by_planner, limit, margin, out, written)
    return md + section + _anova_section(censored), pairs


def _anova_section(censored: dict[str, list[float]]) -> list[str]:
    """The paper's analysis of one group: one-way ANOVA and Tukey HSD on the censored plan times."""
    md = ["### The paper's analysis: ANOVA and Tukey HSD", ""]
    cmp = compare_times(censored)
    if cmp.f is not None:
        md += [
            "Unsolved runs counted at the time limit (see the caveat at the top).",
            "",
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
    return md


def _primitive_section(runs: list[dict], groups: list[str], planner_order) -> list[str]:
    """How many solved paths end in a primitive, over all scenes and per group."""
    md = [
        "## Paths that end in an object-centric primitive",
        "",
        "Of the solved (verified) paths, how many end in a primitive (transit or push) rather than a random "
        "action (with a 95% Wilson interval), and the actions they consist of. The paper reports 89.2% "
        "(207/232) for KRex's hybrid planner and 80.3% (155/193) for HERB's.",
        "",
    ]
    headers = [
        "planner",
        "solved paths",
        "end in a primitive",
        "95% CI",
        "random actions",
        "primitive actions",
        "primitive share",
        "actions per path",
    ]
    planners = _ordered([r["planner"] for r in runs], planner_order)
    md += ["All scenes:", "", _table(headers, _path_rows(planners, runs)), ""]
    if len(groups) > 1:
        for group in groups:
            g_runs = [r for r in runs if r["group"] == group]
            md += [
                f"{group.capitalize()} scenes:",
                "",
                _table(headers, _path_rows(_ordered([r["planner"] for r in g_runs], planner_order), g_runs)),
                "",
            ]
    return md


def _per_scene_section(runs: list[dict], planner_order) -> list[str]:
    """Every scene's numbers per planner, with its crashed, killed and unverified runs."""
    rows = []
    for experiment in sorted(set(r["experiment"] for r in runs)):
        e_runs = [r for r in runs if r["experiment"] == experiment]
        for p in _ordered([r["planner"] for r in e_runs], planner_order):
            rs = [r for r in e_runs if r["planner"] == p]
            solved = [r for r in rs if r["solved"]]
            st = Counter(r["status_name"] for r in rs)
            times = [censored_time(r["time"], r["solved"], r["timelimit"]) for r in rs]
            rows.append(
                [
                    experiment,
                    p,
                    len(rs),
                    _pct(len(solved), len(rs)),
                    _ci_pct(*survival.wilson(len(solved), len(rs))),
                    _seconds(_median(censored_time(r["time"], True, r["timelimit"]) for r in solved)),
                    _seconds(statistics.fmean(times)),
                    _seconds(_median(times)),
                    st["CRASH"],
                    sum(1 for r in rs if r["killed"]),
                    st["ABORT"],
                ]
            )
    headers = [
        "scene",
        "planner",
        "runs",
        "success",
        "95% CI",
        "median time (solved)",
        "mean time (censored)",
        "median time (censored)",
        "crashed",
        "killed",
        "failed verification",
    ]
    return ["## Per scene", "", _table(headers, rows), ""]


def _failures_section(runs: list[dict]) -> list[str]:
    """The runs that crashed, were killed or failed verification, each with the command that repeats it."""
    bad = [r for r in runs if r["status_name"] in ("CRASH", "ABORT") or r["killed"]]
    if not bad:
        return []
    md = [
        "## Runs that crashed, were killed or failed verification",
        "",
        "Each can be repeated alone with the command shown.",
        "",
    ]
    rows = []
    for r in bad[:50]:
        command = reproduce_command(
            r["setup"].get("source", r["scene"]),
            r["planner"],
            r["seed"],
            r["timelimit"],
            r["setup"].get("clock", "wall"),
        )
        note = (r["note"] or "").replace("|", "/").replace("\n", " ")
        rows.append([r["experiment"], r["planner"], r["trial"], r["status_name"], note[:200], f"`{command}`"])
    md += [_table(["scene", "planner", "trial", "status", "note", "repeat with"], rows), ""]
    if len(bad) > 50:
        md += [f"... and {len(bad) - 50} more.", ""]
    return md


def _clock_sentence(clocks: set[str]) -> str:
    """What the report's times measure, from the experiments' clocks (`rearrange bench --clock`)."""
    if clocks == {"cpu"}:
        return (
            "Times are CPU seconds of each run's planning process (`--clock cpu`): the time limit stopped a run "
            "after that much CPU time, so other work on the machine did not shorten its budget."
        )
    if clocks == {"wall"}:
        return "Times are wall-clock seconds (`--clock wall`): a loaded machine makes them longer."
    return (
        "The experiments differ in their clock: some times are wall-clock seconds and some CPU seconds "
        "(`--clock`); compare planners only within one clock."
    )
