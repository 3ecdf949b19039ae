"""The benchmark loop: every (scene, planner, trial) once, resuming what a previous attempt stored.

Runs are ordered trial by trial (each trial runs every scene with every planner), so a benchmark stopped
early still has comparable numbers of runs per planner. Each finished run is committed at once; a run
already in the database (same experiment, planner, trial and seed) is skipped, so killing a benchmark and
starting it again with the same command loses and duplicates nothing.
"""

from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from rearrange.bench.display import Display
from rearrange.bench.spec import PlannerSpec, RunSpec, run_seed, scene_group
from rearrange.bench.store import Status, Store
from rearrange.scene import Scene

__all__ = ["BenchmarkRequest", "BenchmarkSummary", "experiment_name", "plan_runs", "run_benchmark"]


@dataclass(frozen=True)
class BenchmarkRequest:
    """Scenes x planners x trials, each run limited to `time_limit` seconds of planning."""

    scenes: tuple[Scene, ...]
    planners: tuple[PlannerSpec, ...]
    trials: int
    time_limit: float
    seed: int = 0
    label: str | None = None  # --experiment: prefixes the experiment names
    physics_threads: int = 1  # roll-out threads per run; results do not depend on it, only speed
    # what the time limit and the stored times measure (`options.CLOCKS`); part of the experiment, since a
    # run's outcome depends on it
    clock: str = "wall"


@dataclass
class BenchmarkSummary:
    total: int
    stored_before: int
    ran: int = 0
    statuses: Counter = field(default_factory=Counter)  # status names of the runs run now
    killed: int = 0
    elapsed: float = 0.0

    def line(self) -> str:
        c = self.statuses
        parts = [
            f"{c['EXACT_SOLUTION']} solved",
            f"{c['TIMEOUT'] - self.killed} unsolved",
            f"{self.killed} killed",
            f"{c['CRASH']} crashed",
        ] + ([f"{c['ABORT']} failed verification"] if c["ABORT"] else [])
        return (
            f"{self.total} runs: {self.stored_before} already stored, {self.ran} run now "
            f"({', '.join(parts)}) in {self.elapsed:.1f} s"
        )


def experiment_name(scene_name: str, label: str | None) -> str:
    """The experiment's name in the database: the scene's, prefixed by the label if any."""
    return f"{label}/{scene_name}" if label else scene_name


def plan_runs(request: BenchmarkRequest) -> list[RunSpec]:
    """Every run of the request, trial-major, each with its derived seed."""
    runs = []
    for trial in range(request.trials):
        for scene in request.scenes:
            for planner in request.planners:
                runs.append(
                    RunSpec(
                        scene,
                        experiment_name(scene.name, request.label),
                        planner,
                        trial,
                        run_seed(request.seed, scene.name, planner.name, trial),
                        request.time_limit,
                        request.physics_threads,
                        request.clock,
                    )
                )
    return runs


def _setup(scene: Scene, request: BenchmarkRequest) -> dict:
    return {
        "scene": scene.name,
        "label": request.label,
        "tags": list(scene.tags),
        "group": scene_group(scene.name, scene.tags),
        "source": scene.source,
        "sha256": scene.sha256,
        "problem_sha256": scene.problem_sha256,
        "description": scene.description,
        "run_seeds": "sha256(base seed, scene, planner spec, trial)",
        "clock": request.clock,
    }


def run_benchmark(
    request: BenchmarkRequest, db: str | Path, executor, display: Display | None = None, store: Store | None = None
) -> BenchmarkSummary:
    """Run what is not yet stored in `db` with `executor` (see `rearrange.bench.runner`), storing each run
    as it finishes. `store`, if given, is an already open `Store` of `db` (left open)."""
    display = display or Display(quiet=True)
    own = store is None
    store = store or Store.open(db)
    t0 = time.monotonic()
    try:
        experiments = {
            s.name: store.experiment(
                experiment_name(s.name, request.label),
                request.time_limit,
                request.seed,
                request.trials,
                _setup(s, request),
            )
            for s in request.scenes
        }
        planners = {p.name: store.planner(p.name, p.settings()) for p in request.planners}
        stored = store.stored_runs()

        def ids(spec: RunSpec) -> tuple[int, int]:
            return experiments[spec.scene.name], planners[spec.planner.name]

        runs = plan_runs(request)
        todo = [r for r in runs if (*ids(r), r.trial, r.seed) not in stored]
        summary = BenchmarkSummary(total=len(runs), stored_before=len(runs) - len(todo))
        display.start(len(runs), summary.stored_before)

        def on_done(spec: RunSpec, outcome: dict) -> None:
            experiment_id, planner_id = ids(spec)
            if store.add_run(experiment_id, planner_id, spec.scene.name, spec.trial, spec.seed, outcome) is not None:
                summary.ran += 1
                summary.statuses[Status(outcome["status"]).name] += 1
                summary.killed += bool(outcome.get("killed"))
            display.done(outcome)

        try:
            executor.run(todo, on_done, display.tick)
        finally:
            display.finish()
            summary.elapsed = time.monotonic() - t0
        return summary
    finally:
        if own:
            store.close()
