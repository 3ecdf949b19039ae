"""The paper's two parameter studies.

`extension_distance` (Fig. 4): how close an extension gets to its target x_rand with k random-action
candidates versus k object-centric primitive candidates. A tree is grown from the start with the hybrid
planner's own extension step (sampling, Nearest, k noisy candidates rolled out in one physics batch, the one
ending nearest x_rand kept, truncated at its first invalid state); then for each of `pairs` fresh samples
x_rand (goal bias 0.1) with their nearest node x_near, max(k) random and max(k) primitive candidates are
rolled out from x_near, and for each k the best of the first k of each kind gives the distance, in the
planner's metric, from its end to x_rand. (The first k of max(k) independent draws are k independent draws,
so each k's mean is that of k fresh draws; the curves are merely correlated across k.) When no candidate of
a kind is valid, the extension fails and the distance is that of x_near itself. The mean distance of x_near
(no extension) is written alongside, and drawn as a baseline.

`p_rand_success` (Fig. 14): success rate at the time limit as p_rand varies, with its 95% Wilson interval,
run as a benchmark of the planner specs `hybrid:p_rand=V` (from an option preset, such as the paper's
Algorithm 3, when one is given), one curve per scene.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from rearrange.bench.atomic import atomic_write_text, save_figure
from rearrange.bench.benchmark import BenchmarkRequest, experiment_name, run_benchmark
from rearrange.bench.spec import BenchError, PlannerSpec, parse_planner_spec
from rearrange.bench.store import Store
from rearrange.bench.survival import median_time, survival_data, wilson
from rearrange.planner import Search, extend, planner_options, primitive_candidate, sample_configuration
from rearrange.robots import make_robot
from rearrange.scene import Scene
from rearrange.world import World, physics_for

__all__ = ["extension_distance", "goal_count", "goal_count_scene_text", "p_rand_success"]


def _csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _out_dir(out: str | Path) -> Path:
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise BenchError(f"--out {out}: exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    return out


def extension_distance(
    scene: Scene,
    ks: Sequence[int],
    pairs: int,
    tree_size: int,
    seed: int,
    out: str | Path,
    log: Callable[[str], None] | None = None,
) -> list[Path]:
    """Run the Fig. 4 study (see the module doc) and write `extension_distance.csv` (mean and standard
    error per k and action kind), `extension_distance_pairs.csv` (every pair) and `extension_distance.png`.
    `tree_size` 1 measures from the start state alone."""
    ks = sorted(set(int(k) for k in ks))
    if not ks or ks[0] < 1:
        raise BenchError("--k: needs whole numbers >= 1")
    out = _out_dir(out)
    rows_pairs, grown = _distance_pairs(scene, ks, pairs, tree_size, seed, log or (lambda _: None))
    baseline = float(np.mean([r["x_near"] for r in rows_pairs if r["k"] == ks[0]])) if rows_pairs else float("nan")
    summary = []
    for kind in ("random", "primitive"):
        for k in ks:
            values = np.array([r[kind] for r in rows_pairs if r["k"] == k])
            n = len(values)
            summary.append(
                {
                    "k": k,
                    "action": kind,
                    "mean_distance": float(values.mean()) if n else float("nan"),
                    "std_error": float(values.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan"),
                    "pairs": n,
                    "failed": sum(r[f"{kind}_failed"] for r in rows_pairs if r["k"] == k),
                    "x_near_distance": baseline,
                    "tree_size": grown,
                }
            )
    paths = [out / "extension_distance.csv", out / "extension_distance_pairs.csv", out / "extension_distance.png"]
    atomic_write_text(paths[0], _csv(summary))
    atomic_write_text(paths[1], _csv(rows_pairs) if rows_pairs else "pair,k,x_near,random,primitive\n")
    title = f"{scene.name}: best of k candidates ({pairs} pairs, tree of {grown})"
    _distance_figure(summary, ks, baseline, title, paths[2])
    return paths


def _distance_pairs(
    scene: Scene, ks: list[int], pairs: int, tree_size: int, seed: int, log: Callable[[str], None]
) -> tuple[list[dict], int]:
    """Grow a tree of `tree_size` nodes, then for each of `pairs` samples x_rand and its nearest node x_near
    the distance to x_rand that the best of k random actions and of k primitives from x_near reach, for each
    k of `ks` (a candidate that ends invalid counts as staying at x_near); the rows, and the tree's size."""
    # The tree grows by the paper's rule (the candidate nearest x_rand joins it, no goal test), with goal bias
    # 0.1, the protocol EXPERIMENTS.md measured: its samples stay the same when the planner's defaults move.
    options = planner_options("hybrid", seed=seed, goal_bias=0.1, keep="nearest", goal_test="end")
    rng = np.random.default_rng(seed)
    physics = physics_for(scene)
    robot = make_robot(scene, physics.timestep)
    target = scene.target_index
    kmax = ks[-1]
    rows: list[dict] = []
    with World(scene, robot, physics) as world:
        search = Search(scene, robot, world, options)
        embed = search.embed
        tree = search.new_tree(world.start_config())
        attempts = 0
        while tree.size < tree_size and attempts < 50 * tree_size:
            attempts += 1
            if extend(search, tree, rng).added and tree.size % 50 == 0:
                log(f"tree: {tree.size}/{tree_size} nodes")
        log(f"tree: {tree.size} nodes after {attempts} extensions; measuring {pairs} pairs")

        for pair in range(pairs):
            x_rand = sample_configuration(rng, robot, scene, options.goal_bias, search.goal_test)
            x_near = tree.configs[tree.nearest(x_rand)].copy()
            random_c = [robot.random_actions(rng, 1) for _ in range(kmax)]
            primitive_c = [primitive_candidate(rng, robot, scene, x_near, x_rand, target, options) for _ in range(kmax)]
            rolled = search.roll_out(x_near, random_c + primitive_c)
            goal = embed(x_rand[None])
            d = np.linalg.norm(embed(rolled.end) - goal, axis=1)
            d[~np.asarray(rolled.ok, bool)] = np.inf
            stay = float(np.linalg.norm(embed(x_near[None]) - goal))
            for k in ks:
                best_r, best_p = float(d[:k].min()), float(d[kmax : kmax + k].min())
                rows.append(
                    {
                        "pair": pair,
                        "k": k,
                        "x_near": stay,
                        "random": best_r if math.isfinite(best_r) else stay,
                        "primitive": best_p if math.isfinite(best_p) else stay,
                        "random_failed": int(not math.isfinite(best_r)),
                        "primitive_failed": int(not math.isfinite(best_p)),
                    }
                )
            if (pair + 1) % 25 == 0:
                log(f"pairs: {pair + 1}/{pairs}")
        return rows, tree.size


