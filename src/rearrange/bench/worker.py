"""One benchmark run, inside its own child process: plan, verify by replay, measure.

`python -m rearrange.bench.worker FD PARENT_PID` reads a pickled `RunSpec` from stdin, runs it, and writes the
outcome to file descriptor FD as an 8-byte length followed by a pickle (so stray output of native code on
stdout cannot corrupt it). The child ignores SIGINT (the parent decides what happens on Ctrl-C) and exits
when PARENT_PID is no longer its parent (the parent died, possibly while the child was still starting).

For tests, the environment variable `REARRANGE_BENCH_FAULT` makes chosen trials misbehave: a
comma-separated list of `KIND@TRIAL` with KIND `crash` (SIGKILL itself), `segfault` (SIGSEGV), `hang`
(sleep forever) or `raise` (raise an exception), e.g. `crash@1,hang@2`.
"""

from __future__ import annotations

import json
import os
import pickle
import resource
import signal
import struct
import sys
import threading
import time

__all__ = ["FAULT_ENV", "execute_run", "main", "read_message", "write_message"]

FAULT_ENV = "REARRANGE_BENCH_FAULT"
_HEADER = struct.Struct(">Q")


def execute_run(spec) -> dict:
    """Run `spec` in this process; returns its outcome (stats of the path document, progress samples,
    peak memory). Exceptions propagate."""
    from dataclasses import replace

    from rearrange.pipeline import solve
    from rearrange.world import physics_for

    _inject_fault(spec.trial)
    samples: list[tuple] = []

    def on_progress(p) -> None:
        # (time, best distance, nodes, iterations, best cost, arm probabilities): the cost comes with a solution
        arms = getattr(p, "arm_probabilities", None)
        mix = None if arms is None else json.dumps([round(a, 4) for a in arms])
        samples.append((float(p.elapsed), float(p.best_distance), int(p.nodes), int(p.iterations), None, mix))

    physics = replace(physics_for(spec.scene), nthread=spec.physics_threads, **spec.planner.physics())
    shortcut = spec.shortcut()
    solution = solve(spec.scene, spec.options(), physics=physics, progress=on_progress, shortcut=shortcut)
    stats = solution.document["stats"]
    outcome = {
        "solved": bool(solution.solved),
        "claimed": bool(solution.result.solved),  # the planner reached the goal (before verification)
        "stats": stats,
        "progress": samples,
        "memory": peak_memory_mb(),
    }
    if solution.solved:
        _costs(solution, shortcut, stats, samples)
    return outcome


def _costs(solution, shortcut, stats: dict, samples: list) -> None:
    """The first and the final path's cost in `stats` (`cost_before`, `cost_after`, the path's own when it
    was not shortcut), and the best cost over the run's time added to the progress samples: the first
    solution's at its plan time, then each shortcut that lowered it."""
    from rearrange.shortcut import path_cost

    done = solution.shortcut
    if done is None:  # not shortcut: the planner's path is the final one
        kind = shortcut.cost if shortcut else "duration"
        first = final = path_cost(solution.robot, solution.replay, kind)
        stats.update(shortcut_cost=kind, cost_before=first, cost_after=final)
        history: list[tuple[float, float]] = []
    else:
        first, final, history = done.cost_before, done.cost_after, done.history[1:]
    nodes, iterations = int(stats.get("nodes") or 0), int(stats.get("iterations") or 0)
    t0 = float(stats["plan_time"])
    if samples and samples[-1][0] == t0:  # the planner's last sample: the first solution is found then
        samples[-1] = (*samples[-1][:4], first, samples[-1][5])
    else:
        samples.append((t0, 0.0, nodes, iterations, first, None))
    offset = t0 + float(stats.get("verify_time") or 0.0)
    for t, cost in history:
        samples.append((offset + t, 0.0, nodes, iterations, cost, None))
    if done is not None:
        samples.append((offset + done.time, 0.0, nodes, iterations, final, None))


def peak_memory_mb() -> float:
    """Peak resident set size of this process in MB (ru_maxrss is in KB on Linux, bytes on macOS)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


def _inject_fault(trial: int) -> None:
    for item in os.environ.get(FAULT_ENV, "").split(","):
        kind, _, at = item.strip().partition("@")
        if not at or int(at) != trial:
            continue
        if kind == "crash":
            os.kill(os.getpid(), signal.SIGKILL)
        elif kind == "segfault":
            os.kill(os.getpid(), signal.SIGSEGV)
        elif kind == "hang":
            while True:
                time.sleep(3600)
        elif kind == "raise":
            raise RuntimeError(f"fault injected by {FAULT_ENV}")


def write_message(fd: int, obj) -> None:
    """Write one length-prefixed pickle to a file descriptor."""
    data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_HEADER.pack(len(data)) + data)
    while view:
        view = view[os.write(fd, view) :]


def read_message(buffer: bytes):
    """The object in a complete length-prefixed message, or None if `buffer` holds only part of one."""
    if len(buffer) < _HEADER.size:
        return None
    (n,) = _HEADER.unpack_from(buffer)
    if len(buffer) < _HEADER.size + n:
        return None
    return pickle.loads(buffer[_HEADER.size : _HEADER.size + n])


def _exit_with_parent(parent: int) -> None:
    """Exit as soon as `parent` is no longer our parent (it died, even before we got here)."""

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True).start()


def main(argv: list[str] | None = None) -> int:
    """The child's entry point (see the module doc)."""
    argv = sys.argv[1:] if argv is None else argv
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    fd = int(argv[0])
    _exit_with_parent(int(argv[1]) if len(argv) > 1 else os.getppid())
    spec = pickle.load(sys.stdin.buffer)
    try:
        message: tuple[str, object] = ("ok", execute_run(spec))
    except Exception as exc:  # a bug or a bad scene: reported as a crashed run, with the reason
        message = ("error", f"{type(exc).__name__}: {exc}")
    write_message(fd, message)
    os.close(fd)
    return 0


if __name__ == "__main__":
    sys.exit(main())
