"""Researcher authentication without the web framework: the admin token's policy and failed-attempt limits.

The session itself is a random server-side id (:meth:`deskorg.web.db.Database.create_admin_session`);
this module decides which tokens are acceptable and how fast wrong ones may be tried.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import re
import threading
import time
from collections import deque

from ..errors import WeakTokenError  # noqa: F401  (re-exported: defined in deskorg.errors)

#: shortest admin token accepted (a guessable token is the researcher pages' only lock)
MIN_TOKEN_LENGTH = 16
#: least estimated strength accepted, in bits (secrets.token_urlsafe(32) has 256; 16 random hex digits 64)
MIN_TOKEN_BITS = 64
GENERATE_HINT = "deskorg study token"

#: words people build tokens from; each counts as one guess among some thousands (~12 bits), not per letter
WORDS = tuple(sorted({
    "password", "passwd", "pass", "secret", "admin", "administrator", "root", "token", "letmein", "welcome",
    "qwerty", "azerty", "asdf", "zxcv", "study", "deskorg", "desk", "research", "researcher", "science", "lab",
    "test", "testing", "demo", "example", "default", "changeme", "change", "choose", "master", "login", "user",
    "guest", "hello", "monkey", "dragon", "shadow", "sunshine", "princess", "football", "baseball", "iloveyou",
    "trustno", "access", "private", "secure", "security", "super", "server", "key", "open", "sesame", "abc",
    "bench", "pilot", "participant", "survey", "university", "summer", "winter", "spring", "autumn", "love",
    "god", "money", "freedom", "whatever", "computer", "internet", "starwars", "batman", "superman", "my",
    "the", "your", "this", "that", "and", "for", "with", "one", "two", "three", "four", "five",
}, key=lambda w: (-len(w), w)))
_LEET = str.maketrans("013457@$!", "oieastasi")
#: a QWERTY keyboard's rows, each shifted a quarter key right of the one above (as keys are); the shifted
#: symbols count as their keys (``!`` is ``1``)
_ROWS = ("1234567890-=", "qwertyuiop[]", "asdfghjkl;'", "zxcvbnm,./")
_SHIFTED = str.maketrans('!@#$%^&*()_+{}:"<>?|', "1234567890-=[];',./\\")
_KEY_AT = {ch: (r, c + 0.25 * r) for r, row in enumerate(_ROWS) for c, ch in enumerate(row)}


def _adjacent(a: str, b: str) -> bool:
    """Whether keys ``a`` and ``b`` touch on the keyboard (side by side, or diagonally in the next row)."""
    pa, pb = _KEY_AT.get(a), _KEY_AT.get(b)
    if pa is None or pb is None or a == b:
        return False
    dr, dc = abs(pa[0] - pb[0]), abs(pa[1] - pb[1])
    return (dr == 0 and dc == 1) or (dr == 1 and dc <= 1)


def token_bits(token: str) -> float:
    """A conservative estimate of the token's strength in bits (in the spirit of zxcvbn, much smaller).

    The token is read left to right as runs of the cheapest kind: a repeat of
    what came before (e.g. ``adminadmin``, ``aaaa``: ~log2 of its length), a
    sequence (``1234``, ``abcd``, ``zyx``: ~log2(52 starts x length)), a
    dictionary word, also in leetspeak (``p4ssw0rd``: ~12 bits and one per
    capital), a keyboard walk (``1q2w3e4r``, ``qazwsx``: each key touching the one before; ~log2 of
    about 44 starting keys, plus about 2.6 bits per change of direction and one per capital), or else a
    character (log2 of the alphabet its classes span).
    """
    low = token.lower().translate(_LEET)
    keys = token.lower().translate(_SHIFTED)
    classes = [r"[a-z]", r"[A-Z]", r"[0-9]", r"[^a-zA-Z0-9]"]
    alphabet = sum(n for rx, n in zip(classes, (26, 26, 10, 33)) if re.search(rx, token)) or 1
    per_char = math.log2(alphabet)
    bits, i, n = 0.0, 0, len(token)
    while i < n:
        best = (per_char, 1)  # (bits, characters covered)
        # a repeat of the text just before (period p, at least 3 characters)
        for p in range(1, i + 1):
            k = 0
            while i + k < n and token[i + k] == token[i + k - p]:
                k += 1
            if k >= 3 and (math.log2(k) + 1) / k < best[0] / best[1]:
                best = (math.log2(k) + 1, k)
        # a sequence: each character one more (or less) than the previous
        for step in (1, -1):
            k = 1
            while i + k < n and ord(token[i + k]) - ord(token[i + k - 1]) == step:
                k += 1
            if k >= 3 and (math.log2(52 * k)) / k < best[0] / best[1]:
                best = (math.log2(52 * k), k)
        # a keyboard walk: each key next to the previous one
        k, turns, last = 1, 0, None
        while i + k < n and _adjacent(keys[i + k - 1], keys[i + k]):
            a, b = _KEY_AT[keys[i + k - 1]], _KEY_AT[keys[i + k]]
            step = (b[0] - a[0], round(b[1] - a[1], 2))
            turns += last is not None and step != last
            last = step
            k += 1
        if k >= 3:
            caps = sum(ch.isupper() for ch in token[i:i + k])
            cost = math.log2(44 * k) + turns * math.log2(6) + caps
            if cost / k < best[0] / best[1]:
                best = (cost, k)
        for w in WORDS:
            if low.startswith(w, i):
                caps = sum(ch.isupper() for ch in token[i:i + len(w)])
                cost = 12 + caps
                if cost / len(w) < best[0] / best[1]:
                    best = (cost, len(w))
                break  # WORDS is longest first
        bits += best[0]
        i += best[1]
    return bits


def check_admin_token(token: str | None) -> str | None:
    """``token`` when acceptable, ``None`` when not configured; raises :class:`WeakTokenError` otherwise.

    Judged by strength, not length: at least :data:`MIN_TOKEN_LENGTH`
    characters and an estimated :data:`MIN_TOKEN_BITS` bits
    (:func:`token_bits`), so repeated (``aaaa...``), sequential (``1234...``)
    and dictionary-like (``passwordpassword``) tokens are refused.
    """
    if token is None or token == "":
        return None
    bits = 0.0
    if not token.strip():
        problem = "is blank"
    elif token != token.strip():
        problem = "starts or ends with white space"
    elif len(token) < MIN_TOKEN_LENGTH:
        problem = f"has {len(token)} characters (expected at least {MIN_TOKEN_LENGTH})"
    elif (bits := token_bits(token)) < MIN_TOKEN_BITS:
        problem = (f"is too easy to guess: about {bits:.0f} bits, built from repeats, sequences or common words "
                   f"(expected at least {MIN_TOKEN_BITS} bits, e.g. 16 random letters and digits)")
    else:
        return token
    raise WeakTokenError(f"the admin token {problem}. Generate a strong one with: "
                         f"export DESKORG_ADMIN_TOKEN=$({GENERATE_HINT})")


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
        """Count a failed attempt of ``client`` now."""
        with self._lock:
            now = self.clock()
            self._recent(client, now).append(now)
