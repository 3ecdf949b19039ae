"""The results database: SQLite in the schema of OMPL's benchmark database, which Planner Arena reads.

Tables and column conventions follow OMPL's `ompl_benchmark_statistics.py` (the script that turns benchmark
logs into a database) and Planner Arena's loader:

- `experiments` (id, name, totaltime, timelimit, memorylimit, runcount, version, hostname, cpuinfo, date,
  seed, setup): one row per scene (name = the scene, or `LABEL/scene` with `--experiment LABEL`), per base
  seed and time limit. Planner Arena treats columns after these twelve as problem parameters, so there are
  none; the scene's tags, group, source and sha256 are JSON in `setup`.
- `plannerConfigs` (id, name, settings): name = the canonical planner spec, settings = its options (JSON).
- `runs` (id, experimentid, plannerid, then one column per run property, typed as in OMPL logs: REAL,
  INTEGER, BOOLEAN, ENUM, VARCHAR). `status` is an ENUM: an integer whose meaning is in `enums`.
- `progress` (runid, time, then progress properties): best goal distance and tree size over plan time,
  the best path cost over the run's time once a solution is found, and the adaptive planner's arm
  probabilities (JSON text).
- `enums` (name, value, description): the rows for `status`, OMPL's PlannerStatus values in OMPL's order.

Two tables of our own mark the file as ours and hold free text that does not belong in `runs` (Planner
Arena shows every `runs` column as a benchmark attribute): `rearrange_meta` (key, value) and `run_notes`
(runid, note). Each run is committed as soon as it is stored (WAL journal, busy timeout), and a unique index
on (experimentid, plannerid, trial, seed) makes resuming safe.

Several benchmarks may share one database: opening waits for another process's locks (switching a new file
to WAL fails at once, without waiting, while another connection is creating it, so the whole open is retried
until `OPEN_TIMEOUT`), and the schema is created with `IF NOT EXISTS` in one write transaction, so two
processes creating it at once both succeed.

A file that is not an SQLite database, or an SQLite database with other tables and no `rearrange_meta`,
is refused with a one-line `BenchError` before anything is written to it.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import platform
import random
import socket
import sqlite3
import time
import urllib.parse
from enum import IntEnum
from pathlib import Path

from rearrange.bench.spec import BenchError

__all__ = [
    "ENUM_COLUMNS",
    "EXPERIMENT_COLUMNS",
    "OPEN_TIMEOUT",
    "PLANNER_CONFIG_COLUMNS",
    "PROGRESS_PROPERTIES",
    "RUN_PROPERTIES",
    "SCHEMA_VERSION",
    "STATUS_DESCRIPTIONS",
    "Status",
    "Store",
]

SCHEMA_VERSION = "1"
_SQLITE_MAGIC = b"SQLite format 3\x00"
OPEN_TIMEOUT = 30.0  # s: how long opening a database waits for other processes' locks
_BUSY_CODES = (5, 6)  # SQLITE_BUSY, SQLITE_LOCKED (primary codes; extended ones add bits above 0xff)


def _is_busy(exc: BaseException) -> bool:
    """Whether an sqlite3 error means another connection holds a lock (worth waiting and trying again)."""
    code = getattr(exc, "sqlite_errorcode", None)
    return isinstance(exc, sqlite3.OperationalError) and code is not None and code & 0xFF in _BUSY_CODES


def _retry_busy(attempt, timeout: float):
    """`attempt()`, tried again after a short random pause while it fails with a busy or locked database,
    until `timeout` seconds have passed (then the last error is raised)."""
    deadline = time.monotonic() + timeout
    pause = 0.005
    while True:
        try:
            return attempt()
        except sqlite3.OperationalError as exc:
            if not _is_busy(exc) or time.monotonic() >= deadline:
                raise
        # random pauses, so two processes that collided do not collide again in step
        time.sleep(min(pause * (0.5 + random.random()), max(0.0, deadline - time.monotonic())))
        pause = min(2 * pause, 0.25)


class Status(IntEnum):
    """OMPL's ompl::base::PlannerStatus::StatusType, same names and values."""

    UNKNOWN = 0
    INVALID_START = 1
    INVALID_GOAL = 2
    UNRECOGNIZED_GOAL_TYPE = 3
    TIMEOUT = 4
    APPROXIMATE_SOLUTION = 5
    EXACT_SOLUTION = 6
    CRASH = 7
    ABORT = 8
    INFEASIBLE = 9


