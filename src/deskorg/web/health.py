"""One health check at a time, shared by the probes that arrive while it runs (``GET /healthz``).

Framework-free (asyncio and anyio only): :func:`deskorg.web.app.create_app` wraps the database's
:meth:`~deskorg.web.sqlite.Store.health` in a :class:`SharedCheck`.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import Callable

import anyio
import anyio.to_thread

log = logging.getLogger("deskorg.web")


class SharedCheck:
    """Run the blocking ``check`` (it returns why the service is unhealthy, or None) for the probes.

    A probe arriving while a check runs waits for that check instead of starting another: however many
    monitors poll at once there is one check (one heartbeat write) in flight.  Each probe waits at most
    ``deadline`` seconds from its own arrival, then answers that the check did not finish.  A check that
    overruns is never abandoned: it keeps its place until its thread returns, so the probes after it wait
    for it too rather than start a second check queued behind the first on the same lock (which would fail
    for the first one's reason, and pile up threads while the disk is stuck).  The check runs on a thread
    of its own (not the pool the routes' handlers share), so waiting writers do not delay it.
    """

    def __init__(self, check: Callable[[], str | None], deadline: float):
        self.check = check
        self.deadline = deadline
        #: probes waiting for the check in flight now (0 when none runs)
        self.waiting = 0
        self._task: asyncio.Task | None = None
        self._started = 0.0
        self._limiter = anyio.CapacityLimiter(1)

    @property
    def running(self) -> bool:
        """Whether a check is in flight (perhaps past every waiting probe's deadline)."""
        return self._task is not None and not self._task.done()

    async def probe(self) -> str | None:
        """Why the service is unhealthy, or None: the answer of the check in flight, else of a new one."""
        task = self._task
        if task is None or task.done() or task.get_loop() is not asyncio.get_running_loop():
            # (a task of another event loop: a test client's finished loop left it behind)
            task = self._task = asyncio.ensure_future(self._run())
            self._started = time.monotonic()
        self.waiting += 1
        try:
            return await asyncio.wait_for(asyncio.shield(task), self.deadline)
        except asyncio.TimeoutError:
            return (f"the health check did not finish within {self.deadline:g} s (it has run "
                    f"{time.monotonic() - self._started:.1f} s: the database or its disk is stuck or very slow)")
        finally:
            self.waiting -= 1

    async def _run(self) -> str | None:
        try:
            # abandoned only when its event loop shuts down (waiters are shielded from it): a stuck fsync
            # must not hold up the server's exit
            return await anyio.to_thread.run_sync(self.check, limiter=self._limiter, abandon_on_cancel=True)
        except Exception as e:  # a check that raises says the service is unhealthy, with what it raised
            log.exception("the health check raised")
            return f"the health check failed: {type(e).__name__}: {e}"
        finally:
            if self._task is asyncio.current_task():
                self._task = None
