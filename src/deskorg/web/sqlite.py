"""SQLite plumbing of the study database, apart from what it stores: connections, group commit, the
writers' fair lock, the health check, errors in the deskorg family, and the online backup
(``deskorg study backup``).

:class:`Store` is what :class:`deskorg.web.db.Database` builds on.  Each thread keeps one connection for
reading and the writers share one (only the write lock's holder uses it); the database runs in WAL mode
so that readers never wait for a writer.  Every connection sets ``synchronous = FULL`` (each commit is
fsync'd, WAL included), and a write returns only after its commit; writers queued behind each other
share one commit (group commit, see :meth:`Store.write`), so one fsync carries many participants' saves
under load.

A write that fails because the disk (or the database's size limit) is full raises :class:`DatabaseFull`,
one that waited too long for a lock :class:`DatabaseBusy`, any other :class:`DatabaseError`: nothing of
it is stored.
"""

from __future__ import annotations

import collections
import os
import sqlite3
import tempfile
import threading
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ..errors import DatabaseBusy, DatabaseError, DatabaseFull

#: most writes one group commit holds, and the age (s) of a group past which the next writer commits it
#: rather than wait for more: an fsync here takes about 4 ms, a submit's writes well under 1 ms
GROUP_MAX = 64
GROUP_WINDOW = 0.010
#: free space (bytes) below which the health check fails: on the database's file system, and under its
#: size limit when one is set (``max_bytes``); a participant's save is about a kilobyte, an invite of
#: hundreds of people to a large study some megabytes
MIN_FREE = 16 << 20
#: seconds for which a successful commit (a participant's save, or an earlier probe's heartbeat) stands for
#: the health check's own: under load, probes then neither fsync nor cut a group commit short; an idle
#: server's probes (the usual every few seconds) still each commit a heartbeat
HEARTBEAT_FRESH = 1.0


class FairLock:
    """A lock granted in the order it was asked for (``threading.Lock`` lets a releasing thread take it
    straight back, so a long writer's next transaction could overtake a waiting participant).

    Each waiter sleeps on its own lock and a release hands ownership to the first one only, so a
    release wakes one thread, not all of them.
    """

    def __init__(self):
        self._mutex = threading.Lock()
        self._waiters: collections.deque[threading.Lock] = collections.deque()
        self._held = False

    def acquire(self, timeout: float = -1) -> bool:
        """Take the lock, waiting behind earlier callers at most ``timeout`` seconds (negative or None: for
        ever); returns whether it was had."""
        with self._mutex:
            if not self._held and not self._waiters:
                self._held = True
                return True
            me = threading.Lock()
            me.acquire()
            self._waiters.append(me)
        if me.acquire(timeout=-1 if timeout is None or timeout < 0 else timeout):
            return True  # handed over by release()
        with self._mutex:
            if me in self._waiters:
                self._waiters.remove(me)
                return False
        return True  # release() handed it over just as the wait timed out

    def release(self) -> None:
        """Let go: the first waiter (if any) holds the lock now."""
        with self._mutex:
            if self._waiters:
                self._waiters.popleft().release()  # ownership passes on; _held stays True
            else:
                self._held = False

    def waiting(self) -> int:
        """How many threads wait for the lock now."""
        with self._mutex:
            return len(self._waiters)

    def hand_over(self) -> bool:
        """Pass the lock to the first waiter and return True; with nobody waiting, keep it and return False.

        One step under the mutex, so a waiter that gives up meanwhile cannot leave the lock held by no one
        (group commit relies on it: the next holder commits what the last one left open).
        """
        with self._mutex:
            if self._waiters:
                self._waiters.popleft().release()
                return True
            return False


def is_busy(e: sqlite3.Error) -> bool:
    """Whether ``e`` says that another connection holds a lock (SQLITE_BUSY, SQLITE_LOCKED)."""
    code = getattr(e, "sqlite_errorcode", None)
    if code is not None and code & 0xFF in (sqlite3.SQLITE_BUSY, sqlite3.SQLITE_LOCKED):
        return True
    text = str(e).lower()
    return isinstance(e, sqlite3.OperationalError) and ("locked" in text or "busy" in text)


