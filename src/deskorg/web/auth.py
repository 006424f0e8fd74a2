"""Researcher authentication without the web framework: the admin token's policy and failed-attempt limits.

The session itself is a random server-side id (:meth:`deskorg.web.db.Database.create_admin_session`);
this module decides which tokens are acceptable and how fast wrong ones may be tried.
"""

from __future__ import annotations

import hashlib
import hmac
import threading
import time
from collections import deque

from ..errors import WeakTokenError  # noqa: F401  (re-exported: defined in deskorg.errors)

#: shortest admin token accepted (a guessable token is the researcher pages' only lock)
MIN_TOKEN_LENGTH = 16
GENERATE_HINT = "python -c 'import secrets; print(secrets.token_urlsafe(24))'"


def check_admin_token(token: str | None) -> str | None:
    """``token`` when acceptable, ``None`` when not configured; raises :class:`WeakTokenError` otherwise."""
    if token is None or token == "":
        return None
    if not token.strip():
        problem = "is blank"
    elif token != token.strip():
        problem = "starts or ends with white space"
    elif len(token) < MIN_TOKEN_LENGTH:
        problem = f"has {len(token)} characters"
    else:
        return token
    raise WeakTokenError(f"the admin token {problem}; expected at least {MIN_TOKEN_LENGTH} characters without "
                         f"surrounding spaces. Generate one with: export DESKORG_ADMIN_TOKEN=$({GENERATE_HINT})")


def token_mark(secret: str, token: str) -> str:
    """A keyed fingerprint of the admin token, so sessions end when the token changes (never sent to clients)."""
    return hmac.new(secret.encode(), token.encode(), hashlib.sha256).hexdigest()


class FailureLimiter:
    """At most ``limit`` failed attempts per client in any ``window`` seconds; thread-safe."""

    def __init__(self, limit: int = 10, window: float = 60.0, clock=time.monotonic):
        self.limit = limit
        self.window = window
        self.clock = clock
        self._fails: dict[str, deque[float]] = {}
        self._lock = threading.Lock()

    def _recent(self, client: str, now: float) -> deque[float]:
        q = self._fails.setdefault(client, deque())
        while q and q[0] <= now - self.window:
            q.popleft()
        return q

    def wait(self, client: str) -> float:
        """Seconds until ``client`` may try again (0: now)."""
        with self._lock:
            now = self.clock()
            q = self._recent(client, now)
            if len(q) < self.limit:
                if not q:
                    self._fails.pop(client, None)
                return 0.0
            return max(0.0, q[0] + self.window - now)

    def fail(self, client: str) -> None:
        with self._lock:
            now = self.clock()
            self._recent(client, now).append(now)
