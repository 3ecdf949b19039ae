"""The adaptive action mix against fixed p_rand, side by side on the same scenes: one `rearrange bench` run.

    .venv/bin/python benchmarks/adaptive_mix.py --scenes 'krex-*,herb-*,pusher-*' --trials 3 \
        --time-limit 20 --db adaptive_mix.db

Runs `rearrange bench` with 1 worker and 1 roll-out thread, on the wall clock unless `--clock cpu`
(resumable: the same command continues an interrupted study), on the planners `adaptive`,
`object-centric` (p_rand 0), `hybrid:p_rand=0.25`, `hybrid` (0.5), `hybrid:p_rand=0.75` and
`robot-centric` (1), plus any `--extra` specs, trial by trial with the planners of a scene one after the
other. Then prints, per scene, each planner's solved count and median plan time (unsolved runs counted at
the time limit) over the trials every planner of the scene has run, the adaptive planner's median over the
best fixed setting's with a 95% bootstrap interval (trials resampled per planner), and whether it meets
the goals: that ratio at most 1.25, and no fewer solved than `hybrid`. As a yardstick for that bar it also
counts, for each fixed setting, the scenes where its median is at most 1.25x the best of the other four
fixed settings'. `--also` adds the runs of further databases to that table.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
from collections import defaultdict

import numpy as np
from scipy.stats import bootstrap

from rearrange.bench.report import open_database
from rearrange.cli import main as rearrange
from rearrange.options import CLOCKS

FIXED = ["object-centric", "hybrid:p_rand=0.25", "hybrid", "hybrid:p_rand=0.75", "robot-centric"]
P_RAND = {"object-centric": 0.0, "hybrid:p_rand=0.25": 0.25, "hybrid": 0.5, "hybrid:p_rand=0.75": 0.75}
P_RAND["robot-centric"] = 1.0
RATIO_GOAL = 1.25
RESAMPLES = 2000


def ratio_interval(adaptive: list[float], fixed: list[list[float]], seed: int = 0) -> tuple[float, float]:
    """95% percentile-bootstrap interval of adaptive's median plan time over the lowest fixed median, each
    planner's trials resampled on their own."""

    def ratio(a, *f, axis=-1):
        return np.median(a, axis=axis) / np.min([np.median(x, axis=axis) for x in f], axis=0)

    result = bootstrap(
        (adaptive, *fixed), ratio, n_resamples=RESAMPLES, method="percentile", rng=np.random.default_rng(seed)
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def yardstick(medians: dict[str, float]) -> dict[str, bool]:
    """Per fixed setting of a scene: whether its median is at most RATIO_GOAL times the best other one's."""
    fixed = {p: m for p, m in medians.items() if p in FIXED}
    if len(fixed) < 2:
        return {}
    return {p: m <= RATIO_GOAL * min(o for q, o in fixed.items() if q != p) for p, m in fixed.items()}


def summarise(dbs: list[str], planners: list[str], time_limit: float, label: str | None = None) -> list[str]:
    """The per-scene table (markdown lines) and the verdict against the goals, of the experiments labelled
    `label` if given, over the databases `dbs` one after the other."""
    runs = []
    for db in dbs:
        with open_database(db) as store:
            runs += [r for r in store.runs(label) if r["planner"] in planners and r["timelimit"] == time_limit]
    by_trial: dict[tuple[str, str], dict[int, tuple[bool, float]]] = defaultdict(dict)
    scenes: list[str] = []
    for r in runs:
        if r["experiment"] not in scenes:
            scenes.append(r["experiment"])
        t = r["time"] if r["solved"] else time_limit
        by_trial[(r["experiment"], r["planner"])][r["trial"]] = (bool(r["solved"]), min(float(t), time_limit))
    # side by side: per scene only the trials every planner there has run (a study cut short has run the
    # planners of its last trial only in part)
    cells: dict[tuple[str, str], list[tuple[bool, float]]] = defaultdict(list)
    for scene in scenes:
        present = [by_trial[(scene, p)] for p in planners if by_trial[(scene, p)]]
        common = set.intersection(*(set(t) for t in present)) if present else set()
        for p in planners:
            cells[(scene, p)] = [by_trial[(scene, p)][t] for t in sorted(common) if t in by_trial[(scene, p)]]
    head = ["scene", *(f"p_rand {P_RAND[p]:g}" if p in P_RAND else p for p in planners)]
    head += ["adaptive / best fixed", "95% interval"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    misses: list[str] = []
    compared = within = as_many = clearly_over = 0
    fixed_within: dict[str, int] = defaultdict(int)
    log_ratios: list[float] = []  # of adaptive's median over hybrid's, per scene
    for scene in scenes:
        row, medians, solved = [scene], {}, {}
        for p in planners:
            runs_here = cells[(scene, p)]
            if not runs_here:
                row.append("-")
                continue
            medians[p] = statistics.median(t for _, t in runs_here)
            solved[p] = sum(s for s, _ in runs_here)
            row.append(f"{solved[p]}/{len(runs_here)}, {medians[p]:.2f} s")
        fixed = [p for p in FIXED if p in medians]
        for p, ok in yardstick(medians).items():
            fixed_within[p] += ok
        if "adaptive" in medians and fixed:
            ratio = medians["adaptive"] / min(medians[p] for p in fixed)
            low, high = ratio_interval(
                [t for _, t in cells[(scene, "adaptive")]], [[t for _, t in cells[(scene, p)]] for p in fixed]
            )
            row += [f"{ratio:.2f}", f"{low:.2f}-{high:.2f}"]
            clearly_over += low > RATIO_GOAL
            compared += 1
            within += ratio <= RATIO_GOAL
            as_many += solved["adaptive"] >= solved.get("hybrid", 0)
            if "hybrid" in medians:
                log_ratios.append(math.log(medians["adaptive"] / medians["hybrid"]))
            if ratio > RATIO_GOAL:
                misses.append(f"{scene}: median {ratio:.2f}x the best fixed setting's")
            if solved["adaptive"] < solved.get("hybrid", 0):
                misses.append(f"{scene}: solved {solved['adaptive']} against hybrid's {solved['hybrid']}")
        else:
            row += ["-", "-"]
        lines.append("| " + " | ".join(row) + " |")
    lines.append("")
    if compared:
        lines.append(
            f"adaptive's median at most {RATIO_GOAL:g}x the best fixed setting's on {within} of {compared} scenes, "
            f"solved at least as many as hybrid on {as_many} of {compared}"
            + (
                f"; geometric mean of its median over hybrid's {math.exp(statistics.mean(log_ratios)):.2f}"
                if log_ratios
                else ""
            )
        )
        lines.append(
            f"the interval of that ratio lies wholly above {RATIO_GOAL:g} on {clearly_over} of {compared} scenes; "
            f"each fixed setting at most {RATIO_GOAL:g}x the best of the other four on: "
            + ", ".join(f"p_rand {P_RAND[p]:g} {fixed_within[p]}" for p in FIXED)
        )
    lines.append("goals met on every scene" if not misses else "goals missed: " + "; ".join(misses))
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", required=True, help="as for rearrange bench")
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--time-limit", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--db", required=True)
    parser.add_argument("--clock", choices=list(CLOCKS), default="wall", help="as for rearrange bench")
    parser.add_argument("--experiment", help="label of its experiments in the database (as for rearrange bench)")
    parser.add_argument("--extra", default="", help="further planner specs, comma-separated")
    parser.add_argument("--summary-only", action="store_true", help="only print the table of a stored study")
    parser.add_argument("--also", action="append", default=[], help="a further database for the table (repeatable)")
    args = parser.parse_args()
    planners = ["adaptive", *FIXED, *[p for p in args.extra.split(",") if p]]
    if not args.summary_only:
        code = rearrange(
            [
                "bench",
                "--scenes",
                args.scenes,
                "--planners",
                ",".join(planners),
                "--trials",
                str(args.trials),
                "--time-limit",
                f"{args.time_limit:g}",
                "--seed",
                str(args.seed),
                "--db",
                args.db,
                "--workers",
                "1",
                "--threads",
                "1",
                "--clock",
                args.clock,
                *(["--experiment", args.experiment] if args.experiment else []),
            ]
        )
        if code not in (0, 1):
            sys.exit(code)
    print("\n".join(summarise([args.db, *args.also], planners, args.time_limit, args.experiment)))


if __name__ == "__main__":
    main()