def is_full(e: sqlite3.Error) -> bool:
    """Whether ``e`` says that the disk or the database's size limit is full (SQLITE_FULL, ENOSPC)."""
    code = getattr(e, "sqlite_errorcode", None)
    if code is not None and code & 0xFF == sqlite3.SQLITE_FULL:
        return True
    text = str(e).lower()
    return "database or disk is full" in text or "no space left" in text


def family_error(path: str, e: sqlite3.Error, doing: str = "a write failed") -> DatabaseError:
    """``e`` as the deskorg error it means, naming the database: full, busy, or else a database error."""
    if is_full(e):
        return DatabaseFull(f"database {path}: {doing}: the disk or the database's size limit is full ({e}); "
                            "nothing of it was stored")
    if is_busy(e):
        return DatabaseBusy(f"database {path} is locked by another connection ({e})")
    return DatabaseError(f"database {path}: {doing} ({e}); nothing of it was stored")


class _Group:
    """Writes committed together (see :meth:`Store.write`)."""

    def __init__(self, conn: sqlite3.Connection):
        self.conn = conn
        self.began = time.monotonic()
        self.writes = 0
        self.done = threading.Event()
        self.error: DatabaseError | None = None
        self.cause: sqlite3.Error | None = None  # what a member's failure did to the whole transaction


def _failed(group: _Group) -> DatabaseError:
    """The error a failed group's writers raise (set by :meth:`Store._finish`)."""
    return group.error


