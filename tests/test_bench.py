"""The benchmark harness: planner specs and seeds, the Planner Arena schema, isolation of crashing and
hanging runs, resume after a kill, the Dask executor, the report's statistics, and refused databases."""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as scipy_stats

from conftest import krex_scene, run_cli, scene_toml
from rearrange.bench.benchmark import BenchmarkRequest, run_benchmark
from rearrange.bench.runner import LocalExecutor
from rearrange.bench.spec import (
    BenchError,
    PlannerSpec,
    parse_planner_spec,
    parse_planner_specs,
    reproduce_command,
    resolve_scenes,
    run_seed,
    scene_group,
)
from rearrange.bench.stats import censored_time, compare_times, format_p, success_curve, success_rate
from rearrange.bench.store import Status, Store
from rearrange.loader import load_scene

# Column lists of OMPL's benchmark database, as created by OMPL's scripts/ompl_benchmark_statistics.py and
# read by Planner Arena (plannerarena/database.py: runs.columns[3:] are the attributes, experiments.columns[12:]
# the problem parameters, progress.columns[2:] the progress attributes).
OMPL_EXPERIMENTS = [
    "id",
    "name",
    "totaltime",
    "timelimit",
    "memorylimit",
    "runcount",
    "version",
    "hostname",
    "cpuinfo",
    "date",
    "seed",
    "setup",
]
OMPL_PLANNER_CONFIGS = ["id", "name", "settings"]
OMPL_ENUMS = ["name", "value", "description"]
OMPL_RUNS_PREFIX = ["id", "experimentid", "plannerid"]
OMPL_PROGRESS_PREFIX = ["runid", "time"]
# ompl::base::PlannerStatus::StatusType, in order.
OMPL_STATUS = [
    "UNKNOWN",
    "INVALID_START",
    "INVALID_GOAL",
    "UNRECOGNIZED_GOAL_TYPE",
    "TIMEOUT",
    "APPROXIMATE_SOLUTION",
    "EXACT_SOLUTION",
    "CRASH",
    "ABORT",
    "INFEASIBLE",
]

QUICK = "hybrid:max_iterations=4"  # a few extensions: quick, and the same result however loaded the machine is


cli = run_cli


def columns(conn, table):
    return [(r[1], r[2]) for r in conn.execute(f"PRAGMA table_info({table})")]


def run_rows(db, keys=("trial", "seed", "status", "solved", "iterations")):
    with sqlite3.connect(db) as conn:
        return sorted(conn.execute(f"SELECT {', '.join(keys)} FROM runs").fetchall())


@pytest.fixture(scope="module")
def scene():
    return resolve_scenes(["krex-easy-1"])[0]


@pytest.fixture(scope="module")
def small_db(tmp_path_factory, scene):
    """Two quick runs of krex-easy-1 through the process pool."""
    db = tmp_path_factory.mktemp("bench") / "small.db"
    request = BenchmarkRequest((scene,), (parse_planner_spec(QUICK),), trials=2, time_limit=20.0, seed=0)
    summary = run_benchmark(request, db, LocalExecutor(2))
    assert summary.ran == 2
    return db, request


# --- specs and seeds ------------------------------------------------------------------------------------


def test_planner_specs_are_canonical_and_bad_ones_name_the_spec():
    spec = parse_planner_spec("hybrid:p_rand=0.30, k=5")
    assert spec.name == "hybrid:k=5,p_rand=0.3"
    assert spec.options(seed=7, time_limit=3.0).p_rand == 0.3 and spec.options(7, 3.0).k == 5
    assert spec.options(7, 3.0).seed == 7 and spec.options(7, 3.0).time_limit == 3.0
    assert parse_planner_spec("object-centric").name == "object-centric"
    assert [s.name for s in parse_planner_specs("hybrid:p_rand=0.3,k=5,robot-centric,hybrid")] == [
        "hybrid:k=5,p_rand=0.3",
        "robot-centric",
        "hybrid",
    ]
    for bad, why in [
        ("hybrid:p_rand=2", "p_rand must be a number in [0, 1]"),
        ("hybrid:k=0", "k must be"),
        ("hybrid:k=2.5", "k must be"),
        ("astar", "unknown planner"),
        ("hybrid:zz=1", "unknown key"),
        ("hybrid:p_rand", "not key=value"),
        ("hybrid:k=1,k=2", "given twice"),
        ("hybrid:", "nothing"),
    ]:
        with pytest.raises(BenchError, match=re.escape(why)) as err:
            parse_planner_spec(bad)
        assert repr(bad) in str(err.value) and "\n" not in str(err.value)


