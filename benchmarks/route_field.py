"""Time to build the route field of `goal_route` (grid, clearances, Dijkstra) per bundled scene, once per plan.

    .venv/bin/python benchmarks/route_field.py --repeats 5

Prints, per bundled scene with one object goal and no keep-clear region, the grid's size, the median build
time over `--repeats` builds, and the way's cost from the goal object's start against the straight distance
to the goal region's edge (how much longer the way round the obstacles is).
"""

from __future__ import annotations

import argparse
import statistics
import time

from rearrange import load_scene
from rearrange.routes import route_field
from rearrange.scene import bundled_scene_names


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| scene | grid | build (ms, median) | way's cost / straight distance |")
    print("|---|---|---|---|")
    for name in bundled_scene_names():
        scene = load_scene(name)
        if len(scene.goals) != 1 or scene.keep_clear:
            continue
        goal = scene.goals[0]
        times, field = [], None
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            field = route_field(scene, goal)
            times.append(time.perf_counter() - t0)
        body = next(o for o in scene.objects if o.name == goal.object)
        straight = max(float(goal.region.gap(*body.pose[:2])), 1e-9)
        if field is None:
            print(f"| {name} | – | {1000 * statistics.median(times):.1f} | no free cell in the goal |")
            continue
        ratio = field.distance_at(*body.pose[:2]) / straight
        shape = "×".join(str(n) for n in field.distance.shape)
        print(f"| {name} | {shape} | {1000 * statistics.median(times):.1f} | {ratio:.2f} |")


if __name__ == "__main__":
    main()
