"""The `bench`, `report` and `experiment` commands behind `rearrange.cli`: from parsed arguments to the
library calls, printing a one-line summary. Errors are `BenchError` (or `SceneError`), exit code 2."""

from __future__ import annotations

import math
import os
import sys

from rearrange.bench.spec import BenchError

__all__ = ["cmd_bench", "cmd_experiment", "cmd_report", "parse_list"]


def parse_list(text: str, flag: str, kind, check=None, allowed: str = "") -> list:
    """A comma-separated list of numbers for `flag`, each passing `check` (`allowed` says which do, for the
    error); BenchError naming the flag and the bad item."""
    items = []
    for item in text.split(","):
        item = item.strip()
        try:
            value = kind(item)
        except ValueError:
            raise BenchError(f"{flag}: {item!r} is not a {'whole number' if kind is int else 'number'}") from None
        if isinstance(value, float) and not math.isfinite(value):
            raise BenchError(f"{flag}: {item!r} is not a finite number")
        if check is not None and not check(value):
            raise BenchError(f"{flag}: {item!r} is out of range (must be {allowed})")
        items.append(value)
    if not items:
        raise BenchError(f"{flag}: empty list")
    return items


def _label(text: str | None) -> str | None:
    if text is None:
        return None
    if not text.strip():
        raise BenchError("--experiment: empty label")
    return text.strip()


def _executor(args):
    from rearrange.bench.runner import make_executor

    return make_executor(args.executor, args.workers, args.scheduler, args.grace)


def _physics_threads(args) -> int:
    """Roll-out threads per run: `--threads`, else so that runs x threads fill the local cores without
    oversubscribing them (one on a Dask cluster, whose workers run single-threaded)."""
    if getattr(args, "threads", None) is not None:
        return args.threads
    if args.executor == "dask":
        return 1
    cores = os.cpu_count() or 1
    return max(1, cores // (args.workers or cores))


def cmd_bench(args) -> int:
    """`rearrange bench`: run (or resume) a benchmark into an SQLite database."""
    from rearrange.bench.benchmark import BenchmarkRequest, run_benchmark
    from rearrange.bench.display import Display
    from rearrange.bench.spec import parse_planner_specs, resolve_scenes
    from rearrange.bench.store import Store

    planners = parse_planner_specs(args.planners)
    scenes = resolve_scenes(args.scenes.split(","))
    request = BenchmarkRequest(
        tuple(scenes),
        tuple(planners),
        args.trials,
        args.time_limit,
        args.seed,
        _label(args.experiment),
        _physics_threads(args),
        args.clock,
    )
    Store.check(args.db)  # a refused database costs no cluster start-up
    with _executor(args) as executor, Store.open(args.db) as store:
        summary = run_benchmark(request, args.db, executor, Display(quiet=args.quiet), store=store)
    print(f"{args.db}: {summary.line()}")
    return 0


def cmd_report(args) -> int:
    """`rearrange report`: figures and report.md from a benchmark database."""
    from rearrange.bench.report import write_report

    written = write_report(args.db, args.out, _label(args.experiment), args.margin / 100.0)
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def cmd_experiment(args) -> int:
    """`rearrange experiment extension-distance | p-rand | goal-count`."""
    from rearrange.bench import experiments
    from rearrange.loader import load_scene

    if args.study == "extension-distance":
        ks = parse_list(args.k, "--k", int, lambda k: k >= 1, "at least 1")
        scene = load_scene(args.scene)
        log = None if args.quiet else (lambda line: print(f"extension-distance: {line}", file=sys.stderr, flush=True))
        written = experiments.extension_distance(scene, ks, args.pairs, args.tree_size, args.seed, args.out, log)
    elif args.study == "goal-count":
        from rearrange.bench.display import Display
        from rearrange.bench.spec import parse_planner_specs
        from rearrange.bench.store import Store

        counts = parse_list(args.counts, "--counts", int, lambda n: n >= 1, "at least 1")
        planners = parse_planner_specs(args.planners)
        Store.check(args.db)
        with _executor(args) as executor:
            written = experiments.goal_count(
                counts,
                planners,
                args.trials,
                args.time_limit,
                args.db,
                args.out,
                executor,
                args.seed,
                _label(args.experiment) or "goal-count",
                Display(quiet=args.quiet),
                _physics_threads(args),
                args.clock,
            )
    else:
        from rearrange.bench.display import Display
        from rearrange.bench.spec import resolve_scenes
        from rearrange.bench.store import Store

        values = parse_list(args.values, "--values", float, lambda v: 0.0 <= v <= 1.0, "in [0, 1]")
        scenes = resolve_scenes(args.scenes)
        Store.check(args.db)  # refuse a foreign database before running anything
        with _executor(args) as executor:
            written = experiments.p_rand_success(
                scenes,
                values,
                args.trials,
                args.time_limit,
                args.db,
                args.out,
                executor,
                args.seed,
                _label(args.experiment) or "p-rand",
                Display(quiet=args.quiet),
                _physics_threads(args),
                args.clock,
                args.preset,
            )
    print(f"wrote {', '.join(str(p) for p in written)}")
    return 0
