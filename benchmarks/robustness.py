"""Open-loop success of nominal and robust plans, and of closed-loop execution, over perturbed worlds.

For each scene and planner seed, each variant plans once (one roll-out thread) and its path is replayed
open-loop in `--worlds` worlds drawn from the scene's [uncertainty] with `--world-seed` (the worlds
`rearrange robustness PATH --trials N --seed S` draws). Variants:

- nominal: `rearrange plan` as it is;
- margins: clearance to obstacles and bounds, and the proportional back-off of truncated candidates;
- goal: margins and the goal margin;
- select: goal, then every solution scored on 16 worlds of its own, one that succeeds in 90% of them taken,
  else the search goes on for as many extensions again as the first solution took and the best is kept;
- rejects: select, but searching on for at most 4 times the extensions to the first solution, up to 4
  rejected solutions, chosen among by successive rejects with 64 world roll-outs;
- funnel: select with the funnel test: the goal-reaching edge replayed from its parent node in 8 perturbed
  worlds, ending in the goal in at least 6 of them;
- aim: select with 30% of the goal object's pushes aimed at a point of the inner goal;
- robust: `plan --robust` (`RobustOptions()`: aim and rejects together);
- all: robust with the funnel test too;
- surface: robust with a 2 cm clearance to the robot's own obstacles too (HERB's table);
- tracking: surface, and planned steps use at most half the robot's tracking tolerance;
- closed-NAME: the NAME variant's planner executed closed-loop with replanning (`rearrange execute
  --replan --no-stop-blocked`, at most `--max-replans` replans a world: 5 unless given, the setting of most
  closed-loop studies in EXPERIMENTS.md) in the first `--closed-worlds` of the same worlds
  (the plan from the scene's start is the same in every world, so it is made once; its time counts in
  every world's plan time);
- closed-NAME-watch: closed-NAME with each edge checked before it runs and watched as it runs (`execute
  --stop-margin`, the margin `--stop-margin`); it executes the same first plan as closed-NAME does in the
  same invocation, so the two are compared on one plan;
- closed-NAME-blocked, closed-NAME-watch-blocked: the same, with an edge on which the robot is blocked in the
  true world stopped and replanned from (as `execute --replan` does by default) instead of failing;
  `closed-NAME-blocked --max-replans 10` is `execute --replan`'s default;
- closed-...-cold: any of these with replans that start from an empty tree (`execute --cold-replans`; by
  default a replan's tree starts with the rest of the plan as far as it is predicted valid);
- NAME-route, closed-...-route: any of these with the goal samples along the goal object's way round the
  obstacles wherever there is one (`route_detour = 0`); without the suffix they follow it only where that
  way is a detour (the default; README, "How the planner works").

One JSON line per (scene, seed, variant) is appended to `--out`, which is resumed: rows already there are
skipped. `--summary` prints the tables of EXPERIMENTS.md from such a file.

    python benchmarks/robustness.py --scenes krex-easy-1,krex-easy-2 --seeds 0,1 \\
        --variants nominal,margins,goal,select,robust --worlds 100 --out robustness.jsonl
    python benchmarks/robustness.py --summary robustness.jsonl
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

from rearrange.ensemble import draw_worlds
from rearrange.execute import execute
from rearrange.loader import load_scene
from rearrange.pipeline import solve
from rearrange.planner import planner_options
from rearrange.robust import RobustOptions, solve_robust
from rearrange.robustness import evaluate, success_interval
from rearrange.world import physics_for

ISSUE = {"friction": 0.0, "actuation": 0.0}  # the issue's first measurement: start poses and masses only
# `plan --robust` before successive rejects and aimed pushes: 16-world selection, the search going on for as
# many extensions again as the first solution took
SELECT = RobustOptions(extra_search=1.0, solutions=0, goal_push=0.0)


def planner_for(variant: str):
    """The planning function of a variant: (scene, options, physics, start, warm_start) -> Solution."""
    if variant == "nominal":
        return lambda scene, options, physics, start, warm_start=(): solve(
            scene, options, physics, start=start, warm_start=warm_start
        )
    robust = {
        "margins": replace(SELECT, goal_margin=0.0, worlds=0),
        "goal": replace(SELECT, worlds=0),
        "select": SELECT,
        "rejects": replace(SELECT, solutions=4, budget=64, extra_search=4.0),
        "funnel": replace(SELECT, funnel=8, funnel_accept=0.75),
        "aim": replace(SELECT, goal_push=0.3),
        "robust": RobustOptions(),
        "surface": RobustOptions(surface_clearance=0.02),
        "tracking": RobustOptions(surface_clearance=0.02, tracking_share=0.5),
        "all": RobustOptions(funnel=8, funnel_accept=0.75),
    }[variant]
    return lambda scene, options, physics, start, warm_start=(): solve_robust(
        scene, options, physics, robust, start=start, warm_start=warm_start
    )


_FIRST_PLANS: dict[tuple, object] = {}  # (scene, seed, variant) -> the plan from the scene's start


def _first_plan_once(plan, key: tuple):
    """`plan`, but the plan from the scene's start (the same in every world) is made once per `key` and
    reused."""

    def cached(scene, options, physics, start, warm_start=()):
        if start is not None:
            return plan(scene, options, physics, start, warm_start)
        if key not in _FIRST_PLANS:
            _FIRST_PLANS[key] = plan(scene, options, physics, None)
        return _FIRST_PLANS[key]

    return cached


def run_one(scene_name: str, seed: int, variant: str, args) -> dict:
    """One row: plan with the variant, then its open-loop success (or closed-loop execution)."""
    scene = load_scene(scene_name)
    physics = replace(physics_for(scene, stop_time=args.stop_time), nthread=1)
    options = planner_options("hybrid", seed=seed, time_limit=args.time_limit, clock=args.clock)
    forced_route = variant.endswith("-route")
    if forced_route:
        options = replace(options, goal_route=1.0, route_detour=0.0)
        variant = variant.removesuffix("-route")
    row: dict = {
        "scene": scene_name,
        "seed": seed,
        "variant": variant + ("-route" if forced_route else ""),
        "world_seed": args.world_seed,
        "clock": args.clock,
        "stop_time": physics.stop_time,
    }
    if variant.startswith("closed-"):
        base, *flags = variant[len("closed-") :].split("-")
        unknown = set(flags) - {"watch", "blocked", "cold"}
        if unknown:
            raise SystemExit(f"--variants: {variant}: unknown {', '.join(sorted(unknown))}")
        stop_blocked, warm = "blocked" in flags, "cold" not in flags
        stop_margin = args.stop_margin if "watch" in flags else None
        row["stop_margin"] = stop_margin
        row["stop_blocked"] = stop_blocked
        row["warm_replans"] = warm
        row["first_world"] = args.first_world
        row["max_replans"] = args.max_replans
        plan = _first_plan_once(planner_for(base), (scene_name, seed, base, forced_route))
        draws = draw_worlds(scene, scene.uncertainty, args.closed_worlds, args.world_seed, args.first_world)
        outcomes = []
        for draw in draws:
            t0 = time.perf_counter()
            run = execute(
                scene,
                options,
                draw,
                replan=True,
                physics=physics,
                planner=plan,
                replan_time_limit=args.replan_limit,
                max_replans=args.max_replans,
                stop_margin=stop_margin,
                stop_blocked=stop_blocked,
                warm_replans=warm,
            )
            info = run.document["execution"]
            outcomes.append(
                {
                    "world": draw.index,
                    "reached": run.goal_reached,
                    "start_impossible": bool(info["world"]["start_problem"]),
                    "replans": len(run.replans),
                    "stops": len(run.stops),
                    "stop_causes": [stop.get("cause", "off track") for stop in run.stops],
                    "plan_time": info["plan_time"],
                    "seconds": time.perf_counter() - t0,
                    "failure": run.failure,
                }
            )
        valid = [o for o in outcomes if not o["start_impossible"]]
        row |= {
            "worlds": len(outcomes),
            "invalid_starts": len(outcomes) - len(valid),
            "successes": sum(o["reached"] for o in valid),
            "replans": sum(o["replans"] for o in valid),
            "plan_time": statistics.median(o["plan_time"] for o in outcomes),
            "outcomes": outcomes,
        }
        return row
    solution = planner_for(variant)(scene, options, physics, None)
    row |= {"solved": solution.solved, "plan_time": solution.stats.plan_time, "stats": solution.stats.to_json()}
    if not solution.solved:
        return row
    edges = [list(e.actions) for e in solution.result.edges]
    for label, uncertainty in (("", scene.uncertainty), ("issue_", replace(scene.uncertainty, **ISSUE))):
        report = evaluate(scene, edges, args.worlds, args.world_seed, uncertainty, physics, solution.robot)
        row |= {
            f"{label}worlds": report.trials,
            f"{label}invalid_starts": report.invalid_starts,
            f"{label}successes": report.successes,
            f"{label}eval_seconds": report.seconds,
            f"{label}failures": report.failure_counts()["by_what"],
        }
    return row


def summary(path: Path) -> None:
    """Tables per scene and variant: open-loop success (default and the issue's distribution), plan time."""
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    scenes = sorted({r["scene"] for r in rows})
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    print("| scene | variant | solved | success (default) | success (issue's) | median plan time |")
    print("|---|---|---|---|---|---|")
    totals: dict[str, list[int]] = {}
    for scene in scenes:
        for variant in variants:
            group = [r for r in rows if r["scene"] == scene and r["variant"] == variant]
            if not group:
                continue
            cells = []
            for label in ("", "issue_"):
                if variant.startswith("closed-") and label:
                    cells.append("")
                    continue
                succ = sum(r.get(f"{label}successes", 0) for r in group)
                valid = sum(r.get(f"{label}worlds", 0) - r.get(f"{label}invalid_starts", 0) for r in group)
                invalid = sum(r.get(f"{label}invalid_starts", 0) for r in group)
                total = totals.setdefault(f"{variant}{label}", [0, 0])
                total[0] += succ
                total[1] += valid
                low, high = success_interval(succ, valid)
                extra = f", {invalid} starts impossible" if invalid else ""
                cells.append(
                    f"{succ}/{valid} ({100 * succ / max(valid, 1):.0f}%, {100 * low:.0f}-{100 * high:.0f}){extra}"
                )
            solved = sum(r.get("solved", True) for r in group)
            median = statistics.median(r["plan_time"] for r in group)
            replans = sum(r.get("replans", 0) for r in group)
            note = f"; {replans} replans" if variant.startswith("closed-") else ""
            print(f"| {scene} | {variant} | {solved}/{len(group)} | {cells[0]} | {cells[1]} | {median:.2f} s{note} |")
    print()
    for key, (succ, valid) in totals.items():
        low, high = success_interval(succ, valid)
        variant = key.removesuffix("issue_")
        median = statistics.median(r["plan_time"] for r in rows if r["variant"] == variant)
        print(
            f"overall {key}: {succ}/{valid} = {100 * succ / max(valid, 1):.1f}% ({100 * low:.1f}-{100 * high:.1f}),"
            f" median plan time {median:.2f} s"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="krex-easy-1,krex-easy-2,krex-easy-3,herb-easy-1,herb-easy-2,herb-easy-3")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--variants", default="nominal,margins,goal,select,robust")
    parser.add_argument("--worlds", type=int, default=100)
    parser.add_argument("--closed-worlds", type=int, default=20)
    parser.add_argument("--first-world", type=int, default=0, help="closed-loop runs use worlds from this one on")
    parser.add_argument("--world-seed", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=60.0)
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall", help="what plan times measure")
    parser.add_argument("--replan-limit", type=float, default=20.0, help="s per replan in closed-loop runs")
    parser.add_argument("--max-replans", type=int, default=5, help="replans per world in closed-loop runs")
    parser.add_argument(
        "--stop-margin", type=float, default=0.03, help="closed-NAME-watch: the watch's margin (m; default 0.03)"
    )
    parser.add_argument(
        "--stop-time",
        type=float,
        help="s over which the robot comes to rest after its actions, in planning and the true world (default: "
        "the robot's)",
    )
    parser.add_argument("--out", type=Path)
    parser.add_argument("--summary", type=Path)
    args = parser.parse_args(argv)
    if args.summary:
        summary(args.summary)
        return 0
    if args.out is None:
        parser.error("--out is required unless --summary is given")
    done = set()
    if args.out.exists():
        for line in args.out.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done.add((r["scene"], r["seed"], r["variant"]))
    for scene in args.scenes.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            for variant in args.variants.split(","):
                if (scene, seed, variant) in done:
                    continue
                t0 = time.perf_counter()
                row = run_one(scene, seed, variant, args)
                row["seconds"] = time.perf_counter() - t0
                with args.out.open("a") as f:
                    f.write(json.dumps(row) + "\n")
                got = f"{row.get('successes', '-')}/{row.get('worlds', '-')}"
                print(f"{scene} seed {seed} {variant}: {got} in {row['seconds']:.1f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
