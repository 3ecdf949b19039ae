"""The same runs (scene, planner, trial and run seed) in two benchmark databases, side by side: how a change of
code changed them.

    .venv/bin/python benchmarks/paired_runs.py --after docs/experiments/route-default/route-default.db.gz \
        --before docs/experiments/krex-hard/krex-hard.db.gz --scenes krex-hard-pocket \
        --before docs/experiments/goal-route/goal-route.db.gz --scenes krex-maze-1,krex-maze-2

A run seed depends only on the base seed, the scene, the planner spec and the trial, so a study's command run
again on later code repeats each run's draws with that code. Prints, per scene, the runs found in both
databases, how many each solved, the median plan time of each (an unsolved run counted at its time limit),
their ratio, in how many pairs the later run was sooner, and the two-sided Wilcoxon signed-rank p over the
pairs, Holm-adjusted over all the scenes. Each `--before` database goes with the `--scenes` given after it.
"""

from __future__ import annotations

import argparse
import statistics

from scipy.stats import wilcoxon

from rearrange.bench.report import open_database
from rearrange.bench.survival import holm

Run = tuple[bool, float, int]


def times_of(db: str, scenes: list[str], planner: str) -> dict[tuple[str, int, int], Run]:
    """(scene, trial, seed) -> (solved, plan time with an unsolved run at its limit, extensions) of `planner`'s
    runs."""
    with open_database(db) as store:
        runs = store.runs()
    out = {}
    for r in runs:
        if r["planner"] == planner and r["scene"] in scenes:
            solved = bool(r["solved"])
            time = float(r["time"]) if solved else float(r["timelimit"])
            out[(r["scene"], r["trial"], r["seed"])] = (solved, time, int(r["iterations"] or 0))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--after", required=True, help="database (.db or .db.gz) of the runs on later code")
    parser.add_argument("--before", action="append", required=True, help="a database of the earlier runs")
    parser.add_argument("--scenes", action="append", required=True, help="its scenes, comma-separated")
    parser.add_argument("--planner", default="hybrid", help="planner spec, as in the databases")
    args = parser.parse_args()
    if len(args.before) != len(args.scenes):
        parser.error("give each --before database its --scenes")
    scenes: list[str] = []
    before: dict[tuple[str, int, int], Run] = {}
    for db, names in zip(args.before, args.scenes):
        these = [s for s in names.split(",") if s]
        scenes += these
        before.update(times_of(db, these, args.planner))
    after = times_of(args.after, scenes, args.planner)
    rows, pvalues = [], []
    for scene in scenes:
        keys = sorted(k for k in before.keys() & after.keys() if k[0] == scene)
        if not keys:
            rows.append(f"| {scene} | 0 | | | | | | | | |")
            pvalues.append(None)
            continue
        old = [before[k][1] for k in keys]
        new = [after[k][1] for k in keys]
        sooner = sum(n < o for n, o in zip(new, old))
        p = float(wilcoxon(new, old).pvalue) if any(n != o for n, o in zip(new, old)) else 1.0
        pvalues.append(p)
        m_old, m_new = statistics.median(old), statistics.median(new)
        ext_old = statistics.median(before[k][2] for k in keys)
        ext_new = statistics.median(after[k][2] for k in keys)
        rows.append(
            f"| {scene} | {len(keys)} | {sum(before[k][0] for k in keys)} → {sum(after[k][0] for k in keys)} | "
            f"{m_old:.2f} s | {m_new:.2f} s | {m_new / m_old:.2f} | {ext_old:g} → {ext_new:g} | "
            f"{sooner}/{len(keys)} | {p:.3f} |"
        )
    adjusted = holm(pvalues)
    head = "| scene | pairs | solved before → after | median before | after | ratio | extensions | after sooner |"
    print(head + " Wilcoxon p | Holm p |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for row, q in zip(rows, adjusted):
        print(row + (f" {q:.3f} |" if q is not None else " |"))


if __name__ == "__main__":
    main()
