"""The results database (`rearrange.bench.store`) row by row: what a stored run's columns hold, experiments and
planners found again or refused, labels and status names read back, every refused file as its whole one-line
error (and left unchanged), and the retry on a busy database."""

from __future__ import annotations

import itertools
import os
import platform
import sqlite3
import threading

import pytest

from rearrange.bench.spec import BenchError
from rearrange.bench.store import _SQLITE_MAGIC, Status, Store, _agrees, _cpuinfo, _is_busy, _retry_busy

SOLVED = {
    "status": int(Status.EXACT_SOLUTION),
    "solved": True,
    "claimed": True,
    "killed": False,
    "stats": {
        "plan_time": 2.5,
        "nodes": 40,
        "iterations": 12,
        "candidates": 120,
        "physics_steps": 9000,
        "physics_time": 1.5,
        "physics_share": 0.6,
        "random_actions": 3,
        "primitive_actions": 4,
        "ends_in_primitive": 1,
        "path_duration": 14.0,
        "best_distance": 0.0,
        "verify_time": 0.25,
        "cost_before": 20.0,
        "cost_after": 15.0,
        "shortcut_time": 1.0,
        "shortcuts_tried": 7,
        "shortcuts_kept": 2,
    },
    "wall_time": 4.0,
    "memory": 120.5,
    "progress": [(0.5, 3.0, 1, 1), (1.0, 2.0, 5, 2, 30.0), (2.5, 0.0, 40, 12, 20.0, "[0.5, 0.5]")],
    "note": "a note",
}


def sql(path, *statements):
    """Run statements on the file with plain sqlite3 (as another program would), committed."""
    conn = sqlite3.connect(path)
    for statement in statements:
        conn.execute(statement)
    conn.commit()
    conn.close()


def new_store(path):
    store = Store.open(path)
    experiment = store.experiment("toy", 6.0, 0, 3, {"scene": "toy", "sha256": "aa", "label": "L", "group": "easy"})
    return store, experiment, store.planner("hybrid", {"p_rand": 0.5})


def test_a_solved_run_stores_every_column_and_its_progress(tmp_path):
    store, experiment, planner = new_store(tmp_path / "r.db")
    with store:
        run_id = store.add_run(experiment, planner, "toy", 2, 77, SOLVED)
        row = dict(store.conn.execute("SELECT * FROM runs WHERE id = ?", (run_id,)).fetchone())
        progress = [
            tuple(r) for r in store.conn.execute("SELECT * FROM progress WHERE runid = ? ORDER BY time", (run_id,))
        ]
        note = store.conn.execute("SELECT note FROM run_notes WHERE runid = ?", (run_id,)).fetchone()[0]
        total = store.conn.execute("SELECT totaltime FROM experiments WHERE id = ?", (experiment,)).fetchone()[0]
    assert row == {
        "id": run_id, "experimentid": experiment, "plannerid": planner, "time": 2.5, "solved": 1, "status": 6,
        "correct_solution": 1, "killed": 0, "graph_states": 40, "iterations": 12, "propagations": 120,
        "physics_steps": 9000, "physics_time": 1.5, "physics_share": 0.6, "random_actions": 3,
        "primitive_actions": 4, "ends_in_primitive": 1, "path_duration": 14.0, "best_distance": 0.0,
        "verify_time": 0.25, "wall_time": 4.0, "memory": 120.5, "seed": 77, "scene": "toy", "trial": 2,
        "first_cost": 20.0, "final_cost": 15.0, "shortcut_time": 1.0, "shortcuts_tried": 7, "shortcuts_kept": 2,
    }  # fmt: skip
    assert progress == [
        (run_id, 0.5, 3.0, 1, 1, None, None),
        (run_id, 1.0, 2.0, 5, 2, 30.0, None),
        (run_id, 2.5, 0.0, 40, 12, 20.0, "[0.5, 0.5]"),
    ]
    assert note == "a note" and total == 4.0


