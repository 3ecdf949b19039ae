"""`rearrange bench --executor dask` against a real Dask cluster started from the command line (`dask
scheduler` and `dask worker` processes on loopback): a worker killed during a run, the scheduler going
away, and two bench commands writing one database at once. No run may be lost or stored twice."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pytestmark = pytest.mark.skipif(not os.path.isdir("/proc"), reason="finds the runs' processes in /proc")

SRC = str(Path(__file__).resolve().parents[1] / "src")
QUICK = "hybrid:max_iterations=4"
# plans until its time limit (krex-difficult-2 is not solved in 4 s), so a run lasts long enough to be interrupted
SLOW = "robot-centric:max_iterations=100000"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def env(**extra) -> dict:
    """This worktree's package first on the path (for the CLI, the Dask workers and their children)."""
    path = os.pathsep.join(p for p in (SRC, os.environ.get("PYTHONPATH")) if p)
    return {**os.environ, "PYTHONPATH": path, **extra}


def wait_until(condition, timeout: float, what: str, poll: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def stop(proc: subprocess.Popen) -> None:
    """Kill a process started in its own session, with everything it started."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=10)


class Cluster:
    """A `dask scheduler` on 127.0.0.1:PORT and one `dask worker` process (one thread, under its nanny)."""

    def __init__(self, folder: Path, port: int | None = None, scheduler_env: dict | None = None):
        self.folder = folder
        self.port = port or free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.scheduler_env = scheduler_env or {}
        self.scheduler = self.worker = None

    def _start(self, *argv: str, log: str, **extra) -> subprocess.Popen:
        with open(self.folder / log, "ab") as out:
            return subprocess.Popen(
                [sys.executable, "-m", "dask", *argv],
                cwd=self.folder,
                env=env(**extra),
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )

    def start(self) -> Cluster:
        self.scheduler = self._start(
            "scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            str(self.port),
            "--no-dashboard",
            "--dashboard-address",
            "127.0.0.1:0",
            log="scheduler.log",
            **self.scheduler_env,
        )
        self.start_worker()
        return self

    def start_worker(self) -> None:
        self.worker = self._start(
            "worker",
            self.address,
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
            "--dashboard-address",
            "127.0.0.1:0",
            "--local-directory",
            str(self.folder / "dask-worker-space"),
            log="worker.log",
        )
        self.wait_for_workers(1)

    def wait_for_workers(self, n: int, timeout: float = 60.0) -> None:
        def registered() -> bool:
            text = (self.folder / "worker.log").read_text(errors="replace")
            return text.count("Registered to:") >= n

        wait_until(registered, timeout, f"{n} worker registration(s)", poll=0.1)

    def run_children(self) -> list[tuple[int, int]]:
        """(pid, parent pid) of the benchmark runs' child processes under this cluster's worker."""
        found = []
        for entry in os.listdir("/proc"):
            if not entry.isdigit():
                continue
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
                cmdline = Path(f"/proc/{entry}/cmdline").read_bytes()
            except OSError:
                continue
            fields = stat.rsplit(")", 1)[1].split()
            if int(fields[3]) == self.worker.pid and b"rearrange.bench.worker" in cmdline:  # session id
                found.append((int(entry), int(fields[1])))
        return found

    def stop(self) -> None:
        for proc in (self.worker, self.scheduler):
            if proc is not None:
                stop(proc)


@pytest.fixture
def cluster(tmp_path):
    c = Cluster(tmp_path)
    try:
        yield c.start()
    finally:
        c.stop()


def bench_argv(db: Path, address: str, planners: str, trials: int, time_limit: float, scenes="krex-easy-1") -> list:
    return [
        sys.executable,
        "-m",
        "rearrange",
        "bench",
        "--scenes",
        scenes,
        "--planners",
        planners,
        "--trials",
        str(trials),
        "--time-limit",
        str(time_limit),
        "--grace",
        "10",  # room for a slow start on a loaded machine
        "--executor",
        "dask",
        "--scheduler",
        address,
        "--db",
        str(db),
        "--quiet",
    ]


def start_bench(argv, folder) -> subprocess.Popen:
    return subprocess.Popen(
        argv, cwd=folder, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )


def finish(proc: subprocess.Popen, timeout: float) -> tuple[int, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        stop(proc)
        raise
    return proc.returncode, out, err


def rows(db: Path) -> list[tuple]:
    with sqlite3.connect(db) as conn:
        return conn.execute("SELECT experimentid, plannerid, trial, seed, status, killed FROM runs").fetchall()


def stored(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as conn:
            return conn.execute("SELECT count(*) FROM runs").fetchone()[0]
    except sqlite3.OperationalError:  # the schema is not there yet
        return 0


STATUS_TIMEOUT, STATUS_SOLVED, STATUS_CRASH = 4, 6, 7


def kill_worker_during_a_run(cluster: Cluster, db: Path) -> tuple[int, str, str, int]:
    """Run two slow trials; SIGKILL the Dask worker process (not its nanny) while the first one runs.
    Returns the bench's (exit code, stdout, stderr) and the pid of the run's orphaned child."""
    bench = start_bench(bench_argv(db, cluster.address, SLOW, 2, 3.0, "krex-difficult-2"), cluster.folder)
    try:
        child, dask_worker = wait_until(lambda: cluster.run_children()[:1], 60, "a run under the Dask worker")[0]
        assert dask_worker != cluster.worker.pid  # the worker process under the nanny
        os.kill(dask_worker, signal.SIGKILL)
        result = finish(bench, 120)
    finally:
        stop(bench)
    return (*result, child)


def test_a_worker_killed_during_a_run_is_retried_and_the_run_stored_once(cluster, tmp_path):
    db = tmp_path / "killed.db"
    code, out, err, child = kill_worker_during_a_run(cluster, db)
    assert code == 0, err
    assert "2 runs: 0 already stored, 2 run now" in out
    runs = rows(db)
    assert sorted(r[2] for r in runs) == [0, 1]  # each trial once
    assert all(r[4] in (STATUS_TIMEOUT, STATUS_SOLVED) for r in runs)  # retried, not a crash
    assert cluster.worker.poll() is None and "Registered to:" in (tmp_path / "worker.log").read_text()
    wait_until(lambda: not Path(f"/proc/{child}").exists(), 10, "the orphaned run to exit")


def test_a_worker_killed_past_the_allowed_failures_is_a_crash(tmp_path):
    c = Cluster(tmp_path, scheduler_env={"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0"})
    try:
        c.start()
        db = tmp_path / "crash.db"
        code, out, err, _ = kill_worker_during_a_run(c, db)
    finally:
        c.stop()
    assert code == 0, err
    runs = rows(db)
    assert sorted(r[2] for r in runs) == [0, 1]
    assert runs[0][4] == STATUS_CRASH or runs[1][4] == STATUS_CRASH
    with sqlite3.connect(db) as conn:
        notes = [n for (n,) in conn.execute("SELECT note FROM run_notes")]
    assert any("KilledWorker" in n for n in notes), notes


def test_the_scheduler_going_away_is_a_clear_error_and_the_same_command_resumes(tmp_path):
    c = Cluster(tmp_path)
    db = tmp_path / "resume.db"
    argv = bench_argv(db, c.address, QUICK, 4, 20.0)
    try:
        c.start()
        bench = start_bench(argv, tmp_path)
        try:
            wait_until(lambda: stored(db) >= 1, 60, "a stored run")
            stop(c.scheduler)
            code, out, err = finish(bench, 60)
        finally:
            stop(bench)
        assert code == 2, (out, err)
        assert len(err.strip().splitlines()) == 1 and c.address in err and "lost the connection" in err
        assert "run the same command again" in err
        before = rows(db)
        assert 1 <= len(before) < 4 and all(r[4] != STATUS_CRASH for r in before)  # nothing recorded for lost runs
        c.stop()
        c.start()  # the same address again
        code, out, err = finish(start_bench(argv, tmp_path), 120)
    finally:
        c.stop()
    assert code == 0, err
    assert f"{len(before)} already stored, {4 - len(before)} run now" in out
    after = rows(db)
    assert sorted(r[2] for r in after) == [0, 1, 2, 3] and set(before) <= set(after)


def test_two_bench_commands_on_one_database_and_one_cluster_store_every_run_once(cluster, tmp_path):
    db = tmp_path / "shared.db"
    argv = bench_argv(db, cluster.address, QUICK, 2, 20.0)
    benches = [start_bench(argv, tmp_path) for _ in range(2)]
    try:
        results = [finish(b, 180) for b in benches]
    finally:
        for b in benches:
            stop(b)
    for code, _, err in results:
        assert code == 0, err
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    identities = [r[:4] for r in rows(db)]
    assert len(identities) == 2 and len(set(identities)) == 2
    ran = [int(out.split(" run now")[0].rsplit(" ", 1)[1]) for _, out, _ in results]
    assert sum(ran) == 2  # each run stored by exactly one of the two commands
