"""Group commit (web/sqlite.py): writers queued behind each other share one fsync'd commit, and each
write returns only once its commit is on disk."""

from __future__ import annotations

import sqlite3
import threading
import time

import pytest

from deskorg.errors import DatabaseError
from deskorg.web.db import Database
from deskorg.web.sqlite import FairLock


@pytest.fixture(autouse=True)
def _wide_window(monkeypatch):
    """These tests hold the first writer while the others queue: far past the usual 10 ms window."""
    import deskorg.web.sqlite as dbmod

    monkeypatch.setattr(dbmod, "GROUP_WINDOW", 60.0)
    monkeypatch.setattr(dbmod, "HEARTBEAT_FRESH", 0.0)  # every probe commits its heartbeat (tested below)


def _db(tmp_path) -> Database:
    db = Database(tmp_path / "s.sqlite")
    db.migrate()
    with db.write() as conn:
        conn.execute("CREATE TABLE t (k INTEGER PRIMARY KEY, ref INTEGER REFERENCES t (k) DEFERRABLE INITIALLY DEFERRED)")
    return db


def _commits(db: Database) -> list[str]:
    """Every COMMIT the writing connection runs from now on."""
    seen: list[str] = []
    db._writer().set_trace_callback(lambda sql: seen.append(sql) if sql.strip().upper() == "COMMIT" else None)
    return seen


def _stored(db: Database) -> set[int]:
    with sqlite3.connect(db.path) as other:  # another connection: sees committed rows only
        return {r[0] for r in other.execute("SELECT k FROM t")}


def _queued(db: Database, writers: list) -> list[threading.Thread]:
    """Start ``writers`` (callables) one after another, each queued on the write lock before the next."""
    threads = []
    for i, w in enumerate(writers):
        th = threading.Thread(target=w)
        th.start()
        threads.append(th)
        deadline = time.monotonic() + 10
        while db._write_lock.waiting() < i + 1:
            assert time.monotonic() < deadline, "a writer did not queue"
            time.sleep(0.001)
    return threads


def _holding(db: Database, k: int, out: dict):
    """A writer that inserts k, then waits (holding the lock) until released; returns (thread, held, release)."""
    held, release = threading.Event(), threading.Event()

    def run():
        try:
            with db.write() as conn:
                conn.execute("INSERT INTO t (k) VALUES (?)", (k,))
                held.set()
                release.wait(10)
            out[k] = _stored(db)  # acknowledged: already visible to another connection
        except Exception as e:  # noqa: BLE001 - the test inspects it
            out[k] = e

    th = threading.Thread(target=run)
    th.start()
    assert held.wait(10)
    return th, release


def _writer(db: Database, k: int, out: dict, ref: int | None = None, fail: bool = False):
    def run():
        try:
            with db.write() as conn:
                conn.execute("INSERT INTO t (k, ref) VALUES (?, ?)", (k, ref))
                if fail:
                    raise RuntimeError("this write's own error")
            out[k] = _stored(db)
        except Exception as e:  # noqa: BLE001
            out[k] = e
    return run


def test_queued_writes_share_one_commit_and_each_returns_after_it(tmp_path):
    db = _db(tmp_path)
    commits = _commits(db)
    out: dict = {}
    first, release = _holding(db, 1, out)
    threads = _queued(db, [_writer(db, k, out) for k in range(2, 12)])
    assert _stored(db) == set()  # nothing is committed while the group fills
    release.set()
    for th in [first, *threads]:
        th.join(10)
    assert len(commits) == 1  # eleven writes, one commit (the old code made eleven)
    for k in range(1, 12):
        assert isinstance(out[k], set) and k in out[k], out[k]  # each saw its own row stored when it returned
    assert _stored(db) == set(range(1, 12))


def test_a_failing_write_in_a_group_leaves_the_others_stored(tmp_path):
    db = _db(tmp_path)
    commits = _commits(db)
    out: dict = {}
    first, release = _holding(db, 1, out)
    threads = _queued(db, [_writer(db, 2, out, fail=True), _writer(db, 3, out)])
    release.set()
    for th in [first, *threads]:
        th.join(10)
    assert isinstance(out[2], RuntimeError)
    assert 1 in out[1] and 3 in out[3]
    assert _stored(db) == {1, 3} and len(commits) == 1


def test_a_failed_commit_fails_every_write_of_its_group_and_stores_none(tmp_path):
    db = _db(tmp_path)
    out: dict = {}
    first, release = _holding(db, 1, out)
    # 2 refers to a row that does not exist: a deferred foreign key, checked (and failing) only at COMMIT
    threads = _queued(db, [_writer(db, 2, out, ref=999), _writer(db, 3, out)])
    release.set()
    for th in [first, *threads]:
        th.join(10)
    for k in (1, 2, 3):  # none acknowledged
        assert isinstance(out[k], DatabaseError) and "nothing of it was stored" in str(out[k]), out[k]
    assert _stored(db) == set()
    with db.write() as conn:  # the database goes on working
        conn.execute("INSERT INTO t (k) VALUES (4)")
    assert _stored(db) == {4}


def test_a_lone_write_commits_at_once(tmp_path):
    db = _db(tmp_path)
    commits = _commits(db)
    with db.write() as conn:
        conn.execute("INSERT INTO t (k) VALUES (1)")
    assert _stored(db) == {1} and len(commits) == 1