def test_an_unsolved_run_has_no_path_columns_and_a_killed_one_counts_its_wall_time(tmp_path):
    store, experiment, planner = new_store(tmp_path / "r.db")
    failed = {**SOLVED, "status": int(Status.ABORT), "solved": False, "note": None, "progress": None}
    killed = {"status": int(Status.CRASH), "killed": True, "wall_time": 9.0}
    with store:
        a = store.add_run(experiment, planner, "toy", 0, 1, failed)
        b = store.add_run(experiment, planner, "toy", 1, 2, killed)
        rows = {r["id"]: dict(r) for r in store.conn.execute("SELECT * FROM runs")}
        notes = store.conn.execute("SELECT COUNT(*) FROM run_notes").fetchone()[0]
        total = store.conn.execute("SELECT totaltime FROM experiments").fetchone()[0]
    path_columns = (
        "random_actions", "primitive_actions", "ends_in_primitive", "path_duration", "first_cost", "final_cost",
        "shortcut_time", "shortcuts_tried", "shortcuts_kept",
    )  # fmt: skip
    assert all(rows[a][c] is None for c in path_columns)
    assert (rows[a]["solved"], rows[a]["correct_solution"], rows[a]["time"], rows[a]["graph_states"]) == (0, 0, 2.5, 40)
    # no plan time: the worker's wall time; nothing claimed: no verdict on the path
    assert (rows[b]["time"], rows[b]["killed"], rows[b]["correct_solution"], rows[b]["solved"]) == (9.0, 1, None, 0)
    assert notes == 0 and total == 4.0 + 9.0


def test_a_run_stored_again_is_refused_and_changes_nothing(tmp_path):
    store, experiment, planner = new_store(tmp_path / "r.db")
    with store:
        assert store.add_run(experiment, planner, "toy", 0, 5, SOLVED) is not None
        assert store.add_run(experiment, planner, "toy", 0, 5, SOLVED) is None
        assert store.add_run(experiment, planner, "toy", 0, 6, SOLVED) is not None  # another seed: another run
        counts = [
            store.conn.execute(f"SELECT COUNT(*) FROM {t}").fetchone()[0] for t in ("runs", "progress", "run_notes")
        ]
        total = store.conn.execute("SELECT totaltime FROM experiments").fetchone()[0]
        assert store.stored_runs() == {(experiment, planner, 0, 5), (experiment, planner, 0, 6)}
    assert counts == [2, 6, 2] and total == 8.0


def test_experiments_are_found_again_by_name_limit_and_seed(tmp_path):
    with Store.open(tmp_path / "r.db") as store:
        setup = {"sha256": "aa"}
        first = store.experiment("toy", 6.0, 0, 3, setup)
        assert store.experiment("toy", 6.0, 0, 5, setup) == first
        assert store.experiment("toy", 6.0, 0, 2, setup) == first
        runcount = store.conn.execute("SELECT runcount FROM experiments WHERE id = ?", (first,)).fetchone()[0]
        assert runcount == 5  # raised, never lowered
        others = {store.experiment("toy", 7.0, 0, 3, setup), store.experiment("toy", 6.0, 1, 3, setup)}
        others.add(store.experiment("other", 6.0, 0, 3, setup))
        assert first not in others and len(others) == 3
        row = dict(store.conn.execute("SELECT * FROM experiments WHERE id = ?", (first,)).fetchone())
    assert (row["name"], row["timelimit"], row["seed"], row["totaltime"], row["memorylimit"]) == (
        "toy",
        6.0,
        "0",
        0.0,
        0.0,
    )
    assert row["version"] == "rearrange 0.1.0" and row["setup"] == '{"sha256": "aa"}'
    assert row["cpuinfo"].endswith(f"; {os.cpu_count()} logical CPUs; {platform.system()} {platform.release()}")


def test_an_experiment_of_a_changed_scene_is_refused_unless_only_its_words_changed(tmp_path):
    path = tmp_path / "r.db"
    with Store.open(path) as store:
        store.experiment("toy", 6.0, 0, 3, {"sha256": "aa", "problem_sha256": "pp"})
        store.experiment("bare", 6.0, 0, 3, {"sha256": "aa"})
        # the file changed but the problem did not: the same experiment
        assert store.experiment("toy", 6.0, 0, 3, {"sha256": "bb", "problem_sha256": "pp"}) == 1
        assert store.experiment("bare", 6.0, 0, 3, {}) == 2  # nothing to compare
        for name, setup in (("toy", {"sha256": "aa", "problem_sha256": "qq"}), ("bare", {"sha256": "bb"})):
            with pytest.raises(BenchError) as caught:
                store.experiment(name, 6.0, 0, 3, setup)
            assert str(caught.value) == (
                f"{path}: experiment {name!r}: the scene file has changed since its runs were stored (sha256 "
                "differs); use another --experiment label or database"
            )
        # a stored file hash against a problem hash: the file hashes decide
        with pytest.raises(BenchError):
            store.experiment("bare", 6.0, 0, 3, {"sha256": "cc", "problem_sha256": "pp"})