class Store:
    """Connections to the SQLite database at ``path``, group-committed writes and the health check.

    ``timeout``: seconds a read or write waits for a lock before :class:`DatabaseBusy`.  ``max_bytes``: a
    size limit for the database file (``PRAGMA max_page_count`` on every connection; None: the disk's
    size), past which writes raise :class:`DatabaseFull`.
    """

    #: the health check's read (a subclass names one of its tables: a replaced, empty file then fails it)
    PING = "SELECT COUNT(*) FROM sqlite_master"
    #: the health check's write (one parameter: the time); a subclass with its own tables may write there
    HEARTBEAT = "PRAGMA user_version = user_version"

    def __init__(self, path: str | os.PathLike, timeout: float = 5.0, max_bytes: int | None = None):
        self.path = str(path)
        self.timeout = timeout
        self.max_bytes = max_bytes
        # Writers of this process queue here rather than in SQLite's busy handler, which polls with
        # sleeps of up to 100 ms and so gives long, unfair waits under many concurrent writers.
        self._write_lock = FairLock()
        self._local = threading.local()
        self._wconn: tuple[sqlite3.Connection, int | None] | None = None  # see _writer
        self._open: _Group | None = None  # the group transaction being filled (see write)
        self._committed: float | None = None  # time.monotonic() of the last commit, None after a failed one

    def connect(self, timeout: float | None = None) -> sqlite3.Connection:
        """A new connection in autocommit mode (we issue BEGIN/COMMIT), rows as :class:`sqlite3.Row`, foreign
        keys on, ``synchronous = FULL`` and the size limit set."""
        timeout = self.timeout if timeout is None else timeout
        conn = sqlite3.connect(self.path, timeout=timeout, isolation_level=None, check_same_thread=False)
        conn.row_factory = sqlite3.Row
        conn.execute("PRAGMA foreign_keys = ON")
        conn.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
        # Explicit, not this build's default: the docs promise that an acknowledged write is on disk.
        conn.execute("PRAGMA synchronous = FULL")
        if self.max_bytes is not None:
            page = conn.execute("PRAGMA page_size").fetchone()[0]
            conn.execute(f"PRAGMA max_page_count = {max(1, int(self.max_bytes) // page)}")
        return conn

    def _reader(self) -> sqlite3.Connection:
        """This thread's reading connection, reopened when the file was replaced or removed.

        Opening a connection costs about as much as the queries of a page, and a
        request makes several reads; each statement still sees the latest commit
        (autocommit: no read transaction outlives its statement).
        """
        try:
            ino = os.stat(self.path).st_ino
        except OSError:
            ino = None
        cached = getattr(self._local, "reader", None)
        if cached is not None and ino is not None and cached[1] == ino:
            return cached[0]
        if cached is not None:
            cached[0].close()
        conn = self.connect()
        self._local.reader = (conn, ino)
        return conn

    @contextmanager
    def read(self) -> Iterator[sqlite3.Connection]:
        """A connection for reading (each statement sees committed data).  Raises :class:`DatabaseBusy` or
        :class:`DatabaseError` when SQLite fails.

        Within this thread's :meth:`write` block it is that block's connection, so the read sees the
        transaction (and leaves it open)."""
        writing = getattr(self._local, "writing", None)
        conn = writing or self._reader()
        try:
            yield conn
        except sqlite3.Error as e:
            if writing is not None:
                raise  # the write block's own: write() turns it into a family error
            raise family_error(self.path, e, "a read failed") from None
        finally:
            if writing is None and conn.in_transaction:  # never keep a snapshot (or a lock) past the block
                conn.rollback()

    @contextmanager
    def write(self, timeout: float | None = None) -> Iterator[sqlite3.Connection]:
        """One write: all of the block's changes stored when it returns, none on any exception.

        Group commit: the writers of this process queue on one fair lock; each runs its block in a
        savepoint of a transaction shared with the writers queued behind it, and the last of them
        (or the one that finds the group at :data:`GROUP_MAX` writes or :data:`GROUP_WINDOW` seconds
        old) commits the lot with one fsync.  The block's ``with`` returns only after that commit, so
        an acknowledged write is on disk; a block that raises is rolled back to its savepoint and
        leaves the others' writes alone; a failed commit fails every write of its group.

        Raises :class:`DatabaseBusy` when the write lock is not had within the timeout (or another
        process holds SQLite's), :class:`DatabaseFull` when the disk or the size limit is full,
        :class:`DatabaseError` when SQLite fails otherwise; an exception of the block's own (a deskorg
        error) passes through, its changes undone.
        """
        timeout = self.timeout if timeout is None else timeout
        if not self._write_lock.acquire(timeout=timeout):
            raise DatabaseBusy(f"database {self.path}: another write of this server took over {timeout:g} s")
        group = None
        try:
            group = self._group(timeout)
            conn = group.conn
            self._sql(group, "SAVEPOINT member")
            self._local.writing = conn
            try:
                yield conn
            except BaseException as e:
                self._local.writing = None
                if isinstance(e, sqlite3.Error):
                    group.cause = e  # e.g. SQLITE_FULL, which may have rolled the whole transaction back
                self._sql(group, "ROLLBACK TO member")
                self._sql(group, "RELEASE member")
                if isinstance(e, sqlite3.Error):
                    raise family_error(self.path, e) from None
                raise
            self._local.writing = None
            self._sql(group, "RELEASE member")
            group.writes += 1
        finally:
            self._end_turn(group)
        group.done.wait()  # the commit, by this thread or a later one of the group
        if group.error is not None:
            raise _failed(group)

    def _group(self, timeout: float) -> _Group:
        """The open group transaction, begun now when there is none (the write lock is held)."""
        if self._open is not None:
            return self._open
        try:
            conn = self._writer()
            conn.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
            # IMMEDIATE takes SQLite's write lock up front, so read-then-write blocks cannot interleave
            # with another process's writes.
            conn.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as e:
            raise family_error(self.path, e, "a write could not begin") from None
        self._open = _Group(conn)
        return self._open

    def _writer(self) -> sqlite3.Connection:
        """The process's writing connection (only the write lock's holder uses it), reopened when the file
        was replaced or removed."""
        try:
            ino = os.stat(self.path).st_ino
        except OSError:
            ino = None
        if self._wconn is not None and (ino is None or self._wconn[1] != ino):
            self._wconn[0].close()
            self._wconn = None
        if self._wconn is None:
            self._wconn = (self.connect(), ino)
        return self._wconn[0]

    def _sql(self, group: _Group, statement: str) -> None:
        """A savepoint statement of the group's transaction; when it fails, or SQLite rolled the whole
        transaction back (it may, on some errors), the group fails: none of its writes are stored."""
        try:
            group.conn.execute(statement)
            failed = None if group.conn.in_transaction else (
                group.cause or sqlite3.OperationalError("the transaction was rolled back"))
        except sqlite3.Error as e:
            failed = group.cause or e
        if failed is not None:
            self._finish(group, failed)
            raise _failed(group) from None

    def _end_turn(self, group: _Group | None, commit: bool = False) -> None:
        """Commit the group (at once with ``commit``), or hand the write lock to the next writer, who joins
        it; then let go."""
        try:
            if group is not None and group is self._open:
                full = commit or group.writes >= GROUP_MAX or time.monotonic() - group.began >= GROUP_WINDOW
                if not full and self._write_lock.hand_over():
                    return  # the next writer holds the lock (and the open transaction) now
                self._finish(group, None)
        except BaseException:
            self._write_lock.release()
            raise
        self._write_lock.release()

    def _finish(self, group: _Group, error: sqlite3.Error | None) -> None:
        """Commit the group (``error`` None) or roll it back, and wake its writers."""
        try:
            if error is None:
                try:
                    group.conn.execute("COMMIT")
                except sqlite3.Error as e:
                    error = e
            if group.conn.in_transaction:
                try:
                    group.conn.rollback()
                except sqlite3.Error:
                    pass
        finally:
            if error is not None:
                group.error = family_error(self.path, error)
            self._committed = time.monotonic() if error is None else None
            self._open = None
            group.done.set()

    # --- health ---------------------------------------------------------------------------

    def ping(self) -> bool:
        """Whether the database answers a query."""
        try:
            with self.read() as conn:
                conn.execute(self.PING).fetchone()
            return True
        except (sqlite3.Error, DatabaseError):
            return False

    def writable(self, timeout: float | None = None) -> bool:
        """Whether a write can be made now: :meth:`health` found nothing wrong."""
        return self.health(timeout) is None

    def health(self, timeout: float | None = None, min_free: int = MIN_FREE) -> str | None:
        """Why the database cannot take writes now, or None when it can: it answers a read, a write
        (:attr:`HEARTBEAT`) is committed within ``timeout`` seconds (default: the timeout a
        write would wait), and at least ``min_free`` bytes are free on its file system and under its size
        limit.

        The heartbeat joins the group it finds open and commits it at once, without waiting for the
        writers queued behind it (a probe behind which a long researcher write queued would otherwise wait
        for that write too).  A commit of this store in the last :data:`HEARTBEAT_FRESH` seconds, with no
        failed one since, stands for the heartbeat: the probe then still takes the write lock (this
        server's, then SQLite's: ``BEGIN IMMEDIATE`` and a rollback when no group is open) and measures the
        free space, but writes nothing and leaves an open group to its writers, so it costs no fsync.
        """
        timeout = self.timeout if timeout is None else timeout
        if not self.ping():
            return "the database does not answer a read"
        if not self._write_lock.acquire(timeout=timeout):
            return f"another write of this server held the database over {timeout:g} s"
        last = self._committed
        if last is not None and time.monotonic() - last < HEARTBEAT_FRESH:
            return self._lock_probe(timeout, min_free)
        group = None
        try:
            group = self._group(timeout)
            conn = group.conn
            conn.execute("SAVEPOINT heartbeat")
            try:
                conn.execute(self.HEARTBEAT, (repr(time.time()),))
                conn.execute("RELEASE heartbeat")
            except sqlite3.Error as e:
                group.cause = e
                self._sql(group, "ROLLBACK TO heartbeat")
                self._sql(group, "RELEASE heartbeat")
                raise
            room = self._room(conn)
        except (sqlite3.Error, DatabaseError) as e:
            self._end_turn(group)
            group = None
            return str(e if isinstance(e, DatabaseError) else family_error(self.path, e, "the health check's write"))
        finally:
            if group is not None:
                self._end_turn(group, commit=True)
        if group is not None and group.error is not None:
            return str(group.error)
        return self._short_of_room(room, min_free)

    def _lock_probe(self, timeout: float, min_free: int) -> str | None:
        """:meth:`health` after a fresh commit, the write lock held: SQLite's lock and the free space, no write."""
        group = self._open  # handed over by a writer: its writers' commit is theirs, as without the probe
        conn = None
        try:
            if group is None:
                conn = self._writer()
                conn.execute(f"PRAGMA busy_timeout = {int(timeout * 1000)}")
                conn.execute("BEGIN IMMEDIATE")  # another process's lock shows here, as it would to a write
                conn.execute("ROLLBACK")  # nothing written: nothing to fsync
            else:
                conn = group.conn
            room = self._room(conn)
        except sqlite3.Error as e:
            if group is None and conn is not None and conn.in_transaction:
                conn.rollback()
            return str(family_error(self.path, e, "the health check"))
        finally:
            self._end_turn(group)  # none: let go; a group: hand it on, or commit it as its last writer would
        if group is not None and group.error is not None:
            return str(group.error)
        return self._short_of_room(room, min_free)

    @staticmethod
    def _short_of_room(room: int, min_free: int) -> str | None:
        if room < min_free:
            return (f"the database has {room / 2**20:.1f} MiB of room left on its disk or under its size limit "
                    f"(expected at least {min_free / 2**20:.0f} MiB)")
        return None

    def _room(self, conn: sqlite3.Connection) -> int:
        """Bytes left for the database: free on its file system, and under its size limit (max_page_count)."""
        try:
            st = os.statvfs(os.path.dirname(os.path.abspath(self.path)))
            room = st.f_bavail * st.f_frsize
        except (AttributeError, OSError):  # no statvfs (Windows): the size limit only
            room = 1 << 62
        page = conn.execute("PRAGMA page_size").fetchone()[0]
        limit = conn.execute("PRAGMA max_page_count").fetchone()[0]
        used = conn.execute("PRAGMA page_count").fetchone()[0] - conn.execute("PRAGMA freelist_count").fetchone()[0]
        return min(room, max(0, limit - used) * page)