def _distance_figure(summary: list[dict], ks: list[int], baseline: float, title: str, path: Path) -> None:
    """Mean distance to x_rand against k, random actions against primitives, with standard errors."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for kind, label in (("random", "random actions (robot-centric)"), ("primitive", "primitives (object-centric)")):
        rows = [r for r in summary if r["action"] == kind]
        ax.errorbar(
            [r["k"] for r in rows],
            [r["mean_distance"] for r in rows],
            yerr=[0.0 if math.isnan(r["std_error"]) else r["std_error"] for r in rows],
            marker="o",
            capsize=3,
            label=label,
        )
    ax.axhline(baseline, color="0.5", linestyle="--", linewidth=1, label="x_near (no extension)")
    ax.set_xlabel("k (candidates per extension)")
    ax.set_ylabel("distance to x_rand (planner metric)")
    ax.set_title(title, fontsize=10)
    ax.set_xticks(ks)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, path)


def p_rand_success(
    scenes: Sequence[Scene],
    values: Sequence[float],
    trials: int,
    time_limit: float,
    db: str | Path,
    out: str | Path,
    executor,
    seed: int = 0,
    label: str = "p-rand",
    display=None,
    physics_threads: int = 1,
    clock: str = "wall",
    preset: str = "default",
) -> list[Path]:
    """Benchmark `hybrid:p_rand=V` for each value (resuming what `db` holds), its options starting from
    the option preset `preset`, then write `p_rand.csv` (success rate at the time limit per scene and
    value, with its 95% Wilson interval) and `p_rand.png` (one curve per scene, the intervals as bars)."""
    values = sorted(set(float(v) for v in values))
    for v in values:
        if not 0.0 <= v <= 1.0:
            raise BenchError(f"--values: p_rand must be in [0, 1], got {v:g}")
    out = _out_dir(out)
    preset_option = "" if preset == "default" else f",preset={preset}"
    specs = tuple(parse_planner_spec(f"hybrid:p_rand={v!r}{preset_option}") for v in values)
    request = BenchmarkRequest(tuple(scenes), specs, trials, time_limit, seed, label, physics_threads, clock)
    run_benchmark(request, db, executor, display)
    with Store.open(db, readonly=True) as store:
        runs = store.runs(label)
    names = {experiment_name(s.name, label): s.name for s in scenes}
    by_spec = {s.name: v for s, v in zip(specs, values)}
    rows = []
    for experiment, scene_name in names.items():
        for spec_name, v in by_spec.items():
            rs = _matching_runs(runs, experiment, spec_name, time_limit, trials, seed)
            solved = sum(1 for r in rs if r["solved"])
            low, high = wilson(solved, len(rs)) if rs else (float("nan"), float("nan"))
            rows.append(
                {
                    "scene": scene_name,
                    "p_rand": v,
                    "runs": len(rs),
                    "solved": solved,
                    "success_rate": solved / len(rs) if rs else float("nan"),
                    "time_limit": time_limit,
                    "interval_low": low,
                    "interval_high": high,
                }
            )
    paths = [out / "p_rand.csv", out / "p_rand.png"]
    atomic_write_text(paths[0], _csv(rows))

    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    for scene_name in names.values():
        rs = [r for r in rows if r["scene"] == scene_name]
        rate = np.array([100 * r["success_rate"] for r in rs])
        bars = np.array([[100 * r["interval_low"] for r in rs], [100 * r["interval_high"] for r in rs]])
        ax.errorbar([r["p_rand"] for r in rs], rate, yerr=np.abs(bars - rate), marker="o", capsize=3, label=scene_name)
    ax.set_xlabel("p_rand")
    ax.set_ylabel(f"success rate at {time_limit:g} s (%)")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(0, 102)
    preset_text = "" if preset == "default" else f", {preset} preset"
    ax.set_title(f"Success rate vs p_rand ({trials} trials per value{preset_text}; 95% Wilson)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, paths[1])
    return paths


def _matching_runs(
    runs: list[dict], experiment: str, planner: str, time_limit: float, trials: int, seed: int | None = None
) -> list[dict]:
    """The stored runs of one experiment and planner at `time_limit`, trials below `trials` only, and of
    experiment seed `seed` only if one is given."""
    return [
        r
        for r in runs
        if r["experiment"] == experiment
        and r["planner"] == planner
        and r["timelimit"] == float(time_limit)
        and (seed is None or r["experiment_seed"] == str(seed))
        and r["trial"] < trials
    ]


def goal_count_scene_text(n: int) -> str:
    """The goal-count family's scene with `n` goal objects: the car on a 15 x 10 m floor, n boxes in a column
    ahead of it, each to its own disk in a column across the floor."""
    lines = [
        f'name = "goal-count-{n}"',
        f'description = "The car and {n} boxes in a column, each to its own disk in a column across the floor."',
        'tags = ["multi"]',
        "[world]",
        "bounds = { x = [0.0, 15.0], y = [0.0, 10.0] }",
        "[robot]",
        'type = "krex"',
        "pose = [2.0, 5.0, 0.0]",
    ]
    ys = [10.0 * (i + 1) / (n + 1) for i in range(n)]
    for i, y in enumerate(ys):
        lines += [
            "[[objects]]",
            f'name = "box-{i + 1}"',
            'shape = "box"',
            "size = [0.5, 0.5]",
            f"pose = [5.5, {y!r}, 0.0]",
        ]
    for i, y in enumerate(ys):
        lines += ["[[goals]]", f'object = "box-{i + 1}"', f"center = [11.5, {y!r}]", "radius = 0.6"]
    return "\n".join(lines) + "\n"


def goal_count(
    counts: Sequence[int],
    planners: Sequence[PlannerSpec],
    trials: int,
    time_limit: float,
    db: str | Path,
    out: str | Path,
    executor,
    seed: int = 0,
    label: str = "goal-count",
    display=None,
    physics_threads: int = 1,
    clock: str = "wall",
) -> list[Path]:
    """Benchmark the planners on the goal-count family (its scenes written to `out/scenes/`), resuming what
    `db` holds, then write `goal_count.csv` and `goal_count.png` (success and median time against the count).

    Per goal count and planner the CSV holds the runs, those solved within the limit and that share with its
    95% Wilson interval, the Kaplan–Meier median time (unsolved runs censored at the limit; inf when fewer
    than half are solved) and, beside it, the median of the solved runs alone."""
    from rearrange.loader import load_scene

    counts = sorted(set(int(n) for n in counts))
    if not counts or counts[0] < 1:
        raise BenchError("--counts: needs whole numbers >= 1")
    out = _out_dir(out)
    (out / "scenes").mkdir(exist_ok=True)
    scenes = []
    for n in counts:
        path = out / "scenes" / f"goal-count-{n}.toml"
        text = goal_count_scene_text(n)
        if not path.exists() or path.read_text() != text:
            atomic_write_text(path, text)
        scenes.append(load_scene(str(path)))
    request = BenchmarkRequest(tuple(scenes), tuple(planners), trials, time_limit, seed, label, physics_threads, clock)
    run_benchmark(request, db, executor, display)
    with Store.open(db, readonly=True) as store:
        runs = store.runs(label)
    rows = []
    for n, scene in zip(counts, scenes):
        experiment = experiment_name(scene.name, label)
        for spec in planners:
            rs = _matching_runs(runs, experiment, spec.name, time_limit, trials)
            times, events = survival_data(rs)
            low, high = wilson(int(events.sum()), len(rs)) if rs else (math.nan, math.nan)
            rows.append(
                {
                    "goals": n,
                    "planner": spec.name,
                    "runs": len(rs),
                    "solved": int(events.sum()),
                    "success_rate": float(events.mean()) if rs else math.nan,
                    "success_low": low,
                    "success_high": high,
                    "median_time": median_time(times, events) if rs else math.nan,
                    "median_time_solved": float(np.median(times[events])) if events.any() else math.nan,
                    "time_limit": time_limit,
                }
            )
    paths = [out / "goal_count.csv", out / "goal_count.png"]
    atomic_write_text(paths[0], _csv(rows))
    _goal_count_figure(rows, planners, counts, trials, time_limit, paths[1])
    return paths


def _goal_count_figure(
    rows: list[dict], planners: Sequence[PlannerSpec], counts: list[int], trials: int, time_limit: float, path: Path
) -> None:
    """Success within the limit (with its interval) and the Kaplan–Meier median time against the goal count."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.0, 3.6), layout="constrained")
    success, median = fig.subplots(1, 2)
    for spec in planners:
        rs = [r for r in rows if r["planner"] == spec.name]
        goals = [r["goals"] for r in rs]
        rate = np.array([r["success_rate"] for r in rs])
        bars = np.array([[r["success_rate"] - r["success_low"], r["success_high"] - r["success_rate"]] for r in rs])
        success.errorbar(goals, 100 * rate, yerr=100 * bars.T, marker="o", capsize=3, label=spec.name)
        # a median not reached within the limit is left out of the line
        medians = [r["median_time"] if math.isfinite(r["median_time"]) else math.nan for r in rs]
        median.plot(goals, medians, marker="o", label=spec.name)
    success.set_xlabel("goal objects")
    success.set_ylabel(f"solved within {time_limit:g} s (%, 95% interval)")
    success.set_ylim(0, 102)
    median.axhline(time_limit, color="0.6", linestyle="--", linewidth=1)
    median.set_xlabel("goal objects")
    median.set_ylabel("Kaplan–Meier median time (s)")
    for ax in (success, median):
        ax.set_xticks(counts)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Several goal objects: the goal-count family, {trials} trials per point", fontsize=10)
    save_figure(fig, path)