def test_run_seeds_are_stable_and_distinct():
    assert run_seed(0, "krex-easy-1", "hybrid", 0) == 1398388641  # SHA-256 based: the same on every machine
    # ... and in a fresh interpreter with another hash seed
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "from rearrange.bench.spec import run_seed; print(run_seed(0, 'krex-easy-1', 'hybrid', 0))",
        ],
        env={**os.environ, "PYTHONHASHSEED": "123"},
        capture_output=True,
        text=True,
        check=True,
    )
    assert int(out.stdout) == 1398388641
    seeds = {
        run_seed(s, sc, p, t)
        for s in (0, 1)
        for sc in ("a", "b")
        for p in ("hybrid", "robot-centric")
        for t in range(5)
    }
    assert len(seeds) == 40 and all(0 <= x < 2**31 for x in seeds)


def test_scene_selection_and_groups():
    names = [s.name for s in resolve_scenes(["krex-easy-*", "krex-easy-1"])]
    assert names[:1] == ["krex-easy-1"] and len(names) == len(set(names)) >= 3
    with pytest.raises(BenchError, match="matches no scene"):
        resolve_scenes(["no-such-*"])
    assert scene_group("x", ["difficult", "wall"]) == "difficult"
    assert scene_group("krex-easy-9", []) == "easy" and scene_group("plain", ["wall"]) == "all"


def test_a_stored_run_repeats_alone_with_rearrange_plan(small_db, capsys, tmp_path):
    db, _ = small_db
    with Store.open(db, readonly=True) as store:
        run = store.runs()[1]
    command = reproduce_command(run["setup"]["source"], run["planner"], run["seed"], run["timelimit"])
    argv = command.split()[1:] + ["--out", str(tmp_path / "p.json"), "--quiet"]
    assert argv[:2] == ["plan", "krex-easy-1"] and "--max-iterations" in argv
    code, _, _ = cli(capsys, *argv)
    stats = json.loads((tmp_path / "p.json").read_text())["stats"]
    assert code == (0 if run["solved"] else 1)
    assert stats["iterations"] == run["iterations"] and stats["nodes"] == run["graph_states"]


# --- the database -----------------------------------------------------------------------------------------


def test_database_has_the_planner_arena_schema(small_db):
    db, request = small_db
    with sqlite3.connect(db) as conn:
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        assert {"experiments", "plannerConfigs", "runs", "progress", "enums"} <= tables
        assert [c for c, _ in columns(conn, "experiments")] == OMPL_EXPERIMENTS  # no parameter columns
        assert [c for c, _ in columns(conn, "plannerConfigs")] == OMPL_PLANNER_CONFIGS
        assert [c for c, _ in columns(conn, "enums")] == OMPL_ENUMS
        runs = dict(columns(conn, "runs"))
        assert [c for c, _ in columns(conn, "runs")][:3] == OMPL_RUNS_PREFIX
        assert [c for c, _ in columns(conn, "progress")][:2] == OMPL_PROGRESS_PREFIX
        assert runs["time"] == "REAL" and runs["solved"] == "BOOLEAN" and runs["status"] == "ENUM"
        for name in (
            "graph_states",
            "iterations",
            "propagations",
            "physics_time",
            "physics_steps",
            "physics_share",
            "random_actions",
            "primitive_actions",
            "ends_in_primitive",
            "path_duration",
            "best_distance",
            "seed",
            "scene",
            "trial",
            "memory",
        ):
            assert name in runs, name
        assert {"best_distance", "graph_states"} <= {c for c, _ in columns(conn, "progress")}
        enums = conn.execute("SELECT value, description FROM enums WHERE name = 'status' ORDER BY value").fetchall()
        assert [v for v, _ in enums] == list(range(len(OMPL_STATUS)))
        assert [s.name for s in Status] == OMPL_STATUS
        exp = conn.execute("SELECT name, timelimit, runcount, version, seed, setup FROM experiments").fetchall()
        assert len(exp) == 1 and exp[0][:3] == ("krex-easy-1", 20.0, 2) and exp[0][3].startswith("rearrange ")
        assert json.loads(exp[0][5])["tags"] == ["easy"] and json.loads(exp[0][5])["group"] == "easy"
        planner, settings = conn.execute("SELECT name, settings FROM plannerConfigs").fetchone()
        assert planner == QUICK and json.loads(settings)["max_iterations"] == 4
        rows = conn.execute("SELECT trial, seed, status, solved, time, memory, graph_states FROM runs").fetchall()
        for trial, seed, status, solved, t, memory, nodes in rows:
            assert seed == run_seed(0, "krex-easy-1", QUICK, trial)
            assert status == (Status.EXACT_SOLUTION if solved else Status.TIMEOUT) and t > 0 and memory > 10
        assert conn.execute("SELECT count(*) FROM progress").fetchone()[0] >= 2
        assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def bench_argv(db, trials: int, *options: str) -> list[str]:
    """The command line of a quiet bench of krex-easy-1 with the QUICK planner, 20 s a run, into `db`."""
    head = [sys.executable, "-m", "rearrange", "bench", "--scenes", "krex-easy-1", "--planners", QUICK]
    return head + ["--trials", str(trials), "--time-limit", "20", *options, "--db", str(db), "--quiet"]