def test_an_experiment_timed_on_one_clock_is_refused_on_the_other(tmp_path):
    path = tmp_path / "r.db"
    with Store.open(path) as store:
        on_cpu = store.experiment("cpu", 6.0, 0, 3, {"sha256": "aa", "clock": "cpu"})
        on_wall = store.experiment("wall", 6.0, 0, 3, {"sha256": "aa"})  # no clock: the wall clock
        assert store.experiment("cpu", 6.0, 0, 3, {"sha256": "aa", "clock": "cpu"}) == on_cpu
        assert store.experiment("wall", 6.0, 0, 3, {"sha256": "aa", "clock": "wall"}) == on_wall
        for name, setup, stored, asked in (("cpu", {}, "cpu", "wall"), ("wall", {"clock": "cpu"}, "wall", "cpu")):
            with pytest.raises(BenchError) as caught:
                store.experiment(name, 6.0, 0, 3, setup)
            assert str(caught.value) == (
                f"{path}: experiment {name!r}: its runs were timed on the {stored} clock, not the {asked} clock; "
                f"use --clock {stored}, or another --experiment label or database"
            )


def test_a_file_that_cannot_be_read_is_a_one_line_error(tmp_path, monkeypatch):
    import rearrange.bench.store as store_module

    path = tmp_path / "r.db"
    path.write_bytes(_SQLITE_MAGIC + bytes(100))

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(store_module, "open", denied, raising=False)  # a file its owner may not read
    with pytest.raises(BenchError) as caught:
        Store.open(path, readonly=True)
    assert str(caught.value) == f"{path}: cannot read (Permission denied)"


def test_planners_are_found_again_by_name_and_settings(tmp_path):
    with Store.open(tmp_path / "r.db") as store:
        first = store.planner("hybrid", {"p_rand": 0.5, "weights": {"robot": 0.25}})
        assert store.planner("hybrid", {"weights": {"robot": 0.25}, "p_rand": 0.5}) == first
        # options added since: the stored row lacks them and agrees on the rest
        assert store.planner("hybrid", {"p_rand": 0.5, "weights": {"robot": 0.25, "new": 1}, "k": 3}) == first
        assert store.planner("hybrid", {"p_rand": 0.6, "weights": {"robot": 0.25}}) != first
        assert store.planner("hybrid", {"p_rand": 0.5, "weights": {"robot": 0.3}}) not in (first, None)
        assert store.planner("other", {"p_rand": 0.5, "weights": {"robot": 0.25}}) != first
        assert store.planner_order() == ["hybrid", "other"]


def test_settings_agree_when_every_stored_one_has_the_same_value():
    assert _agrees({"a": 1, "b": {"c": [1, 2]}}, {"a": 1, "b": {"c": [1, 2], "d": 0}, "e": 2})
    assert not _agrees({"a": 1, "b": {"c": [1, 2]}}, {"a": 1, "b": {"c": [1, 3]}})
    assert not _agrees({"a": 1}, {"b": 1})
    assert not _agrees({"a": {"b": 1}}, {"a": 1})
    assert _agrees(3, 3) and not _agrees(3, 4) and _agrees({}, {"x": 1})


