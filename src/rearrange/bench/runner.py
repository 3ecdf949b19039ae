"""Executors: every run goes to its own child process, so a run that crashes or hangs costs only itself.

A child is `python -m rearrange.bench.worker` (see there) with a pipe for its outcome. The parent waits on
the pipes of at most N children at once and classifies each run:

- the child sent its outcome: EXACT_SOLUTION if the path was found and verified, TIMEOUT if none was found
  within the limit, ABORT if the planner's path failed verification;
- the child sent an error (an exception in the run): CRASH, with the message as the run's note;
- the pipe closed with no outcome (the child died: SIGKILL, segfault, out of memory): CRASH;
- the child outlived `time_limit + grace` seconds: killed with SIGKILL and recorded as TIMEOUT (`killed`).
  On the cpu clock those are seconds of the child's CPU time (read from /proc where there is one), with a
  backstop of `CPU_CLOCK_WALL_FACTOR` times as many wall seconds for a child blocked without using the CPU.

`LocalExecutor` runs children on this machine. `DaskExecutor` sends each run to a Dask `distributed`
cluster through its concurrent.futures executor; the task there (`run_isolated`) again runs the run in a
child process, so crashes and hangs are caught on the worker the same way and never kill a Dask worker.
"""

from __future__ import annotations

import concurrent.futures
import logging
import os
import pickle
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Iterable

from rearrange.bench.spec import BenchError, RunSpec
from rearrange.bench.store import Status
from rearrange.bench.worker import read_message

__all__ = ["DaskExecutor", "LocalExecutor", "default_grace", "make_executor", "run_isolated"]

OnDone = Callable[[RunSpec, dict], None]
CPU_CLOCK_WALL_FACTOR = 10.0
CPU_POLL = 0.1  # s between reads of the CPU time of children on the cpu clock


