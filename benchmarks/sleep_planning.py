"""Planning with MuJoCo's island sleeping off and on: CPU time per extension, cost per physics step, peak memory.

    .venv/bin/python benchmarks/sleep_planning.py --scenes krex-easy-1,krex-hard-crowd,herb-hard-clutter \\
        --clutter 20,50 --seeds 1,2,3 --iterations 60

Each (scene, seed, setting) plans in a fresh process with the hybrid planner for a fixed number of
extensions (`--iterations`, no time limit, no shortcut) on one roll-out thread, so both settings do the same
amount of search; `clutter-N` is a KRex floor of N boxes and drums in a grid (`clutter_physics.py`). It
prints, per scene and setting, the medians over the seeds of the CPU seconds per extension, the physics steps
per extension and the CPU microseconds per step, the largest peak RSS, and whether sleeping changed the tree;
with `--threads-check`, whether a sleeping search grows the same tree on 1 and 2 roll-out threads.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import resource
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from clutter_physics import clutter_scene
from rearrange.loader import load_scene
from rearrange.options import planner_options
from rearrange.pipeline import solve
from rearrange.world import physics_for


def scene_named(name: str):
    return clutter_scene(int(name.split("-")[1])) if name.startswith("clutter-") else load_scene(name)


def measure(name: str, seed: int, sleep: bool, iterations: int, threads: int) -> dict:
    """One fixed-length search: its CPU time, physics steps, peak RSS and a digest of its tree."""
    scene = scene_named(name)
    physics = replace(physics_for(scene), nthread=threads, sleep=sleep)
    options = planner_options("hybrid", seed=seed, time_limit=1e9, max_iterations=iterations)
    t0 = time.process_time()
    solution = solve(scene, options, physics, shortcut=None)
    cpu = time.process_time() - t0
    stats, tree = solution.result.stats, solution.result.tree
    configs = np.ascontiguousarray(np.asarray(tree.configs)[: tree.size]) if tree is not None else np.empty(0)
    return {
        "iterations": stats.iterations,
        "solved": bool(solution.solved),
        "cpu": cpu,
        "steps": stats.physics_steps,
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "tree": hashlib.sha256(configs.tobytes()).hexdigest()[:16],
    }


def run_one(name: str, seed: int, sleep: bool, iterations: int, threads: int) -> dict:
    cmd = [sys.executable, __file__, "--one", f"{name},{seed},{int(sleep)},{iterations},{threads}"]
    return json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="krex-easy-1,krex-hard-crowd,herb-hard-clutter")
    parser.add_argument("--clutter", default="20,50", help="object counts of clutter floors to add ('' for none)")
    parser.add_argument("--seeds", default="1,2,3")
    parser.add_argument("--iterations", type=int, default=60)
    parser.add_argument("--threads-check", action="store_true")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # scene,seed,sleep,iterations,threads
    args = parser.parse_args()
    if args.one:
        name, seed, sleep, iterations, threads = args.one.split(",")
        print(json.dumps(measure(name, int(seed), sleep == "1", int(iterations), int(threads))))
        return
    names = [s for s in args.scenes.split(",") if s] + [f"clutter-{n}" for n in args.clutter.split(",") if n]
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"{'scene':18s} {'sleep':>5s} {'ms/ext':>7s} {'steps/ext':>9s} {'us/step':>7s} {'peak MB':>7s}  tree")
    for name in names:
        rows = {}
        for sleep in (False, True):
            rows[sleep] = [run_one(name, seed, sleep, args.iterations, 1) for seed in seeds]
        for sleep, runs in rows.items():
            per_ext = statistics.median(1e3 * r["cpu"] / max(1, r["iterations"]) for r in runs)
            steps = statistics.median(r["steps"] / max(1, r["iterations"]) for r in runs)
            per_step = statistics.median(1e6 * r["cpu"] / max(1, r["steps"]) for r in runs)
            peak = max(r["peak_mb"] for r in runs)
            note = ""
            if sleep:
                same = sum(a["tree"] == b["tree"] for a, b in zip(rows[False], runs))
                note = f"same as awake in {same}/{len(runs)}"
                if args.threads_check:
                    two = [run_one(name, seed, True, args.iterations, 2) for seed in seeds]
                    note += f"; 2 threads same in {sum(a['tree'] == b['tree'] for a, b in zip(runs, two))}/{len(runs)}"
            print(
                f"{name:18s} {'on' if sleep else 'off':>5s} {per_ext:7.1f} {steps:9.0f} {per_step:7.2f} {peak:7.0f}  {note}",
                flush=True,
            )


if __name__ == "__main__":
    main()