def start_bench(argv: list[str], cwd, stderr=subprocess.DEVNULL, **popen) -> subprocess.Popen:
    """Start a bench in a session of its own (its workers in its process group), its output discarded."""
    return subprocess.Popen(argv, cwd=cwd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=stderr, **popen)


@pytest.mark.parametrize("stop", ["SIGKILL", "SIGINT"])
def test_resume_after_a_kill_loses_and_duplicates_nothing(tmp_path, stop):
    TRIALS = 5
    db = tmp_path / "resume.db"
    argv = bench_argv(db, TRIALS, "--workers", "1")

    problems = []  # why reading the database failed, for the message of a failure

    def stored() -> int:
        # a read-write connection: a read-only one cannot open a WAL database whose -shm file is not there
        if not db.exists():
            return 0
        try:
            with contextlib.closing(sqlite3.connect(db, timeout=0.1)) as conn:
                return conn.execute("SELECT count(*) FROM runs").fetchone()[0]
        except sqlite3.Error as exc:  # no schema yet, or busy for a moment
            problems.append(str(exc))
            return 0

    def ctrl_c_as_in_a_terminal() -> None:
        # A child inherits blocked and ignored signals; the test process may have SIGINT blocked or ignored
        # by a library loaded earlier in the suite. In a terminal, Ctrl-C reaches the bench: make it so here.
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    def stop_after_the_first_run() -> tuple[int, str]:
        """Start the bench, stop it once a run is stored; its exit code and stderr."""
        with open(tmp_path / "first.err", "w+") as err:
            first = start_bench(argv, tmp_path, stderr=err, preexec_fn=ctrl_c_as_in_a_terminal)
            try:
                deadline = time.monotonic() + 240
                while time.monotonic() < deadline and first.poll() is None and stored() < 1:
                    time.sleep(0.05)
                if stop == "SIGKILL":
                    os.killpg(first.pid, signal.SIGKILL)  # the bench and its worker processes, at once
                else:
                    os.kill(first.pid, signal.SIGINT)  # Ctrl-C: the bench stops its workers and exits 130
            finally:
                code = first.wait(timeout=120)
            err.seek(0)
            return code, err.read()

    # Each run is a new worker process (seconds, more on a loaded machine), so the bench is stopped while it
    # still has runs to do: the test waits for the first stored run, not for a fixed time. On a heavily
    # loaded machine the bench can still finish every run before the signal lands; such an attempt shows
    # nothing, and is made again on a new database.
    for _ in range(3):
        code, err = stop_after_the_first_run()
        if not (code == 0 and stored() == TRIALS):
            break
        for suffix in ("", "-wal", "-shm"):
            Path(f"{db}{suffix}").unlink(missing_ok=True)
    status = [line for line in Path("/proc/self/status").read_text().splitlines() if line.startswith("Sig")]
    assert code == (-signal.SIGKILL if stop == "SIGKILL" else 130), f"{err} (reads: {sorted(set(problems))}; {status})"
    with sqlite3.connect(db) as conn:
        before = conn.execute("SELECT * FROM runs ORDER BY id").fetchall()
    assert 1 <= len(before) < TRIALS
    second = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert second.returncode == 0, second.stderr
    assert f"{len(before)} already stored, {TRIALS - len(before)} run now" in second.stdout
    with sqlite3.connect(db) as conn:
        after = conn.execute("SELECT * FROM runs ORDER BY id").fetchall()
        trials = [r[0] for r in conn.execute("SELECT trial FROM runs")]
    assert sorted(trials) == list(range(TRIALS))
    assert after[: len(before)] == before  # the runs stored before the kill are untouched


