"""Nearest-neighbour query time of the planner's tree as it grows (vectorised scan, then a cKDTree).

    .venv/bin/python benchmarks/nearest.py krex-easy-2 --sizes 1000,10000,100000 --queries 500

The scene `load-20` is the 20-object floor of benchmarks/load.py. Nodes are sampled as the planner samples
x_rand (every object anywhere), which spreads them wider than a real tree's, where most objects stay put;
`--moving-objects N` samples only the first N objects and leaves the others at their start poses.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from rearrange import load_scene
from rearrange.planner import PlannerOptions, Tree, sample_configuration
from rearrange.robots import make_robot, start_configuration
from rearrange.tree import make_embedding
from rearrange.world import physics_for


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scene")
    parser.add_argument("--sizes", default="1000,10000,100000")
    parser.add_argument("--queries", type=int, default=500)
    parser.add_argument("--moving-objects", type=int, default=None)
    args = parser.parse_args()
    if args.scene == "load-20":
        from load import crowded_scene  # benchmarks/load.py, beside this script

        scene = crowded_scene()
    else:
        scene = load_scene(args.scene)
    robot = make_robot(scene, physics_for(scene).timestep)
    rng = np.random.default_rng(0)
    embed = make_embedding(robot, len(scene.objects), scene.target_index, PlannerOptions().weights)
    still = robot.dof + 3 * (len(scene.objects) if args.moving_objects is None else args.moving_objects)
    start = start_configuration(scene, robot)

    def sample() -> np.ndarray:
        config = sample_configuration(rng, robot, scene, 0.1)
        config[still:] = start[still:]
        return config

    dim = len(sample())
    print(f"{scene.name}: configuration dim {dim}, embedding dim {embed(np.zeros((1, dim))).shape[1]}")
    tree = Tree(embed, dim)
    tree.add(sample(), -1, ())
    for size in (int(s) for s in args.sizes.split(",")):
        grown, t0 = tree.size, time.perf_counter()
        while tree.size < size:  # grow as the planner does: one query, then one new node
            tree.nearest(sample())
            tree.add(sample(), tree.size - 1, ())
        per_extension = (time.perf_counter() - t0) / max(1, tree.size - grown)
        queries = [sample() for _ in range(args.queries)]
        times = []
        for q in queries:
            t0 = time.perf_counter()
            tree.nearest(q)
            times.append(time.perf_counter() - t0)
        print(
            f"  {size:>8d} nodes: nearest {statistics.median(times) * 1e3:7.3f} ms median, "
            f"{np.percentile(times, 95) * 1e3:7.3f} ms p95; growing to here cost {per_extension * 1e3:6.3f} ms "
            "per extension (query + add + index rebuilds)"
        )


if __name__ == "__main__":
    main()
