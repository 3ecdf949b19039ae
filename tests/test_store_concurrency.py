"""Several benchmark processes on one results database: opening waits for the others' locks, schema creation
tolerates a concurrent creator, and each run is stored once."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
import textwrap
import threading
import time

from rearrange.bench.store import Status, Store


def hold_write_lock(db, seconds, started):
    """Hold a write lock on `db` (as another process creating the schema does) for `seconds`."""
    conn = sqlite3.connect(db, isolation_level=None)
    conn.execute("BEGIN IMMEDIATE")
    started.set()
    time.sleep(seconds)
    conn.execute("ROLLBACK")
    conn.close()


def test_opening_a_new_database_waits_while_another_connection_is_creating_it(tmp_path):
    # A new file still in SQLite's rollback journal, write-locked by another connection: switching it to WAL
    # fails at once without waiting, so the open must retry rather than fail.
    db = tmp_path / "new.db"
    started = threading.Event()
    holder = threading.Thread(target=hold_write_lock, args=(db, 0.4, started))
    holder.start()
    started.wait()
    t0 = time.monotonic()
    try:
        with Store.open(db) as store:
            waited = time.monotonic() - t0
            experiment = store.experiment("toy", 5.0, 0, 1, {})
            planner = store.planner("hybrid", {})
            assert store.add_run(experiment, planner, "toy", 0, 7, {"status": int(Status.TIMEOUT)}) is not None
    finally:
        holder.join()
    assert waited >= 0.3
    with Store.open(db, readonly=True) as store:
        assert [(r["trial"], r["seed"]) for r in store.runs()] == [(0, 7)]


def test_an_existing_database_opens_while_another_process_writes_to_it(tmp_path):
    db = tmp_path / "busy.db"
    Store.open(db).close()
    started = threading.Event()
    holder = threading.Thread(target=hold_write_lock, args=(db, 0.3, started))
    holder.start()
    started.wait()
    try:
        with Store.open(db) as store:
            assert store.stored_runs() == set()
        Store.check(db)
    finally:
        holder.join()


WRITER = textwrap.dedent(
    """
    import sys, time
    from rearrange.bench.store import Store
    db, me, start_at = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    while time.time() < start_at:
        pass
    for trial in range(8):
        with Store.open(db) as store:
            experiment = store.experiment("toy", 5.0, 0, 8, {})
            planner = store.planner("hybrid", {})
            # both processes store trials 0..7 of seed 1, and their own of seed 10 + me
            for seed in (1, 10 + me):
                store.add_run(experiment, planner, "toy", trial, seed, {"status": 4})
    """
)


def test_processes_creating_and_writing_one_database_at_once_store_every_run_once(tmp_path):
    db = tmp_path / "shared.db"
    start_at = time.time() + 1.0  # all processes start their first open together
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", WRITER, str(db), str(me), str(start_at)], stderr=subprocess.PIPE, text=True
        )
        for me in range(3)
    ]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        rows = conn.execute("SELECT trial, seed FROM runs").fetchall()
        assert conn.execute("SELECT COUNT(*) FROM experiments").fetchone()[0] == 1
        assert conn.execute("SELECT COUNT(*) FROM plannerConfigs").fetchone()[0] == 1
        assert conn.execute("SELECT value FROM rearrange_meta WHERE key = 'schema'").fetchone()[0] == "1"
    assert sorted(rows) == sorted({(t, s) for t in range(8) for s in (1, 10, 11, 12)})
