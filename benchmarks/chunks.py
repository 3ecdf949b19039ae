"""Roll-out chunking: physics steps and plan time to a solution under different chunk schedules.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/chunks.py krex-easy-2,krex-easy-3,krex-difficult-1 \
        --seeds 3 --schedules 200:200,25:200

A schedule FIRST:MAX rolls a batch out in chunks of FIRST steps, doubling up to MAX (200:200 is one chunk
length throughout). A candidate that fails stops costing steps at the end of its chunk, so short early
chunks waste less, at the price of more calls into MuJoCo. For each schedule the hybrid planner runs every
scene and seed (1 roll-out thread, 30 s limit) and the script prints per run and in total: solved,
extensions, physics steps (deterministic for a seed and schedule), plan time and the share of it in MuJoCo.
Run on a commit before `first_chunk_steps` existed, only FIRST = MAX schedules are possible.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import fields, replace

from rearrange import load_scene
from rearrange.pipeline import solve
from rearrange.planner import planner_options
from rearrange.world import PhysicsOptions, physics_for


def run(scene_names: list[str], seeds: int, first: int, longest: int) -> list[dict]:
    rows = []
    chunked = "first_chunk_steps" in {f.name for f in fields(PhysicsOptions)}
    if not chunked and first != longest:
        raise SystemExit("this commit has one chunk length: use schedules FIRST:MAX with FIRST = MAX")
    for name in scene_names:
        scene = load_scene(name)
        physics = replace(physics_for(scene), nthread=1, chunk_steps=longest)
        if chunked:
            physics = replace(physics, first_chunk_steps=first)
        for seed in range(seeds):
            solution = solve(scene, planner_options("hybrid", seed=seed, time_limit=30.0), physics=physics)
            st = solution.document["stats"]
            rows.append(
                {
                    "scene": name,
                    "seed": seed,
                    "solved": solution.solved,
                    "extensions": st["iterations"],
                    "physics steps": st["physics_steps"],
                    "plan time": st["plan_time"],
                    "share": st["physics_time"] / st["plan_time"],
                }
            )
            print(
                f"  {first}:{longest}  {name} seed {seed}: solved {solution.solved}, {st['iterations']} extensions, "
                f"{st['physics_steps']:,} steps, {st['plan_time']:.2f} s, share {rows[-1]['share']:.3f}",
                flush=True,
            )
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", help="comma-separated scene names")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--schedules", default="200:200,25:200", help="comma-separated FIRST:MAX chunk lengths")
    args = parser.parse_args()
    totals = {}
    for schedule in args.schedules.split(","):
        first, longest = (int(v) for v in schedule.split(":"))
        rows = run(args.scenes.split(","), args.seeds, first, longest)
        totals[schedule] = rows
    print("schedule   solved  extensions  physics steps  plan time  median plan time  median share")
    for schedule, rows in totals.items():
        solved, extensions = sum(r["solved"] for r in rows), sum(r["extensions"] for r in rows)
        print(
            f"{schedule:>9}  {solved:>3}/{len(rows):<3} {extensions:>10} "
            f"{sum(r['physics steps'] for r in rows):>14,} {sum(r['plan time'] for r in rows):>9.1f} s "
            f"{statistics.median(r['plan time'] for r in rows):>14.2f} s "
            f"{statistics.median(r['share'] for r in rows):>12.3f}"
        )


if __name__ == "__main__":
    main()