STATUS_DESCRIPTIONS = {
    Status.UNKNOWN: "Unknown status",
    Status.INVALID_START: "Invalid start",
    Status.INVALID_GOAL: "Invalid goal",
    Status.UNRECOGNIZED_GOAL_TYPE: "Unrecognized goal type",
    Status.TIMEOUT: "Timeout",
    Status.APPROXIMATE_SOLUTION: "Approximate solution",
    Status.EXACT_SOLUTION: "Exact solution",
    Status.CRASH: "Crash",
    Status.ABORT: "Abort",
    Status.INFEASIBLE: "Infeasible",
}

EXPERIMENT_COLUMNS = (
    ("id", "INTEGER PRIMARY KEY AUTOINCREMENT"),
    ("name", "VARCHAR(512)"),
    ("totaltime", "REAL"),
    ("timelimit", "REAL"),
    ("memorylimit", "REAL"),
    ("runcount", "INTEGER"),
    ("version", "VARCHAR(128)"),
    ("hostname", "VARCHAR(1024)"),
    ("cpuinfo", "TEXT"),
    ("date", "DATETIME"),
    ("seed", "VARCHAR(24)"),
    ("setup", "TEXT"),
)
PLANNER_CONFIG_COLUMNS = (
    ("id", "INTEGER PRIMARY KEY AUTOINCREMENT"),
    ("name", "VARCHAR(512) NOT NULL"),
    ("settings", "TEXT"),
)
ENUM_COLUMNS = (("name", "VARCHAR(512)"), ("value", "INTEGER"), ("description", "TEXT"))

# Run properties after (id, experimentid, plannerid). OMPL's names where the meaning is OMPL's: time is
# the planning time in seconds (for a crashed or killed run, which reports none, the worker's wall time),
# graph_states the tree's node count, memory the worker's peak RSS in MB.
RUN_PROPERTIES = (
    ("time", "REAL"),
    ("solved", "BOOLEAN"),  # found and verified by replay in a fresh world
    ("status", "ENUM"),
    ("correct_solution", "BOOLEAN"),  # the planner's path passed verification (NULL if it found none)
    ("killed", "BOOLEAN"),  # outlived time limit + grace and was killed
    ("graph_states", "INTEGER"),
    ("iterations", "INTEGER"),
    ("propagations", "INTEGER"),  # candidates rolled out
    ("physics_steps", "INTEGER"),
    ("physics_time", "REAL"),
    ("physics_share", "REAL"),
    ("random_actions", "INTEGER"),  # in the solved path (NULL if unsolved)
    ("primitive_actions", "INTEGER"),
    ("ends_in_primitive", "BOOLEAN"),
    ("path_duration", "REAL"),  # seconds of robot motion in the solved path
    ("best_distance", "REAL"),  # m between the goal object and the goal region, best over the tree
    ("verify_time", "REAL"),
    ("wall_time", "REAL"),  # seconds the worker process lived
    ("memory", "REAL"),
    ("seed", "INTEGER"),
    ("scene", "VARCHAR(512)"),
    ("trial", "INTEGER"),
    ("first_cost", "REAL"),  # cost of the first solution (the planner's path; NULL if unsolved)
    ("final_cost", "REAL"),  # cost of the path the run delivers, after shortcutting
    ("shortcut_time", "REAL"),  # seconds of shortcutting after the first solution
    ("shortcuts_tried", "INTEGER"),
    ("shortcuts_kept", "INTEGER"),
)
# best_cost (NULL until a solution is found) is the path's cost over time, as OMPL's optimizing planners
# record theirs, so Planner Arena's progress tab plots it.
PROGRESS_PROPERTIES = (
    ("best_distance", "REAL"),
    ("graph_states", "INTEGER"),
    ("iterations", "INTEGER"),
    ("best_cost", "REAL"),
    ("arm_probabilities", "TEXT"),  # the adaptive planner's: a JSON list, one probability per arm (stats.arm_names)
)