def test_runs_read_back_with_their_experiment_planner_status_name_and_label(tmp_path):
    path = tmp_path / "r.db"
    with Store.open(path) as store:
        a = store.experiment("L/toy", 6.0, 0, 1, {"label": "L", "group": "easy"})
        b = store.experiment("toy", 6.0, 0, 1, {})
        p = store.planner("hybrid", {})
        store.add_run(a, p, "toy", 0, 1, {**SOLVED, "note": None})
        store.add_run(b, p, "toy", 0, 2, {"status": 99, "wall_time": 1.0, "note": "odd"})
        store.add_run(a, p, "toy", 1, 3, {"status": int(Status.TIMEOUT), "wall_time": 6.5})
    with Store.open(path, readonly=True) as store:
        runs = store.runs()
        labelled, unlabelled = store.runs("L"), store.runs("M")
    assert [(r["experiment"], r["group"], r["status_name"], r["note"], r["planner"]) for r in runs] == [
        ("L/toy", "easy", "EXACT_SOLUTION", None, "hybrid"),
        ("toy", "all", "UNKNOWN", "odd", "hybrid"),
        ("L/toy", "easy", "TIMEOUT", None, "hybrid"),
    ]
    assert runs[0]["setup"] == {"label": "L", "group": "easy"} and runs[1]["setup"] == {}
    assert runs[0]["timelimit"] == 6.0 and runs[0]["experiment_seed"] == "0"
    assert [r["seed"] for r in labelled] == [1, 3] and unlabelled == []


def test_runs_of_an_experiment_with_a_broken_setup_read_as_no_setup_and_a_broken_table_is_an_error(tmp_path):
    path = tmp_path / "r.db"
    with Store.open(path) as store:
        store.add_run(
            store.experiment("toy", 6.0, 0, 1, {"group": "easy"}), store.planner("a", {}), "toy", 0, 1, SOLVED
        )
        store.conn.execute("UPDATE experiments SET setup = 'not json'")
        runs = store.runs()
        assert (runs[0]["setup"], runs[0]["group"]) == ({}, "all")
        store.conn.execute("DROP TABLE run_notes")
        with pytest.raises(BenchError) as caught:
            store.runs()
    assert str(caught.value) == f"{path}: cannot read the runs (no such table: run_notes)"


class FakePath:
    """Stands in for pathlib.Path in the store module: every file reads as `text` (or fails, if None)."""

    text: str | None = None
    read: list = []

    def __init__(self, *parts):
        self.name = "/".join(str(p) for p in parts)

    def read_text(self):
        self.read.append(self.name)
        if self.text is None:
            raise OSError("no such file")
        return self.text


@pytest.mark.parametrize(
    ("text", "model"),
    [
        ("processor\t: 0\nvendor_id\t: Acme\nmodel name\t: Acme Fast: 9000 @ 3.0GHz \nmodel name\t: Other\n", "Acme Fast: 9000 @ 3.0GHz"),
        ("processor\t: 0\nflags\t: fpu\n", None),  # no model name line
        (None, None),  # no /proc/cpuinfo
    ],
)  # fmt: skip
def test_the_cpu_description_names_the_first_model_the_cores_and_the_system(monkeypatch, text, model):
    import rearrange.bench.store as store_module

    monkeypatch.setattr(FakePath, "text", text)
    monkeypatch.setattr(FakePath, "read", [])
    monkeypatch.setattr(store_module, "Path", FakePath)
    expected = model or platform.processor() or platform.machine()
    assert _cpuinfo() == f"{expected}; {os.cpu_count()} logical CPUs; {platform.system()} {platform.release()}"
    assert FakePath.read == ["/proc/cpuinfo"]


def test_a_new_database_has_the_schema_the_status_names_and_our_marks(tmp_path):
    path = tmp_path / "r.db"
    Store.open(path).close()
    Store.open(path).close()  # opening again adds nothing
    conn = sqlite3.connect(path)
    enums = conn.execute("SELECT value, description FROM enums WHERE name = 'status' ORDER BY value").fetchall()
    meta = dict(conn.execute("SELECT key, value FROM rearrange_meta").fetchall())
    journal = conn.execute("PRAGMA journal_mode").fetchone()[0]
    conn.close()
    assert enums == [
        (0, "Unknown status"), (1, "Invalid start"), (2, "Invalid goal"), (3, "Unrecognized goal type"),
        (4, "Timeout"), (5, "Approximate solution"), (6, "Exact solution"), (7, "Crash"), (8, "Abort"),
        (9, "Infeasible"),
    ]  # fmt: skip
    assert meta == {"schema": "1", "created_by": "rearrange 0.1.0"} and journal == "wal"