def cpu_seconds(pid: int) -> float | None:
    """CPU seconds (user + system) that process `pid` has used so far, from /proc; None where there is none."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            after_name = f.read().rsplit(b")", 1)[1].split()  # the name, in parentheses, may hold spaces
    except OSError:
        return None
    return (int(after_name[11]) + int(after_name[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime


def default_grace(time_limit: float) -> float:
    """Seconds a run may take beyond its time limit (start-up, verification) before it is killed."""
    return max(10.0, 0.5 * time_limit)


def _outcome(status: Status, wall_time: float, **extra) -> dict:
    out: dict = {
        "status": status,
        "solved": False,
        "claimed": None,
        "stats": None,
        "progress": [],
        "memory": None,
        "wall_time": wall_time,
        "killed": False,
        "note": None,
    }
    out.update(extra)
    return out


def _describe_exit(returncode: int | None) -> str:
    if returncode is None:
        return "did not exit"
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exited with code {returncode}"


class _Child:
    """One run in a child process, and the bytes of its outcome received so far."""

    def __init__(self, spec: RunSpec, grace: float):
        self.spec = spec
        self.started = time.monotonic()
        self.limit = spec.time_limit + grace
        self.on_cpu = spec.clock == "cpu"
        self.deadline = self.started + self.limit * (CPU_CLOCK_WALL_FACTOR if self.on_cpu else 1.0)
        self.grace = grace
        self._buffer = b""
        self._stderr = tempfile.TemporaryFile()
        read_fd, write_fd = os.pipe()
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "rearrange.bench.worker", str(write_fd), str(os.getpid())],
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=self._stderr,
                pass_fds=(write_fd,),
            )
        except BaseException:
            os.close(read_fd)
            self._stderr.close()
            raise
        finally:
            os.close(write_fd)
        self.fd = read_fd
        os.set_blocking(read_fd, False)
        try:
            assert self.proc.stdin is not None
            self.proc.stdin.write(pickle.dumps(spec, protocol=pickle.HIGHEST_PROTOCOL))
            self.proc.stdin.close()
        except BrokenPipeError:  # it died at once; the closed pipe will say so
            pass

    def readable(self) -> dict | None:
        """Read what the child sent; its outcome once it has finished, else None."""
        try:
            chunk = os.read(self.fd, 1 << 16)
        except BlockingIOError:
            return None
        if chunk:
            self._buffer += chunk
            try:
                message = read_message(self._buffer)
            except Exception as exc:  # a garbled message: treat it like a dead child
                return self._crashed(f"unreadable outcome ({type(exc).__name__})")
            return None if message is None else self._finished(message)
        return self._crashed(None)  # end of file with no (complete) outcome: the child died

    def overdue(self, now: float) -> bool:
        """Whether the child has outlived its time limit and grace (on the run's clock) or its deadline."""
        if now >= self.deadline:
            return True
        if not self.on_cpu:
            return False
        used = cpu_seconds(self.proc.pid)
        return used is not None and used >= self.limit

    def expired(self) -> dict:
        """Kill a child that outlived its deadline."""
        used = cpu_seconds(self.proc.pid) if self.on_cpu else None
        self.kill()
        wall = time.monotonic() - self.started
        spent = f"{wall:.1f} s" if used is None else f"{used:.1f} s of CPU time ({wall:.1f} s)"
        note = f"killed after {spent} (time limit {self.spec.time_limit:g} s + grace {self.grace:g} s)"
        return _outcome(Status.TIMEOUT, wall, killed=True, note=note)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()

    def close(self) -> None:
        os.close(self.fd)
        self._stderr.close()

    def _finished(self, message) -> dict:
        wall = time.monotonic() - self.started
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:  # it said it was done: do not let it linger
            self.kill()
        kind, payload = message
        if kind != "ok":
            return _outcome(Status.CRASH, wall, note=str(payload))
        if payload["solved"]:
            status, note = Status.EXACT_SOLUTION, None
        elif payload["claimed"]:
            status, note = Status.ABORT, f"path failed verification: {payload['stats'].get('verification')}"
        else:
            status, note = Status.TIMEOUT, None
        return _outcome(
            status,
            wall,
            solved=payload["solved"],
            claimed=payload["claimed"],
            stats=payload["stats"],
            progress=payload["progress"],
            memory=payload["memory"],
            note=note,
        )

    def _crashed(self, why: str | None) -> dict:
        wall = time.monotonic() - self.started
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.kill()
        note = f"worker {_describe_exit(self.proc.returncode)}"
        if why:
            note += f": {why}"
        tail = self._stderr_tail()
        if tail:
            note += f"; stderr: {tail}"
        return _outcome(Status.CRASH, wall, note=note)

    def _stderr_tail(self, limit: int = 600) -> str:
        try:
            self._stderr.seek(0, os.SEEK_END)
            size = self._stderr.tell()
            self._stderr.seek(max(0, size - limit))
            text = self._stderr.read().decode("utf-8", "replace")
        except OSError:
            return ""
        return " | ".join(line.strip() for line in text.strip().splitlines() if line.strip())[-limit:]


class LocalExecutor:
    """Runs at most `workers` children at a time on this machine."""

    def __init__(self, workers: int, grace: float | None = None):
        self.workers = max(1, int(workers))
        self.grace = grace

    def __enter__(self) -> LocalExecutor:
        return self

    def __exit__(self, *exc) -> None:
        pass

    def run(self, specs: Iterable[RunSpec], on_done: OnDone, on_tick: Callable[[], None] | None = None) -> None:
        """Run every spec; call `on_done(spec, outcome)` as each finishes (in this thread), `on_tick()` about
        once a second. Children still running when this returns early (an exception, Ctrl-C) are killed."""
        pending = deque(specs)
        alive: dict[int, _Child] = {}
        selector = selectors.DefaultSelector()

        def retire(child: _Child, outcome: dict) -> None:
            selector.unregister(child.fd)
            del alive[child.fd]
            child.close()
            on_done(child.spec, outcome)

        try:
            while pending or alive:
                while pending and len(alive) < self.workers:
                    spec = pending.popleft()
                    child = _Child(spec, default_grace(spec.time_limit) if self.grace is None else self.grace)
                    alive[child.fd] = child
                    selector.register(child.fd, selectors.EVENT_READ, child)
                timeout = min(1.0, max(0.0, min(c.deadline for c in alive.values()) - time.monotonic()))
                if any(c.on_cpu for c in alive.values()):
                    timeout = min(timeout, CPU_POLL)
                for key, _ in selector.select(timeout):
                    child = key.data
                    outcome = child.readable()
                    if outcome is not None:
                        retire(child, outcome)
                now = time.monotonic()
                for child in [c for c in alive.values() if c.overdue(now)]:
                    retire(child, child.expired())
                if on_tick is not None:
                    on_tick()
        finally:
            for child in alive.values():
                child.kill()
                child.close()
            selector.close()


def run_isolated(spec: RunSpec, grace: float | None = None) -> dict:
    """Run one spec in a child process of this process and return its outcome (the Dask task)."""
    outcomes: list[dict] = []
    LocalExecutor(1, grace).run([spec], lambda _, outcome: outcomes.append(outcome))
    return outcomes[0]


def _import_distributed():
    try:
        import distributed
    except ImportError:
        raise BenchError(
            "--executor dask needs the optional dependency dask[distributed] (pip install 'rearrange[dask]')"
        ) from None
    return distributed


class DaskExecutor:
    """Runs through a Dask `distributed` cluster: the one at `scheduler`, else a LocalCluster on loopback
    with `workers` single-threaded worker processes and no dashboard. `open()` (or `with executor:`)
    connects, so a bad scheduler address fails before anything else; `run` opens it if needed."""

    def __init__(self, workers: int, scheduler: str | None = None, grace: float | None = None):
        self.workers = max(1, int(workers))
        self.scheduler = scheduler
        self.grace = grace
        self._client = self._cluster = None
        _import_distributed()  # fail early, before any work, if dask is missing

    def open(self) -> DaskExecutor:
        """Connect to the scheduler, or start the LocalCluster."""
        if self._client is not None:
            return self
        distributed = _import_distributed()
        if self.scheduler:
            try:
                self._client = distributed.Client(self.scheduler, timeout=15)
            except (OSError, TimeoutError, ValueError) as exc:
                raise BenchError(f"--scheduler {self.scheduler}: cannot connect ({exc})") from None
        else:
            self._cluster = distributed.LocalCluster(
                n_workers=self.workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
            )
            self._client = distributed.Client(self._cluster)
        return self

    def close(self) -> None:
        """Disconnect (and stop the LocalCluster, if this executor started one)."""
        client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()

    def __enter__(self) -> DaskExecutor:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def run(self, specs: Iterable[RunSpec], on_done: OnDone, on_tick: Callable[[], None] | None = None) -> None:
        """Like `LocalExecutor.run`. A task whose worker died is retried by Dask on another worker (up to the
        scheduler's `allowed-failures`), then recorded as a CRASH; a task that fails in Dask in another way is
        a CRASH too. If the connection to the scheduler is lost, the runs not finished are not recorded and
        BenchError says so (the same command, run again, resumes)."""
        opened_here = self._client is None
        self.open()
        assert self._client is not None
        executor = self._client.get_executor(pure=False)
        futures: dict[concurrent.futures.Future, tuple[RunSpec, float]] = {}
        try:
            for spec in specs:
                futures[executor.submit(run_isolated, spec, self.grace)] = (spec, time.monotonic())
            while futures:
                done, _ = concurrent.futures.wait(
                    list(futures), timeout=1.0, return_when=concurrent.futures.FIRST_COMPLETED
                )
                lost = 0
                for future in done:
                    spec, started = futures.pop(future)
                    if future.cancelled():  # only the client cancels, when it loses the scheduler
                        lost += 1
                        continue
                    try:
                        outcome = future.result()
                    except Exception as exc:
                        outcome = _outcome(
                            Status.CRASH,
                            time.monotonic() - started,
                            note=f"dask task failed: {type(exc).__name__}: {exc}",
                        )
                    on_done(spec, outcome)
                if lost:
                    # the client's own logging of its failed clean-up would bury the one-line error below
                    logging.getLogger("distributed.client").setLevel(logging.CRITICAL)
                    raise BenchError(
                        f"--scheduler {self.scheduler or '(local cluster)'}: lost the connection to the Dask "
                        f"scheduler; {lost + len(futures)} runs not finished were not stored (run the same command "
                        "again to resume)"
                    )
                if on_tick is not None:
                    on_tick()
        finally:
            executor.shutdown(wait=False)
            if opened_here:
                self.close()


def make_executor(kind: str, workers: int | None = None, scheduler: str | None = None, grace: float | None = None):
    """The executor for `--executor` local or dask (`workers` defaults to the number of CPUs)."""
    workers = workers or os.cpu_count() or 1
    if kind == "local":
        if scheduler:
            raise BenchError("--scheduler needs --executor dask")
        return LocalExecutor(workers, grace)
    if kind == "dask":
        return DaskExecutor(workers, scheduler, grace)
    raise BenchError(f"--executor: unknown executor {kind!r} (known: local, dask)")