def group_workers(pgid):
    """Pids of the bench worker processes in a process group (from /proc)."""
    pids = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = open(f"/proc/{entry}/stat").read()
            cmdline = open(f"/proc/{entry}/cmdline", "rb").read()
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[2]) == pgid and b"rearrange.bench.worker" in cmdline:
            pids.append(int(entry))
    return pids


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc")
def test_workers_exit_when_the_bench_dies(tmp_path):
    argv = bench_argv(tmp_path / "o.db", 1)
    bench = start_bench(argv, tmp_path, env={**os.environ, "REARRANGE_BENCH_FAULT": "hang@0"})
    try:
        deadline = time.monotonic() + 30
        while not group_workers(bench.pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert group_workers(bench.pid), "no worker started"
        bench.kill()  # the bench alone; its hanging worker must notice and exit by itself
        bench.wait()
        deadline = time.monotonic() + 15
        while group_workers(bench.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not group_workers(bench.pid)
    finally:
        try:
            os.killpg(bench.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_crashing_and_hanging_runs_are_recorded_and_the_rest_complete(tmp_path, scene, monkeypatch):
    monkeypatch.setenv("REARRANGE_BENCH_FAULT", "crash@1,hang@2,raise@3,segfault@4")
    db = tmp_path / "faults.db"
    request = BenchmarkRequest((scene,), (parse_planner_spec(QUICK),), trials=5, time_limit=1.0, seed=0)
    t0 = time.monotonic()
    # 12 s of grace: room for a worker's start on a loaded machine (imports alone take seconds there)
    summary = run_benchmark(request, db, LocalExecutor(3, grace=12.0))
    assert summary.ran == 5 and time.monotonic() - t0 < 90
    with Store.open(db, readonly=True) as store:
        runs = {r["trial"]: r for r in store.runs()}
    assert runs[0]["status_name"] in ("EXACT_SOLUTION", "TIMEOUT") and not runs[0]["killed"]
    assert runs[0]["iterations"] is not None
    assert runs[1]["status_name"] == "CRASH" and "SIGKILL" in runs[1]["note"] and not runs[1]["killed"]
    assert runs[2]["status_name"] == "TIMEOUT" and runs[2]["killed"] and runs[2]["solved"] == 0
    assert 13.0 <= runs[2]["wall_time"] < 40  # killed at time limit + grace
    assert runs[3]["status_name"] == "CRASH" and "RuntimeError" in runs[3]["note"]
    assert runs[4]["status_name"] == "CRASH" and "SIGSEGV" in runs[4]["note"]


def test_dask_local_cluster_gives_the_same_runs_as_the_process_pool(small_db, tmp_path):
    pytest.importorskip("distributed")
    from rearrange.bench.runner import DaskExecutor

    db, request = small_db
    dask_db = tmp_path / "dask.db"
    summary = run_benchmark(request, dask_db, DaskExecutor(2))
    assert summary.ran == 2
    assert run_rows(dask_db) == run_rows(db)


def test_dask_executor_without_dask_is_a_one_line_error(tmp_path):
    code = (
        "import sys; sys.modules['distributed'] = None; from rearrange.cli import main; "
        "sys.exit(main(['bench', '--scenes', 'krex-easy-1', '--db', 'x.db', '--executor', 'dask']))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 2 and "dask[distributed]" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.db").exists()


def test_bench_cli_bad_input_exits_2(tmp_path, capsys):
    db = str(tmp_path / "x.db")
    code, _, err = cli(capsys, "bench", "--scenes", "krex-easy-1", "--planners", "hybrid:p_rand=7", "--db", db)
    assert code == 2 and "'hybrid:p_rand=7'" in err and len(err.strip().splitlines()) == 1
    code, _, err = cli(capsys, "bench", "--scenes", "krex-easy-1", "--db", db, "--scheduler", "tcp://127.0.0.1:1")
    assert code == 2 and "--executor dask" in err
    code, _, err = cli(capsys, "bench", "--scenes", "krex-easy-1", "--db", db, "--trials", "0")
    assert code == 2 and "--trials" in err
    assert not os.path.exists(db)


def test_resume_accepts_a_reworded_scene_and_refuses_a_changed_problem(tmp_path, capsys):
    scene = tmp_path / "open.toml"
    base = scene_toml(krex_scene(name="open", description="a box ahead"))
    db = tmp_path / "r.db"

    def bench(text, trials):
        scene.write_text(text)
        argv = ["--scenes", str(scene), "--planners", QUICK, "--db", str(db), "--experiment", "e"]
        return cli(capsys, "bench", *argv, "--trials", str(trials), "--time-limit", "5")

    assert bench(base, 1)[0] == 0
    # the problem's hash as databases of earlier versions stored it for this problem (krex-easy-1's), so that
    # their studies resume
    assert load_scene(scene).problem_sha256 == "7baba9fd1106eae25d8615860bee1c1c2b93833f4fc3a505b188b1283294afd4"
    # new words, and the default distribution stated outright: the same problem, so the runs resume
    default_uncertainty = (
        "[uncertainty]\nobject_position = 0.01\nobject_yaw = 0.035\nmass = 0.2\nfriction = 0.2\nactuation = 0.05\n"
    )
    reworded = base.replace("a box ahead", "one push") + default_uncertainty
    assert bench(reworded, 2)[0] == 0
    for changed in (
        base.replace("pose = [6.0, 5.0, 0.0]", "pose = [6.5, 5.0, 0.0]"),
        base + "[uncertainty]\nmass = 0.5\n",
    ):
        code, _, err = bench(changed, 3)
        assert code == 2 and "scene file has changed" in err and len(err.strip().splitlines()) == 1
    with contextlib.closing(sqlite3.connect(db)) as conn:
        assert conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 2


def test_a_study_on_the_cpu_clock_resumes_only_on_that_clock_and_says_so(tmp_path, capsys):
    db = str(tmp_path / "cpu.db")
    argv = ["bench", "--scenes", "krex-easy-1", "--planners", QUICK, "--db", db, "--time-limit", "5", "--quiet"]
    assert cli(capsys, *argv, "--trials", "1", "--clock", "cpu")[0] == 0
    code, _, err = cli(capsys, *argv, "--trials", "2")  # the wall clock, the default
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "timed on the cpu clock" in err and "--clock cpu" in err
    assert cli(capsys, *argv, "--trials", "2", "--clock", "cpu")[0] == 0
    with contextlib.closing(sqlite3.connect(db)) as conn:
        assert conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 2
    assert cli(capsys, "report", db, "--out", str(tmp_path / "rep"))[0] == 0
    assert "Times are CPU seconds" in (tmp_path / "rep" / "report.md").read_text()
    assert reproduce_command("krex-easy-1", "hybrid", 7, 60.0, "cpu").endswith("--time-limit 60 --clock cpu")


def test_on_the_cpu_clock_a_run_is_killed_once_its_cpu_time_passes_the_limit_and_grace():
    from rearrange.bench.runner import run_isolated
    from rearrange.bench.spec import RunSpec

    # starting a worker (the interpreter, numpy, MuJoCo, the model) alone costs far more than 0.2 s of CPU
    spec = RunSpec(resolve_scenes(["krex-easy-1"])[0], "e", parse_planner_spec(QUICK), 0, 0, 0.1, 1, "cpu")
    outcome = run_isolated(spec, grace=0.1)
    assert outcome["killed"] and Status(outcome["status"]) is Status.TIMEOUT, outcome["note"]
    assert re.search(r"killed after [0-9.]+ s of CPU time", outcome["note"])
    assert float(re.search(r"after ([0-9.]+) s of CPU", outcome["note"]).group(1)) >= 0.2


def test_cpu_seconds_count_work_and_not_sleep():
    from rearrange.bench.runner import cpu_seconds

    before = cpu_seconds(os.getpid())
    if before is None:
        pytest.skip("no /proc on this system")
    time.sleep(0.3)
    slept = cpu_seconds(os.getpid())
    t0 = time.process_time()
    while time.process_time() - t0 < 0.3:
        pass
    worked = cpu_seconds(os.getpid())
    assert slept - before < 0.1 and 0.2 < worked - slept < 0.6


@pytest.mark.parametrize("kind", ["text", "foreign-sqlite", "garbled-sqlite"])
def test_a_corrupt_or_foreign_database_is_refused_and_left_unchanged(tmp_path, capsys, kind):
    db = tmp_path / "results.db"
    if kind == "text":
        db.write_text("time,solved\n1.0,1\n")
    elif kind == "foreign-sqlite":
        with sqlite3.connect(db) as conn:
            conn.execute("CREATE TABLE runs (id INTEGER PRIMARY KEY, time REAL)")
            conn.execute("INSERT INTO runs (time) VALUES (1.5)")
        conn.close()
    else:
        db.write_bytes(b"SQLite format 3\x00" + bytes(range(256)) * 8)
    before = db.read_bytes()
    listing = sorted(os.listdir(tmp_path))
    for argv in (
        ["bench", "--scenes", "krex-easy-1", "--planners", QUICK, "--trials", "1", "--db", str(db)],
        ["report", str(db), "--out", str(tmp_path / "rep")],
        ["experiment", "p-rand", "krex-easy-1", "--trials", "1", "--db", str(db), "--out", str(tmp_path / "pr")],
    ):
        code, out, err = cli(capsys, *argv)
        assert code == 2, (argv, out, err)
        assert str(db) in err and len(err.strip().splitlines()) == 1
    assert db.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == listing


# --- statistics and the report ----------------------------------------------------------------------------


def test_statistics_match_scipy_and_the_censoring_rule():
    assert censored_time(3.2, True, 10.0) == 3.2
    assert censored_time(3.2, False, 10.0) == 10.0  # unsolved: the time limit
    assert censored_time(10.4, True, 10.0) == 10.0  # solved by the extension that crossed the limit
    assert censored_time(None, False, 10.0) == 10.0
    rng = np.random.default_rng(3)
    data = {
        "hybrid": rng.gamma(2.0, 2.0, 30),
        "object-centric": rng.gamma(2.0, 2.2, 25),
        "robot-centric": rng.gamma(4.0, 3.0, 28),
    }
    result = compare_times(data)
    anova = scipy_stats.f_oneway(*data.values())
    tukey = scipy_stats.tukey_hsd(*data.values())
    assert math.isclose(result.f, anova.statistic) and math.isclose(result.p, anova.pvalue)
    names = list(data)
    for i in range(3):
        for j in range(i + 1, 3):
            assert math.isclose(result.pairs[(names[i], names[j])], tukey.pvalue[i, j])
            difference = data[names[i]].mean() - data[names[j]].mean()
            assert math.isclose(result.mean_differences[(names[i], names[j])], difference)
    assert compare_times({"a": [1.0, 1.0], "b": [1.0, 1.0]}).p is None  # all censored: no test
    assert compare_times({"a": [1.0, 2.0], "b": [3.0]}).note.startswith("left out")
    xs, ys = success_curve([2.0, 1.0, 12.0], n_runs=4, limit=10.0)
    assert list(xs) == [0.0, 1.0, 2.0, 10.0, 10.0] and list(ys) == [0.0, 0.25, 0.5, 0.75, 0.75]
    assert success_rate([2.0, 1.0], 4, 1.5) == 0.25
    assert format_p(0.29712) == "0.2971" and format_p(1e-7) == "< 0.0001" and format_p(None) == "n/a"


SYNTHETIC_SCENES = (("krex-easy-1", ["easy"]), ("krex-easy-2", ["easy"]), ("krex-difficult-1", ["difficult"]))


def synthetic_db(path, scenes=SYNTHETIC_SCENES):
    """By default two easy scenes and one difficult one; three planners, 12 runs each, written with the store
    API. Returns each scene group's censored plan times per planner."""
    rng = np.random.default_rng(0)
    limit = 60.0
    censored: dict[str, dict[str, list[float]]] = defaultdict(dict)
    with Store.open(path) as store:
        planners = {
            name: store.planner(name, PlannerSpec(name).settings())
            for name in ("hybrid", "object-centric", "robot-centric")
        }
        for scene, tags in scenes:
            group = scene_group(scene, tags)
            exp = store.experiment(
                scene, limit, 0, 12, {"scene": scene, "tags": tags, "group": group, "source": scene, "sha256": "0" * 64}
            )
            scale = {"hybrid": 5.0, "object-centric": 8.0 if group == "easy" else 40.0, "robot-centric": 30.0}
            for name, pid in planners.items():
                for trial in range(12):
                    t = float(rng.exponential(scale[name]))
                    solved = t < limit
                    ends = bool(rng.random() < 0.9) if name != "robot-centric" else False
                    outcome = {
                        "status": Status.EXACT_SOLUTION if solved else Status.TIMEOUT,
                        "solved": solved,
                        "claimed": solved,
                        "wall_time": min(t, limit) + 0.5,
                        "memory": 100.0,
                        "progress": [],
                        "stats": {
                            "plan_time": min(t, limit + 0.1),
                            "iterations": 10,
                            "nodes": 11,
                            "candidates": 100,
                            "random_actions": 1,
                            "primitive_actions": 2,
                            "ends_in_primitive": ends,
                            "path_duration": 12.0,
                            "best_distance": 0.0,
                        },
                    }
                    store.add_run(exp, pid, scene, trial, run_seed(0, scene, name, trial), outcome)
                    censored[group].setdefault(name, []).append(censored_time(min(t, limit + 0.1), solved, limit))
    return censored


def test_report_has_figures_tables_and_the_p_values(tmp_path, capsys):
    db = tmp_path / "synthetic.db"
    censored = synthetic_db(db)
    code, out, err = cli(capsys, "report", str(db), "--out", str(tmp_path / "report"))
    assert code == 0, err
    report = (tmp_path / "report" / "report.md").read_text()
    for group in ("easy", "difficult"):
        png = tmp_path / "report" / f"success_{group}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f"]({png.name})" in report
        samples = list(censored[group].values())
        assert format_p(scipy_stats.f_oneway(*samples).pvalue) in report
        tukey = scipy_stats.tukey_hsd(*samples).pvalue
        for i, j in ((0, 1), (0, 2), (1, 2)):
            assert format_p(tukey[i, j]) in report
    assert "censored" in report.lower() and "89.2%" in report and "end in a primitive" in report
    assert "| krex-difficult-1 | hybrid |" in report
    assert not [p for p in os.listdir(tmp_path / "report") if p.startswith(".")]  # no temporary files left


def test_a_report_names_the_untagged_scenes_other_beside_tagged_groups_and_all_when_alone(tmp_path, capsys):
    mixed, alone = tmp_path / "mixed.db", tmp_path / "alone.db"
    synthetic_db(mixed, SYNTHETIC_SCENES + (("krex-turn-1", ["turn"]),))
    synthetic_db(alone, (("krex-turn-1", ["turn"]),))
    for db in (mixed, alone):
        code, _, err = cli(capsys, "report", str(db), "--out", str(tmp_path / db.stem))
        assert code == 0, err
    report = (tmp_path / "mixed" / "report.md").read_text()
    headings = [line for line in report.splitlines() if line.startswith("## ") and line.endswith(" scenes")]
    assert headings == ["## Easy scenes", "## Difficult scenes", "## Other scenes"]
    other = report[report.index("## Other scenes") :]
    assert other.splitlines()[2] == "Scenes: krex-turn-1; time limit 60 s."
    assert (tmp_path / "mixed" / "success_other.png").exists() and "Other scenes:" in report
    assert report.count("All scenes:") == 1  # the primitive table over every scene
    report = (tmp_path / "alone" / "report.md").read_text()
    assert "## All scenes" in report and "Other scenes" not in report


def test_report_of_a_missing_database_is_bad_input(tmp_path, capsys):
    code, _, err = cli(capsys, "report", str(tmp_path / "none.db"), "--out", str(tmp_path / "r"))
    assert code == 2 and "no such database" in err and not (tmp_path / "none.db").exists()


# --- the paper's parameter studies ------------------------------------------------------------------------


def test_extension_distance_experiment_writes_csv_and_png(tmp_path, capsys):
    code, _, err = cli(
        capsys,
        "experiment",
        "extension-distance",
        "krex-easy-1",
        "--k",
        "1,3",
        "--pairs",
        "4",
        "--tree-size",
        "4",
        "--out",
        str(tmp_path / "ext"),
        "--quiet",
    )
    assert code == 0, err
    rows = (tmp_path / "ext" / "extension_distance.csv").read_text().splitlines()
    assert rows[0].startswith("k,action,mean_distance,std_error,pairs")
    kinds = [(r.split(",")[0], r.split(",")[1]) for r in rows[1:]]
    assert kinds == [("1", "random"), ("3", "random"), ("1", "primitive"), ("3", "primitive")]
    for r in rows[1:]:
        k, _, mean, _, pairs = r.split(",")[:5]
        assert float(mean) > 0 and pairs == "4"
    # best of 3 is never worse than best of its first 1, pair by pair
    pairs = (tmp_path / "ext" / "extension_distance_pairs.csv").read_text().splitlines()[1:]
    by = {(int(p.split(",")[0]), int(p.split(",")[1])): [float(x) for x in p.split(",")[3:5]] for p in pairs}
    assert all(by[(i, 3)][0] <= by[(i, 1)][0] and by[(i, 3)][1] <= by[(i, 1)][1] for i in range(4))
    assert (tmp_path / "ext" / "extension_distance.png").stat().st_size > 1000
    code, _, err = cli(capsys, "experiment", "extension-distance", "krex-easy-1", "--k", "1,x", "--out", str(tmp_path))
    assert code == 2 and "--k" in err


def test_p_rand_experiment_runs_through_the_bench_machinery(tmp_path, capsys):
    db = tmp_path / "prand.db"
    argv = [
        "experiment",
        "p-rand",
        "krex-easy-1",
        "--values",
        "0,1",
        "--trials",
        "1",
        "--time-limit",
        "0.5",
        "--workers",
        "2",
        "--db",
        str(db),
        "--out",
        str(tmp_path / "pr"),
        "--quiet",
    ]
    code, _, err = cli(capsys, *argv)
    assert code == 0, err
    rows = (tmp_path / "pr" / "p_rand.csv").read_text().splitlines()
    assert rows[0] == "scene,p_rand,runs,solved,success_rate,time_limit,interval_low,interval_high"
    assert [r.split(",")[:3] for r in rows[1:]] == [["krex-easy-1", "0.0", "1"], ["krex-easy-1", "1.0", "1"]]
    # The 95% Wilson interval of one run: 1/1 -> [0.2065, 1], 0/1 -> [0, 0.7935] (z = 1.96, by hand).
    for row in rows[1:]:
        solved, low, high = int(row.split(",")[3]), *map(float, row.split(",")[6:8])
        assert (
            (low, high) == (pytest.approx(0.2065, abs=1e-4), 1.0) if solved else (0.0, pytest.approx(0.7935, abs=1e-4))
        )
    assert (tmp_path / "pr" / "p_rand.png").stat().st_size > 1000
    with sqlite3.connect(db) as conn:
        assert sorted(r[0] for r in conn.execute("SELECT name FROM plannerConfigs")) == [
            "hybrid:p_rand=0",
            "hybrid:p_rand=1",
        ]
        assert conn.execute("SELECT name FROM experiments").fetchall() == [("p-rand/krex-easy-1",)]


def test_p_rand_experiment_with_the_paper_preset_runs_its_algorithm(tmp_path, capsys):
    db = tmp_path / "prand.db"
    argv = ["experiment", "p-rand", "krex-easy-1", "--values", "0.25", "--preset", "paper", "--trials", "1"]
    argv += ["--time-limit", "3", "--clock", "cpu", "--workers", "1", "--db", str(db), "--out", str(tmp_path / "pr")]
    code, _, err = cli(capsys, *argv, "--quiet")
    assert code == 0, err
    with sqlite3.connect(db) as conn:
        assert [r[0] for r in conn.execute("SELECT name FROM plannerConfigs")] == ["hybrid:p_rand=0.25,preset=paper"]
        seed, nodes, iterations = conn.execute("SELECT seed, graph_states, iterations FROM runs").fetchone()
    # The paper's Algorithm 3 adds at most one node per extension (only the nearest candidate joins the
    # tree); our default keeps every valid candidate, several per extension.
    assert iterations >= 10 and nodes <= iterations + 1
    # The run `bench` makes of the same spec and label has the same seed.
    bench_db = tmp_path / "bench.db"
    code, _, err = cli(
        capsys, "bench", "--scenes", "krex-easy-1", "--planners", "hybrid:preset=paper,p_rand=0.25", "--trials", "1",
        "--time-limit", "0.2", "--clock", "cpu", "--workers", "1", "--experiment", "p-rand", "--db", str(bench_db),
        "--quiet",
    )  # fmt: skip
    assert code == 0, err
    with sqlite3.connect(bench_db) as conn:
        assert conn.execute("SELECT seed FROM runs").fetchone() == (seed,)


# --- determinism and concurrency --------------------------------------------------------------------

DETERMINISTIC = (
    "trial",
    "seed",
    "status",
    "solved",
    "iterations",
    "graph_states",
    "propagations",
    "physics_steps",
    "best_distance",
)


def test_one_worker_and_two_workers_give_identical_runs(tmp_path, capsys):
    args = [
        "bench",
        "--scenes",
        "krex-easy-2,krex-easy-3",
        "--planners",
        f"{QUICK},robot-centric:max_iterations=6",
        "--trials",
        "2",
        "--time-limit",
        "30",
        "--quiet",
    ]
    assert cli(capsys, *args, "--workers", "1", "--db", str(tmp_path / "one.db"))[0] == 0
    assert cli(capsys, *args, "--workers", "2", "--db", str(tmp_path / "two.db"))[0] == 0
    one, two = run_rows(tmp_path / "one.db", DETERMINISTIC), run_rows(tmp_path / "two.db", DETERMINISTIC)
    assert len(one) == 8 and one == two


def test_two_bench_processes_on_one_database_store_every_run_once(tmp_path):
    db = tmp_path / "shared.db"
    command = [
        sys.executable,
        "-m",
        "rearrange",
        "bench",
        "--scenes",
        "krex-easy-1",
        "--planners",
        f"{QUICK},object-centric:max_iterations=2",
        "--trials",
        "3",
        "--time-limit",
        "30",
        "--workers",
        "1",
        "--db",
        str(db),
        "--quiet",
    ]
    procs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=240)
        assert p.returncode == 0, err.decode()
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        rows = conn.execute("SELECT experimentid, plannerid, trial, seed FROM runs").fetchall()
    assert len(rows) == 6 and len(set(rows)) == 6
