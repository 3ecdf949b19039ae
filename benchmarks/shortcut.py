"""Path quality before and after shortcutting: plan every scene with several seeds (no shortcut), then
shortcut each solved path with the local and with the random schedule, and record execution duration,
number of actions and robot path length before and after, the shortcut time, the best cost over time and
whether the shortened path passes the fresh-world replay.

    python benchmarks/shortcut.py run --scenes 'krex-*,herb-*,pusher-*' --seeds 10 --time-limit 60 \\
        --budget 10 --random-budget 5 --out shortcut.jsonl      # one JSON line per run; resumes
    python benchmarks/shortcut.py summary shortcut.jsonl        # the tables of BENCHMARKS.md
    python benchmarks/shortcut.py picture krex-maze-1 --seed 0 --out before-after.png

Every run uses one roll-out thread. The local schedule's history (its best cost over time) gives what a
smaller budget would have reached, so one run with the largest budget gives the whole anytime curve.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from rearrange.bench.spec import resolve_scenes
from rearrange.path import edges_from_document, path_document, replay
from rearrange.pipeline import solve
from rearrange.planner import Edge, planner_options
from rearrange.robots import make_robot, start_configuration
from rearrange.shortcut import ShortcutOptions, path_cost, shortcut
from rearrange.world import physics_for

ANYTIME = (0.5, 1.0, 2.0, 5.0, 10.0)  # s: budgets read off the local schedule's history


def _describe(robot, result, n_actions: int) -> dict:
    return {
        "duration": path_cost(robot, result, "duration"),
        "length": path_cost(robot, result, "length"),
        "actions": n_actions,
    }


def _replays(scene, robot, physics, doc: dict, result) -> bool:
    """Whether the document's path, read back as a user's file would be, replays in a fresh World to the
    goal through the very states the shortcutter reported, and gives the same document (actions, end states,
    trajectory), bit for bit."""
    doc = json.loads(json.dumps(doc))
    edges = edges_from_document(doc, scene, "doc", robot)
    fresh = replay(scene, start_configuration(scene, robot), edges, physics, make_robot(scene, physics.timestep))
    if not fresh.reached_goal or not np.array_equal(fresh.configs, result.configs):
        return False
    again = path_document(
        scene, {}, {}, True, [Edge(tuple(e), c) for e, c in zip(edges, fresh.edge_ends)], fresh, robot
    )
    again = json.loads(json.dumps(again))
    return again["actions"] == doc["actions"] and again["trajectory"] == doc["trajectory"]


def run(args) -> int:
    out = Path(args.out)
    done = set()
    if out.exists():
        for line in out.read_text().splitlines():
            row = json.loads(line)
            done.add((row["scene"], row["seed"]))
    scenes = resolve_scenes(args.scenes.split(","))
    for scene in scenes:
        physics = replace(physics_for(scene), nthread=1)
        for seed in range(args.seeds):
            if (scene.name, seed) in done:
                continue
            t0 = time.perf_counter()
            options = planner_options("hybrid", seed=seed, time_limit=args.time_limit)
            solution = solve(scene, options, physics)
            row = {"scene": scene.name, "tags": list(scene.tags), "seed": seed, "solved": solution.solved}
            row["plan_time"] = solution.stats.plan_time
            if solution.solved:
                robot = solution.robot
                start = start_configuration(scene, robot)
                edges = [list(e.actions) for e in solution.result.edges]
                row["before"] = _describe(robot, solution.replay, sum(len(e) for e in edges))
                for schedule, budget in (("local", args.budget), ("random", args.random_budget)):
                    sc = shortcut(
                        scene,
                        robot,
                        start,
                        edges,
                        ShortcutOptions(budget, "duration", schedule, seed),
                        physics,
                        verified=solution.replay,
                    )
                    doc = path_document(scene, {}, {}, True, sc.edges, sc.replay, robot)
                    row[schedule] = _describe(robot, sc.replay, len(doc["actions"])) | {
                        "time": sc.time,
                        "tried": sc.tried,
                        "kept": sc.kept,
                        "converged": sc.converged,
                        "history": sc.history,
                        "replays": _replays(scene, robot, physics, doc, sc.replay),
                    }
            with out.open("a") as f:
                f.write(json.dumps(row) + "\n")
            summary = "not solved"
            if solution.solved:
                b, a = row["before"], row["local"]
                summary = f"{b['duration']:.1f} -> {a['duration']:.1f} s (random {row['random']['duration']:.1f} s)"
            print(
                f"{scene.name} seed {seed}: {summary} [{time.perf_counter() - t0:.1f} s]", file=sys.stderr, flush=True
            )
    return 0


def _cost_at(history: list, t: float) -> float:
    """The best cost reached by `t` seconds of shortcutting."""
    return min(c for s, c in history if s <= t)


def _pct(before: float, after: float) -> float:
    return 100.0 * (1.0 - after / before) if before > 0 else 0.0


def summary(args) -> int:
    rows = [json.loads(line) for line in Path(args.results).read_text().splitlines()]
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    print(
        "| scene | solved | duration before → after (s) | shorter | actions | robot path (m) | improved "
        "| shortcut time (s) | random: duration after (s) | replay passes |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    med = statistics.median
    for name in scenes:
        rs = [r for r in rows if r["scene"] == name]
        ok = [r for r in rs if r["solved"]]
        if not ok:
            print(f"| {name} | 0/{len(rs)} | | | | | | | | |")
            continue
        b = [r["before"] for r in ok]
        a = [r["local"] for r in ok]
        rnd = [r["random"] for r in ok]
        improved = sum(x["duration"] < y["duration"] - 1e-9 for x, y in zip(a, b))
        passes = sum(x["replays"] for x in a + rnd)
        print(
            f"| {name} | {len(ok)}/{len(rs)} "
            f"| {med(x['duration'] for x in b):.1f} → {med(x['duration'] for x in a):.1f} "
            f"| {med(_pct(y['duration'], x['duration']) for x, y in zip(a, b)):.0f}% "
            f"| {med(x['actions'] for x in b):g} → {med(x['actions'] for x in a):g} "
            f"| {med(x['length'] for x in b):.1f} → {med(x['length'] for x in a):.1f} "
            f"| {improved}/{len(ok)} | {med(x['time'] for x in a):.1f} (max {max(x['time'] for x in a):.1f}) "
            f"| {med(x['duration'] for x in rnd):.1f} ({med(_pct(y['duration'], x['duration']) for x, y in zip(rnd, b)):.0f}%) "
            f"| {passes}/{2 * len(ok)} |"
        )
    ok = [r for r in rows if r["solved"]]
    longer = sum(r[s]["duration"] > r["before"]["duration"] + 1e-9 for r in ok for s in ("local", "random"))
    passes = sum(r[s]["replays"] for r in ok for s in ("local", "random"))
    print(
        f"\nruns: {len(rows)}, solved {len(ok)}; shortened paths longer than before: {longer}; "
        f"replay passes: {passes}/{2 * len(ok)}"
    )
    print("\nLocal schedule, median share shorter (duration) by shortcut time, from its best cost over time:\n")
    print("| scenes | " + " | ".join(f"{t:g} s" for t in ANYTIME) + " | converged |")
    print("| --- | " + " | ".join("---" for _ in ANYTIME) + " | --- |")
    groups = {"all": ok}
    for tag in ("easy", "difficult", "maze"):
        groups[tag] = [r for r in ok if tag in r["tags"]]
    for label, rs in groups.items():
        if not rs:
            continue
        cells = [
            f"{med(_pct(r['before']['duration'], _cost_at(r['local']['history'], t)) for r in rs):.0f}%"
            for t in ANYTIME
        ]
        conv = sum(r["local"]["converged"] for r in rs)
        print(f"| {label} ({len(rs)} runs) | " + " | ".join(cells) + f" | {conv}/{len(rs)} |")
    print("\nLocal against random at their budgets, median share shorter (duration):\n")
    for label, rs in groups.items():
        if rs:
            loc = med(_pct(r["before"]["duration"], r["local"]["duration"]) for r in rs)
            loc5 = med(_pct(r["before"]["duration"], _cost_at(r["local"]["history"], 5.0)) for r in rs)
            rnd = med(_pct(r["before"]["duration"], r["random"]["duration"]) for r in rs)
            wins = sum(_cost_at(r["local"]["history"], 5.0) < r["random"]["duration"] - 1e-9 for r in rs)
            ties = sum(abs(_cost_at(r["local"]["history"], 5.0) - r["random"]["duration"]) <= 1e-9 for r in rs)
            print(
                f"- {label}: local {loc:.0f}% (within 5 s: {loc5:.0f}%), random {rnd:.0f}%; local within 5 s "
                f"beats random in {wins} runs, ties in {ties}, of {len(rs)}"
            )
    return 0


def picture(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rearrange.loader import load_scene
    from rearrange.viz import draw_path

    scene = load_scene(args.scene)
    physics = replace(physics_for(scene), nthread=1)
    solution = solve(scene, planner_options("hybrid", seed=args.seed, time_limit=args.time_limit), physics)
    if not solution.solved:
        print(f"{scene.name} seed {args.seed}: not solved", file=sys.stderr)
        return 1
    robot = solution.robot
    edges = [list(e.actions) for e in solution.result.edges]
    sc = shortcut(
        scene, robot, start_configuration(scene, robot), edges, ShortcutOptions(args.budget, seed=args.seed), physics
    )
    after = path_document(scene, {}, {}, True, sc.edges, sc.replay, robot)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), layout="constrained")
    draw_path(scene, solution.document, axes[0], robot)
    draw_path(scene, after, axes[1], robot)
    n_before = len(solution.document["actions"])
    axes[0].set_title(
        f"{scene.name}, seed {args.seed}: planned, {sc.cost_before:.1f} s, {n_before} actions", fontsize=9
    )
    axes[1].set_title(f"shortcut ({sc.time:.1f} s): {sc.cost_after:.1f} s, {len(after['actions'])} actions", fontsize=9)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}: {sc.cost_before:.1f} s -> {sc.cost_after:.1f} s")
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run")
    p.add_argument("--scenes", default="krex-*,herb-*,pusher-*")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--time-limit", type=float, default=60.0)
    p.add_argument("--budget", type=float, default=10.0, help="local schedule's budget (s)")
    p.add_argument("--random-budget", type=float, default=5.0, help="random schedule's budget (s)")
    p.add_argument("--out", required=True)
    p = sub.add_parser("summary")
    p.add_argument("results")
    p = sub.add_parser("picture")
    p.add_argument("scene")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--time-limit", type=float, default=60.0)
    p.add_argument("--budget", type=float, default=10.0)
    p.add_argument("--out", required=True)
    args = parser.parse_args()
    return {"run": run, "summary": summary, "picture": picture}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