def backup_database(path: str | os.PathLike, output: str | os.PathLike) -> int:
    """Copy the study database at ``path`` to ``output`` with SQLite's online backup (consistent while a
    server writes), into a 0600 temporary file beside ``output`` renamed over it at the end; returns its size.

    ``sqlite3 study.sqlite ".backup copy"`` would create the copy with the umask's mode (usually 0644),
    though it holds every participant's token and the cookie secret.  Raises :class:`DatabaseError`.
    """
    out = Path(output)
    if not out.parent.exists():
        raise DatabaseError(f"backup {out}: directory {out.parent} does not exist")
    if os.path.abspath(out) == os.path.abspath(path):
        raise DatabaseError(f"backup {out}: that is the database itself; expected another file")
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)  # mkstemp: mode 0600
    os.close(fd)
    try:
        src = sqlite3.connect(f"file:{Path(path).resolve()}?mode=ro", uri=True, timeout=30)
        try:
            dst = sqlite3.connect(tmp)
            try:
                src.backup(dst)
                dst.execute("PRAGMA journal_mode = DELETE")  # a single self-contained file
            finally:
                dst.close()
        finally:
            src.close()
        os.chmod(tmp, 0o600)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, out)
    except sqlite3.Error as e:
        raise DatabaseError(f"backup of {path} -> {out}: {e}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out.stat().st_size
