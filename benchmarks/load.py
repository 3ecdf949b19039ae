"""Load: a 20-object KRex scene, the tree grown to many nodes; peak memory and time per extension.

    .venv/bin/python benchmarks/load.py --nodes 20000 --checkpoints 1000,5000,10000,20000

The robot-centric planner with k=1 (one random action per extension, the cheapest extension) grows the
tree toward an unreachable goal until it has --nodes nodes; at each checkpoint it prints the tree size,
the mean wall time per added node since the previous checkpoint, and the process's peak RSS, and at the
end the totals.
"""

from __future__ import annotations

import argparse
import resource
import time
from dataclasses import replace

from rearrange.pipeline import solve
from rearrange.planner import planner_options
from rearrange.robots.krex import KRexSpec
from rearrange.scene import Bounds, Goal, MovableObject, Scene


def crowded_scene(n_objects: int = 20) -> Scene:
    """A 15 x 10 m floor with a 5 x 4 grid of boxes and cylinders, the car at the left."""
    objects = []
    for i in range(n_objects):
        x, y = 5.0 + 1.6 * (i % 5), 2.0 + 2.0 * (i // 5)
        shape, size = ("box", (0.5, 0.5)) if i % 2 == 0 else ("cylinder", (0.25,))
        objects.append(MovableObject(f"o{i}", shape, size, (x, y, 0.0), 10.0))
    return Scene(
        "load-20",
        "20 objects",
        Bounds((0.0, 15.0), (0.0, 10.0)),
        KRexSpec(pose=(1.5, 5.0, 0.0)),
        tuple(objects),
        (),
        (Goal.disk("o0", (13.5, 8.5), 0.5),),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=20000)
    parser.add_argument("--checkpoints", default="1000,5000,10000,20000")
    args = parser.parse_args()
    scene = crowded_scene()
    unreachable = replace(
        scene, goals=(Goal.disk(scene.goal.object, (1e6, 1e6), scene.goal.radius),)
    )  # never reached: no early stop
    checkpoints = sorted(int(c) for c in args.checkpoints.split(","))
    marks: list[tuple[int, float, float]] = []
    t0 = time.perf_counter()

    def on_progress(p) -> None:
        while checkpoints and p.nodes >= checkpoints[0]:
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            marks.append((p.nodes, time.perf_counter() - t0, rss))
            prev_nodes, prev_t = (marks[-2][0], marks[-2][1]) if len(marks) > 1 else (0, 0.0)
            per = (marks[-1][1] - prev_t) / max(1, p.nodes - prev_nodes)
            print(
                f"  {p.nodes:>7d} nodes  {marks[-1][1]:8.1f} s  {per * 1e3:7.2f} ms per node since the "
                f"last line  peak RSS {rss:7.1f} MB",
                flush=True,
            )
            checkpoints.pop(0)

    print(f"{scene.name}: {len(scene.objects)} objects, robot-centric k=1, until the tree has {args.nodes} nodes")
    seen = {"nodes": 0}

    def track(p) -> None:
        seen["nodes"] = p.nodes
        on_progress(p)

    # an extension whose candidate is invalid adds no node, so stop on the node count, not the iterations
    sol = solve(
        unreachable,
        planner_options("robot-centric", k=1, seed=0, time_limit=1e9, goal_bias=0.0),
        progress=track,
        should_stop=lambda: seen["nodes"] >= args.nodes,
    )
    st = sol.document["stats"]
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"done: {st['nodes']} nodes after {st['iterations']} extensions in {st['plan_time']:.1f} s "
        f"({st['plan_time'] / max(1, st['iterations']) * 1e3:.2f} ms per extension), peak RSS {rss:.1f} MB"
    )


if __name__ == "__main__":
    main()
