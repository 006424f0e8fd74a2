"""SQLite plumbing of the study database, apart from what it stores: the writers' fair lock, busy errors,
and the online backup (``deskorg study backup``)."""

from __future__ import annotations

import collections
import os
import sqlite3
import tempfile
import threading
from pathlib import Path

from ..errors import DatabaseError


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


def is_busy(e: sqlite3.OperationalError) -> bool:
    text = str(e).lower()
    return "locked" in text or "busy" in text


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