def test_a_group_is_committed_once_it_is_full_even_with_writers_waiting(tmp_path, monkeypatch):
    import deskorg.web.sqlite as dbmod

    monkeypatch.setattr(dbmod, "GROUP_MAX", 3)
    db = _db(tmp_path)
    commits = _commits(db)
    out: dict = {}
    first, release = _holding(db, 1, out)
    threads = _queued(db, [_writer(db, k, out) for k in range(2, 8)])
    release.set()
    for th in [first, *threads]:
        th.join(10)
    assert _stored(db) == set(range(1, 8))
    assert len(commits) == 3  # 1-3, 4-6, 7


def test_a_group_older_than_the_window_is_committed_by_its_next_writer(tmp_path, monkeypatch):
    import deskorg.web.sqlite as dbmod

    monkeypatch.setattr(dbmod, "GROUP_WINDOW", 0.0)  # every group is "old" as soon as it is begun
    db = _db(tmp_path)
    commits = _commits(db)
    out: dict = {}
    first, release = _holding(db, 1, out)
    threads = _queued(db, [_writer(db, k, out) for k in range(2, 5)])
    release.set()
    for th in [first, *threads]:
        th.join(10)
    assert _stored(db) == set(range(1, 5)) and len(commits) == 4


def test_hand_over_passes_the_lock_only_to_a_waiter():
    lock = FairLock()
    assert lock.acquire()
    assert not lock.hand_over()  # nobody waiting: still ours
    assert not lock.acquire(timeout=0.01)
    got = threading.Event()

    def waiter():
        if lock.acquire(timeout=10):
            got.set()
            lock.release()

    th = threading.Thread(target=waiter)
    th.start()
    deadline = time.monotonic() + 10
    while lock.waiting() < 1:
        assert time.monotonic() < deadline, "the waiter did not queue"
        time.sleep(0.001)
    assert lock.hand_over() and got.wait(10)
    th.join(10)
    assert lock.acquire(timeout=1)


@pytest.mark.parametrize("where", ["inside", "after"])
def test_a_read_inside_a_write_sees_it_and_another_thread_does_not_until_commit(tmp_path, where):
    db = _db(tmp_path)
    seen = {}
    with db.write() as conn:
        conn.execute("INSERT INTO t (k) VALUES (1)")
        with db.read() as r:
            seen["inside"] = r.execute("SELECT COUNT(*) FROM t").fetchone()[0]
        th = threading.Thread(target=lambda: seen.__setitem__("other", db.read().__enter__().execute(
            "SELECT COUNT(*) FROM t").fetchone()[0]))
        th.start()
        th.join(10)
    with db.read() as r:
        seen["after"] = r.execute("SELECT COUNT(*) FROM t").fetchone()[0]
    assert seen["other"] == 0 and seen[where] == 1


def test_the_health_probe_does_not_wait_for_a_long_write_queued_behind_it(tmp_path):
    db = _db(tmp_path)
    out: dict = {}
    first, release = _holding(db, 1, out)
    at: dict = {}

    def healthz():
        at["ok"] = db.writable(timeout=5)
        at["probe"] = time.monotonic()

    def long_write():
        with db.write() as conn:
            conn.execute("INSERT INTO t (k) VALUES (2)")
            time.sleep(1.5)  # e.g. a researcher's bounded transaction, at its longest
        at["long"] = time.monotonic()

    threads = _queued(db, [healthz, long_write])
    release.set()
    for th in [first, *threads]:
        th.join(10)
    # the probe had the lock after the first write, handed it on to the long write and answered at once
    # (joining the group, it would have waited for the long write's commit)
    assert at["ok"] and at["probe"] < at["long"] - 1.0, at
    assert _stored(db) == {1, 2} and 1 in out[1]


def test_a_recent_commit_stands_for_the_heartbeat_and_a_failed_one_does_not(tmp_path, monkeypatch):
    import deskorg.web.sqlite as dbmod

    monkeypatch.setattr(dbmod, "HEARTBEAT_FRESH", 30.0)
    db = _db(tmp_path)  # its table's creation committed just now
    commits = _commits(db)
    assert [db.health() for _ in range(20)] == [None] * 20 and commits == []  # no fsync per probe
    assert "MiB of room left" in db.health(min_free=1 << 62)  # the free space is still measured each time
    other = sqlite3.connect(db.path, isolation_level=None)
    other.execute("BEGIN EXCLUSIVE")  # another process holding SQLite's write lock still shows
    try:
        assert "lock" in db.health(timeout=0.2)
    finally:
        other.rollback()
        other.close()
    assert commits == []
    db._committed = None  # as after a failed commit: the next probe writes its heartbeat again
    assert db.health() is None and commits == ["COMMIT"]
    assert db.health() is None and commits == ["COMMIT"]  # which then stands for the next ones
    monkeypatch.setattr(db, "HEARTBEAT", "INSERT INTO missing_table VALUES (?)")
    monkeypatch.setattr(dbmod, "HEARTBEAT_FRESH", 0.0)  # too old: the probe writes, and its failure shows
    assert "missing_table" in db.health()
    monkeypatch.setattr(dbmod, "HEARTBEAT_FRESH", 30.0)
    with pytest.raises(DatabaseError):
        with db.write() as conn:  # a write whose commit fails (a deferred foreign key): no proof any more
            conn.execute("INSERT INTO t (k, ref) VALUES (5, 99)")
    assert db._committed is None and "missing_table" in db.health()
