"""Time to build the route field of `goal_route` (grid, clearances, Dijkstra) per bundled scene, once per plan.

    .venv/bin/python benchmarks/route_field.py --repeats 5

Prints, per bundled scene with one object goal and no keep-clear region, the grid's size, the median build
time over `--repeats` builds, the way's cost from the goal object's start against the straight distance to
the goal region's edge (`routes.detour`: how much longer the way round the obstacles is) on that grid and on
the coarse grid that answers first, that grid's median build time, and whether the default planner
follows the way there (`route_detour`).
"""

from __future__ import annotations

import argparse
import statistics
import time

from rearrange import load_scene
from rearrange.options import PlannerOptions
from rearrange.routes import CELLS_ALONG, COARSE_CELLS_ALONG, detour, route_field, route_guide
from rearrange.scene import bundled_scene_names


def median_build(scene, goal, cells_along: int, repeats: int):
    """The field on `cells_along` cells and the median of `repeats` builds' times (ms)."""
    times, field = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        field = route_field(scene, goal, cells_along)
        times.append(time.perf_counter() - t0)
    return field, 1000 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print("| scene | grid | build (ms, median) | detour | coarse grid's detour | its build (ms) | guided |")
    print("|---|---|---|---|---|---|---|")
    for name in bundled_scene_names():
        scene = load_scene(name)
        if len(scene.goals) != 1 or scene.keep_clear:
            continue
        goal = scene.goals[0]
        field, build = median_build(scene, goal, CELLS_ALONG, args.repeats)
        coarse, coarse_build = median_build(scene, goal, COARSE_CELLS_ALONG, args.repeats)
        if field is None:
            print(f"| {name} | – | {build:.1f} | no free cell in the goal | | | |")
            continue
        shape = "×".join(str(n) for n in field.distance.shape)
        guided = "yes" if route_guide(scene, 0, PlannerOptions.route_detour) is not None else "no"
        print(
            f"| {name} | {shape} | {build:.1f} | {detour(scene, goal, field):.2f} | "
            f"{detour(scene, goal, coarse):.2f} | {coarse_build:.1f} | {guided} |"
        )


if __name__ == "__main__":
    main()
