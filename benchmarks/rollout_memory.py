"""Peak memory and cost per physics step of a search in clutter, under two commits, paired run by run.

    .venv/bin/python benchmarks/rollout_memory.py run --objects 50 --seed 1 --label new >> memory.jsonl
    .venv/bin/python benchmarks/rollout_memory.py compare memory.jsonl old new

`run` builds a KRex floor of `--objects` boxes and drums in a grid (`clutter_physics.py`) whose goal lies
in a corner walled off from the rest, so that no search ends early, and grows the default hybrid planner's
tree for `--extensions` extensions on one roll-out thread (physics as `physics_for` sets it: island sleeping
from seven objects on). It prints one JSON line: the process's peak RSS once the world is built and after
the search, the search's CPU time per physics step (all of the planner, not only MuJoCo), its extensions and
physics steps, and a digest of its tree. Each run is its own process, so each peak is its own. To compare
two commits, check the other one out beside this one (`git worktree add ../old <commit>`) and alternate
processes, swapping their order in a second round:

    for round in 1 2; do for label in old new; do   # then: new old
        PYTHONPATH=../$label/src .venv/bin/python benchmarks/rollout_memory.py run --objects 50 --label $label
    done; done >> memory.jsonl

`compare` pairs the runs by object count and seed (both commits must grow the same tree; it says so where
they do not) and prints, per object count, the medians of each side's peak RSS and µs per step.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np


def walled_clutter(n: int):
    """`clutter_scene(n)` with its goal corner closed off by two walls: a goal no search reaches."""
    sys.path.insert(0, str(Path(__file__).parent))
    from clutter_physics import clutter_scene
    from rearrange.scene import Obstacle

    scene = clutter_scene(n)
    width = scene.bounds.x[1]
    walls = (
        Obstacle("wall-x", "box", (0.1, 1.9), (width - 1.8, 0.95, 0.0)),
        Obstacle("wall-y", "box", (1.9, 0.1), (width - 0.95, 1.8, 0.0)),
    )
    return dataclasses.replace(scene, name=f"walled-clutter-{n}", obstacles=walls)


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run(args) -> None:
    from rearrange.planner import plan_with, planner_options
    from rearrange.robots import make_robot
    from rearrange.world import World, physics_for

    scene = walled_clutter(args.objects)
    physics = dataclasses.replace(physics_for(scene), nthread=1)
    robot = make_robot(scene, physics.timestep)
    options = planner_options("hybrid", seed=args.seed, time_limit=1e9, max_iterations=args.extensions)
    with World(scene, robot, physics) as world:
        start = world.start_config()
        built = peak_mb()
        t0 = time.process_time()
        result = plan_with(scene, robot, world, start, options)
        cpu = time.process_time() - t0
    tree = result.tree
    assert tree is not None and not result.solved
    configs = np.ascontiguousarray(np.asarray(tree.configs)[: tree.size])
    row = {
        "label": args.label,
        "objects": args.objects,
        "seed": args.seed,
        "extensions": result.stats.iterations,
        "steps": result.stats.physics_steps,
        "us_per_step": 1e6 * cpu / max(1, result.stats.physics_steps),
        "built_mb": round(built, 1),
        "peak_mb": round(peak_mb(), 1),
        "tree": hashlib.sha256(configs.tobytes()).hexdigest()[:16],
    }
    print(json.dumps(row), flush=True)


def compare(args) -> None:
    rows = [json.loads(line) for line in Path(args.file).read_text().splitlines() if line.strip()]
    side = {label: [r for r in rows if r["label"] == label] for label in (args.old, args.new)}
    counts = sorted({r["objects"] for r in rows})
    print(f"| objects | built, {args.old} | peak RSS, {args.old} | {args.new} | µs per step, {args.old} | {args.new} |")
    print("|---|---|---|---|---|---|")
    for n in counts:
        old = [r for r in side[args.old] if r["objects"] == n]
        new = [r for r in side[args.new] if r["objects"] == n]
        for a in old:
            for b in new:
                if a["seed"] == b["seed"] and a["tree"] != b["tree"]:
                    print(f"objects {n}, seed {a['seed']}: the two commits grew different trees")

        def med(rs, key):
            return statistics.median(r[key] for r in rs) if rs else float("nan")

        print(
            f"| {n} | {med(old, 'built_mb'):.0f} MB | {med(old, 'peak_mb'):.0f} MB | {med(new, 'peak_mb'):.0f} MB "
            f"| {med(old, 'us_per_step'):.1f} | {med(new, 'us_per_step'):.1f} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    one = sub.add_parser("run", help="one search; prints one JSON line")
    one.add_argument("--objects", type=int, required=True)
    one.add_argument("--seed", type=int, default=1)
    one.add_argument("--extensions", type=int, default=40)
    one.add_argument("--label", default="new")
    both = sub.add_parser("compare", help="pair the runs of two labels")
    both.add_argument("file")
    both.add_argument("old")
    both.add_argument("new")
    args = parser.parse_args()
    run(args) if args.command == "run" else compare(args)


if __name__ == "__main__":
    main()