_OWN_TABLES = ("rearrange_meta", "run_notes")


def _columns_sql(columns) -> str:
    return ", ".join(f"{name} {kind}" for name, kind in columns)


_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS experiments ({_columns_sql(EXPERIMENT_COLUMNS)});
CREATE TABLE IF NOT EXISTS plannerConfigs ({_columns_sql(PLANNER_CONFIG_COLUMNS)});
CREATE TABLE IF NOT EXISTS enums ({_columns_sql(ENUM_COLUMNS)}, PRIMARY KEY (name, value));
CREATE TABLE IF NOT EXISTS runs (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER,
    {_columns_sql(RUN_PROPERTIES)},
    FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
    FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
CREATE TABLE IF NOT EXISTS progress (runid INTEGER, time REAL, {_columns_sql(PROGRESS_PROPERTIES)},
    PRIMARY KEY (runid, time), FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
CREATE UNIQUE INDEX IF NOT EXISTS runs_identity ON runs (experimentid, plannerid, trial, seed);
CREATE TABLE IF NOT EXISTS rearrange_meta (key TEXT PRIMARY KEY, value TEXT);
CREATE TABLE IF NOT EXISTS run_notes (runid INTEGER PRIMARY KEY, note TEXT,
    FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
"""


def _inspect(path: Path, create: bool) -> bool:
    """True if `path` is one of our databases, False if it is absent, empty or an SQLite file with no tables
    (and `create`); BenchError otherwise. Opens the file read-only: a refused file is never modified."""
    if path.is_dir():
        raise BenchError(f"{path}: is a directory, not a database file")
    if not path.exists() or path.stat().st_size == 0:
        if not create:
            raise BenchError(
                f"{path}: no such database" if not path.exists() else f"{path}: empty file, no benchmark data"
            )
        if not path.parent.is_dir():
            raise BenchError(f"{path}: folder {path.parent} does not exist")
        return False
    try:
        with open(path, "rb") as f:
            magic = f.read(len(_SQLITE_MAGIC))
    except OSError as exc:
        raise BenchError(f"{path}: cannot read ({exc.strerror})") from None
    if magic != _SQLITE_MAGIC:
        raise BenchError(f"{path}: not an SQLite database; refusing to touch it")
    uri = f"file:{urllib.parse.quote(str(path.resolve()))}?mode=ro"

    def read_tables() -> tuple[set[str], str | None]:
        conn = sqlite3.connect(uri, uri=True, timeout=OPEN_TIMEOUT)
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            tables = {t for t in tables if not t.startswith("sqlite_")}
            version = None
            if "rearrange_meta" in tables:
                row = conn.execute("SELECT value FROM rearrange_meta WHERE key = 'schema'").fetchone()
                version = row[0] if row else None
            return tables, version
        finally:
            conn.close()

    try:
        tables, version = _retry_busy(read_tables, OPEN_TIMEOUT)
    except sqlite3.DatabaseError as exc:
        raise BenchError(f"{path}: unreadable SQLite database ({exc})") from None
    if "rearrange_meta" in tables:
        if version != SCHEMA_VERSION:
            raise BenchError(f"{path}: benchmark database schema {version!r}, this version reads {SCHEMA_VERSION!r}")
        return True
    if tables:
        shown = ", ".join(sorted(tables)[:5]) + (", ..." if len(tables) > 5 else "")
        raise BenchError(
            f"{path}: an SQLite database with other tables ({shown}), not a rearrange benchmark "
            "database; refusing to modify it"
        )
    if not create:
        raise BenchError(f"{path}: an empty SQLite database, no benchmark data")
    return False


def _agrees(stored: object, current: object) -> bool:
    """Whether every setting in `stored` has the same value in `current` (which may hold more keys)."""
    if isinstance(stored, dict) and isinstance(current, dict):
        return all(k in current and _agrees(v, current[k]) for k, v in stored.items())
    return stored == current


def _cpuinfo() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}; {os.cpu_count()} logical CPUs; {platform.system()} {platform.release()}"


def _bool(value) -> int | None:
    return None if value is None else int(bool(value))


class Store:
    """An open results database. `Store.open(path)` validates (and, if new, creates) it."""

    def __init__(self, conn: sqlite3.Connection, path: Path, readonly: bool):
        self.conn = conn
        self.path = path
        self.readonly = readonly

    @staticmethod
    def check(path: str | os.PathLike) -> None:
        """Raise BenchError unless `path` is absent, empty or one of our databases; never writes."""
        _inspect(Path(path), create=True)

    @classmethod
    def open(cls, path: str | os.PathLike, readonly: bool = False) -> Store:
        """Open for writing (creating the schema in a new file) or, with `readonly`, only for reading."""
        path = Path(path)
        ours = _inspect(path, create=not readonly)

        def attempt() -> Store:
            if readonly:
                conn = sqlite3.connect(
                    f"file:{urllib.parse.quote(str(path.resolve()))}?mode=ro",
                    uri=True,
                    isolation_level=None,
                    timeout=OPEN_TIMEOUT,
                )
            else:
                conn = sqlite3.connect(path, timeout=OPEN_TIMEOUT, isolation_level=None)
            try:
                conn.execute(f"PRAGMA busy_timeout = {int(OPEN_TIMEOUT * 1000)}")
                # WAL is stored in the file: switch only a file not yet in it (the switch does not wait for
                # locks, see the module's docstring)
                if not readonly and conn.execute("PRAGMA journal_mode").fetchone()[0] != "wal":
                    conn.execute("PRAGMA journal_mode = WAL")
                conn.execute("PRAGMA foreign_keys = ON")
                conn.row_factory = sqlite3.Row
                store = cls(conn, path, readonly)
                if not readonly:
                    store._create_schema(new=not ours)
                return store
            except BaseException:
                conn.close()
                raise

        try:
            return _retry_busy(attempt, OPEN_TIMEOUT)
        except sqlite3.Error as exc:
            raise BenchError(f"{path}: cannot open the database ({exc})") from None

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _create_schema(self, new: bool) -> None:
        from rearrange import __version__

        self.conn.execute("BEGIN IMMEDIATE")
        try:
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    self.conn.execute(statement)
            self._add_missing_columns("runs", RUN_PROPERTIES)
            self._add_missing_columns("progress", PROGRESS_PROPERTIES)
            self.conn.executemany(
                "INSERT OR IGNORE INTO enums (name, value, description) VALUES ('status', ?, ?)",
                [(int(s), d) for s, d in STATUS_DESCRIPTIONS.items()],
            )
            self.conn.execute(
                "INSERT OR IGNORE INTO rearrange_meta (key, value) VALUES ('schema', ?)", (SCHEMA_VERSION,)
            )
            if new:
                self.conn.execute(
                    "INSERT OR REPLACE INTO rearrange_meta (key, value) VALUES ('created_by', ?)",
                    (f"rearrange {__version__}",),
                )
            self.conn.execute("COMMIT")
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise

    def _add_missing_columns(self, table: str, columns) -> None:
        have = {r[1] for r in self.conn.execute(f"PRAGMA table_info({table})")}
        for name, kind in columns:
            if name not in have:
                self.conn.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")

    # --- writing ---------------------------------------------------------------------------------------
    @contextlib.contextmanager
    def _exclusive(self):
        """A write transaction taken at once, so a look-up and the insert it decides on are atomic across
        processes sharing the database (two benchmarks must not both create the same experiment)."""
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        self.conn.execute("COMMIT")

    def experiment(self, name: str, timelimit: float, seed: int, runcount: int, setup: dict) -> int:
        """The id of the experiment row for (name, time limit, base seed), created if new; its runcount
        (runs per planner) is raised to `runcount`. BenchError if the stored row is of another scene file."""
        with self._exclusive():
            return self._experiment(name, timelimit, seed, runcount, setup)

    def _experiment(self, name: str, timelimit: float, seed: int, runcount: int, setup: dict) -> int:
        from rearrange import __version__

        row = self.conn.execute(
            "SELECT id, runcount, setup FROM experiments WHERE name = ? AND timelimit = ? AND seed = ?",
            (name, float(timelimit), str(seed)),
        ).fetchone()
        if row is not None:
            try:
                before = json.loads(row["setup"] or "{}")
            except json.JSONDecodeError:
                before = {}
            before = before if isinstance(before, dict) else {}
            # the problem's hash where both have it (a scene whose words changed is the same problem), else the
            # file's
            key = "problem_sha256" if before.get("problem_sha256") and setup.get("problem_sha256") else "sha256"
            stored = before.get(key)
            if stored and setup.get(key) and stored != setup[key]:
                raise BenchError(
                    f"{self.path}: experiment {name!r}: the scene file has changed since its runs were "
                    "stored (sha256 differs); use another --experiment label or database"
                )
            stored_clock, clock = before.get("clock", "wall"), setup.get("clock", "wall")
            if stored_clock != clock:
                raise BenchError(
                    f"{self.path}: experiment {name!r}: its runs were timed on the {stored_clock} clock, not the "
                    f"{clock} clock; use --clock {stored_clock}, or another --experiment label or database"
                )
            if runcount > (row["runcount"] or 0):
                self.conn.execute("UPDATE experiments SET runcount = ? WHERE id = ?", (runcount, row["id"]))
            return int(row["id"])
        cur = self.conn.execute(
            "INSERT INTO experiments (name, totaltime, timelimit, memorylimit, runcount, version, hostname, cpuinfo,"
            " date, seed, setup) VALUES (?, 0.0, ?, 0.0, ?, ?, ?, ?, ?, ?, ?)",
            (
                name,
                float(timelimit),
                runcount,
                f"rearrange {__version__}",
                socket.gethostname(),
                _cpuinfo(),
                datetime.datetime.now().isoformat(timespec="seconds"),
                str(seed),
                json.dumps(setup, sort_keys=True),
            ),
        )
        return int(cur.lastrowid or 0)

    def planner(self, name: str, settings: dict) -> int:
        """The id of the plannerConfigs row with this name and settings, created if new. A row whose settings
        lack options added since it was stored (and agree on every other) is the same planner: new options
        default to the behaviour before them."""
        text = json.dumps(settings, sort_keys=True)
        with self._exclusive():
            row = self.conn.execute(
                "SELECT id FROM plannerConfigs WHERE name = ? AND settings = ?", (name, text)
            ).fetchone()
            if row is not None:
                return int(row["id"])
            for row in self.conn.execute("SELECT id, settings FROM plannerConfigs WHERE name = ?", (name,)):
                try:
                    stored = json.loads(row["settings"] or "{}")
                except json.JSONDecodeError:
                    continue
                if _agrees(stored, json.loads(text)):  # both as JSON: tuples read back as lists
                    return int(row["id"])
            cur = self.conn.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)", (name, text))
            return int(cur.lastrowid or 0)

    def stored_runs(self) -> set[tuple[int, int, int, int]]:
        """(experimentid, plannerid, trial, seed) of every stored run."""
        return {tuple(r) for r in self.conn.execute("SELECT experimentid, plannerid, trial, seed FROM runs")}

    def add_run(
        self, experiment_id: int, planner_id: int, scene: str, trial: int, seed: int, outcome: dict
    ) -> int | None:
        """Store one run's outcome (from the runner) with its progress samples and note, in one committed
        transaction; returns the run id, or None if that run was already stored."""
        row = _run_row(scene, trial, seed, outcome)
        names = ["experimentid", "plannerid", *row]
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            cur = self.conn.execute(
                f"INSERT OR IGNORE INTO runs ({', '.join(names)}) VALUES ({', '.join('?' * len(names))})",
                (experiment_id, planner_id, *row.values()),
            )
            if cur.rowcount == 0:
                self.conn.execute("ROLLBACK")
                return None
            run_id = int(cur.lastrowid or 0)
            self.conn.executemany(
                "INSERT OR IGNORE INTO progress (runid, time, best_distance, graph_states, iterations, best_cost,"
                " arm_probabilities) VALUES (?, ?, ?, ?, ?, ?, ?)",
                [
                    (
                        run_id,
                        *sample[:4],
                        sample[4] if len(sample) > 4 else None,
                        sample[5] if len(sample) > 5 else None,
                    )
                    for sample in outcome.get("progress") or []
                ],
            )
            if outcome.get("note"):
                self.conn.execute("INSERT INTO run_notes (runid, note) VALUES (?, ?)", (run_id, outcome["note"]))
            self.conn.execute(
                "UPDATE experiments SET totaltime = totaltime + ? WHERE id = ?",
                (float(outcome.get("wall_time") or 0.0), experiment_id),
            )
            self.conn.execute("COMMIT")
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise
        return run_id

    # --- reading ---------------------------------------------------------------------------------------
    def runs(self, label: str | None = None) -> list[dict]:
        """Every run with its experiment (name, time limit, setup: scene, label, tags, group), planner name,
        status name and note, in storage order; only experiments with this `label` if given."""
        try:
            rows = self.conn.execute(
                "SELECT runs.*, experiments.name AS experiment, experiments.timelimit AS timelimit,"
                " experiments.setup AS setup, experiments.seed AS experiment_seed, plannerConfigs.name AS planner,"
                " run_notes.note AS note"
                " FROM runs JOIN experiments ON runs.experimentid = experiments.id"
                " JOIN plannerConfigs ON runs.plannerid = plannerConfigs.id"
                " LEFT JOIN run_notes ON run_notes.runid = runs.id ORDER BY runs.id"
            ).fetchall()
        except sqlite3.DatabaseError as exc:
            raise BenchError(f"{self.path}: cannot read the runs ({exc})") from None
        out = []
        for r in rows:
            run = dict(r)
            try:
                setup = json.loads(run.pop("setup") or "{}")
            except json.JSONDecodeError:
                setup = {}
            if label is not None and setup.get("label") != label:
                continue
            run["setup"] = setup
            run["group"] = setup.get("group", "all")
            try:
                run["status_name"] = Status(run["status"]).name
            except ValueError:
                run["status_name"] = "UNKNOWN"
            out.append(run)
        return out

    def planner_order(self) -> list[str]:
        """Planner names in the order they were first stored."""
        return [r[0] for r in self.conn.execute("SELECT name FROM plannerConfigs GROUP BY name ORDER BY MIN(id)")]


def _run_row(scene: str, trial: int, seed: int, outcome: dict) -> dict:
    """The `runs` row of one run's outcome (from the runner), column by column; the path's statistics only
    when it solved."""
    stats = outcome.get("stats") or {}
    solved = bool(outcome.get("solved"))
    status = int(outcome["status"])
    claimed = outcome.get("claimed")

    def path_stat(key):
        return stats.get(key) if solved else None

    row = {
        "time": stats.get("plan_time", outcome.get("wall_time")),
        "solved": int(solved),
        "status": status,
        "correct_solution": None if not claimed else _bool(solved),
        "killed": int(bool(outcome.get("killed"))),
        "graph_states": stats.get("nodes"),
        "iterations": stats.get("iterations"),
        "propagations": stats.get("candidates"),
        "physics_steps": stats.get("physics_steps"),
        "physics_time": stats.get("physics_time"),
        "physics_share": stats.get("physics_share"),
        "random_actions": path_stat("random_actions"),
        "primitive_actions": path_stat("primitive_actions"),
        "ends_in_primitive": _bool(path_stat("ends_in_primitive")),
        "path_duration": path_stat("path_duration"),
        "best_distance": stats.get("best_distance"),
        "verify_time": stats.get("verify_time"),
        "wall_time": outcome.get("wall_time"),
        "memory": outcome.get("memory"),
        "seed": int(seed),
        "scene": scene,
        "trial": int(trial),
        "first_cost": path_stat("cost_before"),
        "final_cost": path_stat("cost_after"),
        "shortcut_time": path_stat("shortcut_time"),
        "shortcuts_tried": path_stat("shortcuts_tried"),
        "shortcuts_kept": path_stat("shortcuts_kept"),
    }
    return row
