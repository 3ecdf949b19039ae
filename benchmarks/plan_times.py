"""Plan times of the same runs under two commits, paired run by run.

    .venv/bin/python benchmarks/plan_times.py run krex-difficult-3 --seeds 0-5 --threads 2 --label new >> times.jsonl
    .venv/bin/python benchmarks/plan_times.py compare times.jsonl old new

`run` plans a scene with the default hybrid planner for each seed (60 s limit) in one process and prints one
JSON line per run: the label, the scene, the seed, plan time, extensions, physics steps, the share of plan
time with some roll-out thread in MuJoCo and the roll-out threads' own share. To compare two commits, check
the other one out beside this one (`git worktree add ../old <commit>`) and alternate processes, swapping
their order in a second round, so that the machine's drift falls on both:

    for round in 1 2; do for label in old new; do   # then: new old
        PYTHONPATH=../$label/src .venv/bin/python benchmarks/plan_times.py run krex-difficult-3 --label $label
    done; done >> times.jsonl

`compare` pairs the runs by scene and seed (a seed fixes a run, so both commits must agree on its
extensions; it says so where they do not), averages each side over its rounds, and prints per scene the
median and range of new / old plan time, the total plan times, and the median shares.
"""

from __future__ import annotations

import argparse
import json
import statistics
from dataclasses import replace


def run(args) -> None:
    from rearrange import load_scene
    from rearrange.planner import plan_with, planner_options
    from rearrange.robots import make_robot
    from rearrange.world import World, physics_for

    scene = load_scene(args.scene)
    physics = replace(physics_for(scene), nthread=args.threads)
    robot = make_robot(scene, physics.timestep)
    with World(scene, robot, physics) as world:
        start = world.start_config()
        plan_with(scene, robot, world, start, planner_options("hybrid", seed=0, max_iterations=3))  # warm-up
        for seed in args.seeds:
            st = plan_with(scene, robot, world, start, planner_options("hybrid", seed=seed, time_limit=60.0)).stats
            st = st.to_json() if hasattr(st, "to_json") else st  # a dict at commits before PlanStats
            threads = st.get("physics_thread_time")  # absent before the roll-out threads took whole candidates
            print(
                json.dumps(
                    {
                        "label": args.label,
                        "scene": args.scene,
                        "seed": seed,
                        "plan_time": st["plan_time"],
                        "iterations": st["iterations"],
                        "physics_steps": st["physics_steps"],
                        "share": st["physics_time"] / st["plan_time"],
                        "threads_share": None if threads is None else threads / (args.threads * st["plan_time"]),
                    }
                ),
                flush=True,
            )


def compare(args) -> None:
    runs: dict[tuple[str, int], dict[str, list[dict]]] = {}
    with open(args.file) as f:
        for line in f:
            r = json.loads(line)
            runs.setdefault((r["scene"], r["seed"]), {}).setdefault(r["label"], []).append(r)
    for scene in dict.fromkeys(scene for scene, _ in runs):
        ratios, totals, shares = [], {args.old: 0.0, args.new: 0.0}, {args.old: [], args.new: []}
        threads_share = []
        for (s, seed), sides in runs.items():
            if s != scene or args.old not in sides or args.new not in sides:
                continue
            if len({r["iterations"] for r in sides[args.old] + sides[args.new]}) > 1:
                print(f"  {scene} seed {seed}: the commits' runs differ in extensions")
            mean = {label: statistics.mean(r["plan_time"] for r in sides[label]) for label in (args.old, args.new)}
            ratios.append(mean[args.new] / mean[args.old])
            for label in (args.old, args.new):
                totals[label] += mean[label]
                shares[label] += [r["share"] for r in sides[label]]
            threads_share += [r["threads_share"] for r in sides[args.new] if r["threads_share"] is not None]
        if not ratios:
            continue
        print(
            f"{scene}: {len(ratios)} runs; {args.new} / {args.old} plan time median {statistics.median(ratios):.2f} "
            f"({min(ratios):.2f}-{max(ratios):.2f}); total {totals[args.old]:.1f} s -> {totals[args.new]:.1f} s; "
            f"share in MuJoCo {statistics.median(shares[args.old]):.3f} -> {statistics.median(shares[args.new]):.3f}"
            + (
                f"; {args.new}'s roll-out threads' share {statistics.median(threads_share):.3f}"
                if threads_share
                else ""
            )
        )


def seeds(text: str) -> list[int]:
    """'0-5' or '0,3,7'."""
    if "-" in text:
        first, last = text.split("-")
        return list(range(int(first), int(last) + 1))
    return [int(s) for s in text.split(",")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    p = commands.add_parser("run", help="plan a scene for each seed; one JSON line per run")
    p.add_argument("scene")
    p.add_argument("--seeds", type=seeds, default=list(range(6)))
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--label", required=True)
    p = commands.add_parser("compare", help="pair two labels' runs by scene and seed")
    p.add_argument("file")
    p.add_argument("old")
    p.add_argument("new")
    args = parser.parse_args()
    run(args) if args.command == "run" else compare(args)


if __name__ == "__main__":
    main()