def test_an_old_database_gets_the_columns_added_since(tmp_path):
    path = tmp_path / "r.db"
    Store.open(path).close()
    sql(path, "ALTER TABLE runs DROP COLUMN shortcuts_kept", "ALTER TABLE progress DROP COLUMN arm_probabilities")
    with Store.open(path) as store:
        runs = {r[1] for r in store.conn.execute("PRAGMA table_info(runs)")}
        progress = {r[1] for r in store.conn.execute("PRAGMA table_info(progress)")}
    assert "shortcuts_kept" in runs and "arm_probabilities" in progress


def foreign(path, tables):
    """An SQLite file with these tables (with none: a table made and dropped, so the file is not empty)."""
    conn = sqlite3.connect(path)
    for t in tables or ["dropped"]:
        conn.execute(f"CREATE TABLE {t}" if "(" in t else f"CREATE TABLE {t} (x)")
    if not tables:
        conn.execute("DROP TABLE dropped")
    conn.commit()
    conn.close()


def old_schema(path):
    Store.open(path).close()
    sql(path, "UPDATE rearrange_meta SET value = '0' WHERE key = 'schema'")


@pytest.mark.parametrize(
    ("make", "readonly", "error"),
    [
        (lambda p: p.mkdir(), False, "{p}: is a directory, not a database file"),
        (lambda p: None, True, "{p}: no such database"),
        (lambda p: p.write_bytes(b""), True, "{p}: empty file, no benchmark data"),
        (lambda p: p.write_bytes(b"hello, not a database at all"), False, "{p}: not an SQLite database; refusing to touch it"),
        (lambda p: p.write_bytes(_SQLITE_MAGIC[:-1]), False, "{p}: not an SQLite database; refusing to touch it"),
        (lambda p: foreign(p, ["a"]), False,
         "{p}: an SQLite database with other tables (a), not a rearrange benchmark database; refusing to modify it"),
        (lambda p: foreign(p, ["f", "e", "d", "c", "b"]), False,
         "{p}: an SQLite database with other tables (b, c, d, e, f), not a rearrange benchmark database; refusing to modify it"),
        (lambda p: foreign(p, ["f", "e", "d", "c", "b", "a"]), True,
         "{p}: an SQLite database with other tables (a, b, c, d, e, ...), not a rearrange benchmark database; refusing to modify it"),
        (lambda p: foreign(p, []), True, "{p}: an empty SQLite database, no benchmark data"),
        (old_schema, False, "{p}: benchmark database schema '0', this version reads '1'"),
    ],
)  # fmt: skip
def test_every_refused_file_is_one_line_and_left_unchanged(tmp_path, make, readonly, error):
    path = tmp_path / "r.db"
    make(path)
    before = path.read_bytes() if path.is_file() else None
    with pytest.raises(BenchError) as caught:
        Store.open(path, readonly=readonly)
    assert str(caught.value) == error.format(p=path)
    assert (path.read_bytes() if path.is_file() else None) == before
    if not readonly:
        with pytest.raises(BenchError):
            Store.check(path)


def test_files_that_may_become_a_database(tmp_path):
    Store.check(tmp_path / "new.db")  # absent: fine
    (tmp_path / "empty.db").write_bytes(b"")
    Store.check(tmp_path / "empty.db")
    foreign(tmp_path / "blank.db", [])
    with Store.open(tmp_path / "blank.db") as store:  # an SQLite file with no tables gets the schema
        assert store.planner_order() == []
    with pytest.raises(BenchError) as caught:
        Store.open(tmp_path / "no" / "r.db")
    assert str(caught.value) == f"{tmp_path / 'no' / 'r.db'}: folder {tmp_path / 'no'} does not exist"


def test_a_readonly_store_cannot_write(tmp_path):
    path = tmp_path / "r.db"
    Store.open(path).close()
    with Store.open(path, readonly=True) as store:
        assert store.readonly and store.path == path
        with pytest.raises(sqlite3.OperationalError):
            store.conn.execute("INSERT INTO plannerConfigs (name, settings) VALUES ('x', '{}')")


def busy_error(code: int) -> sqlite3.OperationalError:
    exc = sqlite3.OperationalError("database is locked")
    exc.sqlite_errorcode = code  # type: ignore[attr-defined]
    return exc


