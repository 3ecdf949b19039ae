"""Benchmarks of the planners: many seeded runs in isolated worker processes, stored in an SQLite database in
the schema of OMPL's benchmark database (the one Planner Arena reads), and reports with the paper's figures.

- `spec`: planner specs (`hybrid:p_rand=0.3,k=5`), scene selection, per-run seeds, run specs.
- `worker`: one run inside a worker process (plan, verify, measure).
- `runner`: executors that run each run in its own child process, detecting crashes and hangs.
- `store`: the SQLite database (schema, validation, resume).
- `benchmark`: the benchmark loop (skip stored runs, run the rest, store each at once).
- `display`: the progress display.
- `stats`, `survival`, `report`: success curves, ANOVA with Tukey HSD, survival statistics (Kaplan–Meier,
  log-rank, Fisher, Holm, Wilson, bootstrap medians, TOST), the markdown report.
- `experiments`: the paper's Fig. 4 (extension distance vs k) and Fig. 14 (success vs p_rand).
"""

from __future__ import annotations

from rearrange.bench.spec import BenchError

__all__ = ["BenchError"]