def test_busy_and_locked_databases_are_retried_and_other_errors_are_not():
    assert _is_busy(busy_error(5)) and _is_busy(busy_error(6)) and _is_busy(busy_error(5 | 2 << 8))
    assert not _is_busy(busy_error(1)) and not _is_busy(sqlite3.OperationalError("no code"))
    assert not _is_busy(sqlite3.DatabaseError("not operational"))
    tries = []

    def failing(codes):
        """An attempt that fails with each of these error codes in turn, then opens."""
        codes = iter(codes)

        def attempt():
            tries.append(1)
            code = next(codes, None)
            if code is not None:
                raise busy_error(code)
            return "opened"

        return attempt

    assert _retry_busy(failing([5, 5]), 5.0) == "opened" and len(tries) == 3
    tries.clear()
    with pytest.raises(sqlite3.OperationalError):
        _retry_busy(failing([1]), 5.0)
    assert len(tries) == 1
    tries.clear()
    with pytest.raises(sqlite3.OperationalError):
        _retry_busy(failing(itertools.repeat(6)), 0.05)
    assert 2 <= len(tries) <= 20  # pauses from 5 ms, doubling: a handful of tries in 50 ms


def test_sqlites_own_tables_do_not_count_as_foreign(tmp_path):
    path = tmp_path / "r.db"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE a (id INTEGER PRIMARY KEY AUTOINCREMENT)")  # makes sqlite_sequence
    conn.execute("INSERT INTO a DEFAULT VALUES")
    conn.commit()
    conn.close()
    with pytest.raises(BenchError) as caught:
        Store.open(path)
    assert "other tables (a), not" in str(caught.value)


@pytest.mark.parametrize(
    ("make", "error"),
    [
        (lambda p: p.write_bytes(_SQLITE_MAGIC + b"x" * 200), "{p}: unreadable SQLite database (file is not a database)"),
        (lambda p: foreign(p, ["rearrange_meta (key, value)"]), "{p}: benchmark database schema None, this version reads '1'"),
    ],
)  # fmt: skip
def test_broken_databases_are_one_line_errors(tmp_path, make, error):
    path = tmp_path / "r.db"
    make(path)
    with pytest.raises(BenchError) as caught:
        Store.open(path)
    assert str(caught.value) == error.format(p=path)


def test_reopening_keeps_who_created_the_database_and_a_blank_file_records_it(tmp_path):
    path = tmp_path / "r.db"
    Store.open(path).close()
    sql(path, "UPDATE rearrange_meta SET value = 'rearrange 0.0.1' WHERE key = 'created_by'")
    with Store.open(path) as store:
        created = store.conn.execute("SELECT value FROM rearrange_meta WHERE key = 'created_by'").fetchone()[0]
    assert created == "rearrange 0.0.1"
    foreign(tmp_path / "blank.db", [])
    with Store.open(tmp_path / "blank.db") as store:
        created = store.conn.execute("SELECT value FROM rearrange_meta WHERE key = 'created_by'").fetchone()[0]
    assert created == "rearrange 0.1.0"


def test_a_readonly_open_leaves_the_journal_mode_alone(tmp_path):
    path = tmp_path / "r.db"
    Store.open(path).close()
    sql(path, "PRAGMA journal_mode = DELETE")
    with Store.open(path, readonly=True) as store:
        assert store.runs() == []
    conn = sqlite3.connect(path)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "delete"
    conn.close()


def test_a_run_waits_for_another_writer_to_finish(tmp_path):
    store, experiment, planner = new_store(tmp_path / "r.db")
    other = sqlite3.connect(tmp_path / "r.db", isolation_level=None, check_same_thread=False)
    other.execute("BEGIN IMMEDIATE")
    timer = threading.Timer(0.3, lambda: other.execute("COMMIT"))
    timer.start()
    try:
        with store:
            assert store.add_run(experiment, planner, "toy", 0, 1, SOLVED) is not None
    finally:
        timer.join()
        other.close()


def test_setups_and_settings_are_stored_with_sorted_keys_and_odd_rows_are_tolerated(tmp_path):
    with Store.open(tmp_path / "r.db") as store:
        e = store.experiment("toy", 6.0, 0, 0, {"sha256": "aa", "group": "easy"})
        p = store.planner("hybrid", {"p_rand": 0.5, "k": 3})
        assert store.conn.execute("SELECT setup FROM experiments").fetchone()[0] == '{"group": "easy", "sha256": "aa"}'
        assert store.conn.execute("SELECT settings FROM plannerConfigs").fetchone()[0] == '{"k": 3, "p_rand": 0.5}'
        assert store.experiment("toy", 6.0, 0, 1, {}) == e  # a runcount of 0 is raised to 1
        assert store.conn.execute("SELECT runcount FROM experiments").fetchone()[0] == 1
        store.conn.execute("UPDATE experiments SET setup = '[1]'")  # a setup that is not a table
        assert store.experiment("toy", 6.0, 0, 1, {"sha256": "bb"}) == e
        # planner rows whose settings are broken are passed over; one without settings agrees with any
        store.conn.execute("INSERT INTO plannerConfigs (name, settings) VALUES ('x', 'not json')")
        store.conn.execute("INSERT INTO plannerConfigs (name, settings) VALUES ('x', '{\"k\": 1}')")
        assert store.planner("x", {"k": 1, "p_rand": 0.5}) == p + 2
        store.conn.execute("INSERT INTO plannerConfigs (name, settings) VALUES ('y', NULL)")
        assert store.planner("y", {"k": 1}) == p + 3


def test_a_run_without_a_wall_time_adds_none_and_a_failed_write_stores_nothing(tmp_path):
    store, experiment, planner = new_store(tmp_path / "r.db")
    with store:
        store.add_run(experiment, planner, "toy", 0, 1, {"status": int(Status.TIMEOUT)})
        assert store.conn.execute("SELECT totaltime FROM experiments").fetchone()[0] == 0.0
        with pytest.raises(sqlite3.ProgrammingError):  # a progress sample of two values cannot be stored
            store.add_run(experiment, planner, "toy", 1, 2, {**SOLVED, "progress": [(0.5, 3.0)]})
        assert store.stored_runs() == {(experiment, planner, 0, 1)}
        assert store.add_run(experiment, planner, "toy", 1, 2, SOLVED) is not None  # the store is still usable


class FakeClock:
    """Stands in for the time module in the store: time passes only by sleeping."""

    def __init__(self):
        self.now, self.sleeps = 0.0, []

    def monotonic(self):
        return self.now

    def sleep(self, seconds):
        self.sleeps.append(seconds)
        self.now += seconds


def test_a_busy_database_is_tried_again_after_pauses_that_double_up_to_a_quarter_second(monkeypatch):
    import types

    import rearrange.bench.store as store_module

    clock = FakeClock()
    monkeypatch.setattr(store_module, "time", clock)
    monkeypatch.setattr(store_module, "random", types.SimpleNamespace(random=lambda: 0.25))  # pause x 0.75
    tries = []

    def busy():
        tries.append(clock.now)
        raise busy_error(5)

    with pytest.raises(sqlite3.OperationalError):
        _retry_busy(busy, 1.0)
    # 5 ms doubling, capped at 0.25 s, each times 0.75: 0.00375 ... 0.12, then 0.1875 until the last pause
    # ends exactly at the 1 s deadline, where the last try fails for good
    steps = [0.00375, 0.0075, 0.015, 0.03, 0.06, 0.12, 0.1875, 0.1875, 0.1875, 0.1875]
    assert clock.sleeps == pytest.approx([*steps, 1.0 - sum(steps)])
    assert len(tries) == 12 and tries[-1] == pytest.approx(1.0)


def test_a_schema_that_cannot_be_completed_is_a_one_line_error_and_leaves_the_file_as_it_was(tmp_path):
    path = tmp_path / "r.db"
    Store.open(path).close()
    sql(path, "DROP TABLE progress", "CREATE VIEW progress AS SELECT 1 AS runid")  # no column can be added to it
    with pytest.raises(BenchError) as caught:
        Store.open(path)
    assert str(caught.value) == f"{path}: cannot open the database (Cannot add a column to a view)"
    conn = sqlite3.connect(path)
    assert conn.execute("SELECT type FROM sqlite_master WHERE name = 'progress'").fetchone()[0] == "view"
    conn.close()
