"""The study database: what it stores (studies, participants, their desks, ratings and survey), schema
migrated on open, every write all or nothing.

All SQL is parameterised.  Connections, group commit, the writers' fair lock, the health check and the
online backup are :mod:`.sqlite`'s (:class:`~deskorg.web.sqlite.Store`, which :class:`Database` extends);
the tables and their versions are in :mod:`.schema`; which catalogue items each participant's scenes
hold (the study's design) is :mod:`.design`'s.  A long researcher write (inviting hundreds of people to
a study of a thousand scenes) is split into bounded transactions, each well under a second, so
participants' saves interleave.  A database file is created readable by its owner only, and SQLite gives
its ``-wal``/``-shm`` files the same permissions.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import secrets
import sqlite3
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Sequence

from ..core.catalogue import load_catalogue
from ..core.domain import Desk, DeskObject
from ..core.packing import STUDY_DESK
from ..core.reading import hidden_characters
from ..core.scenefile import OBJECT_KEYS, object_to_dict
from ..errors import DatabaseBusy, DatabaseError, DatabaseFull, InputError, Locked  # noqa: F401  (re-exported)
from .design import scene_items_of
from .schema import MIGRATIONS, SCHEMA_VERSION, statements
from .sqlite import Store, backup_database  # noqa: F401  (re-exported)

log = logging.getLogger("deskorg.web")

#: largest seed a study accepts: the survey's models take ``random_state`` in [0, 2**32 - 1]
MAX_SEED = 2**32 - 1
#: rows one bounded transaction writes at most (about 0.1 s here), so a participant's save waits little
ROWS_PER_TRANSACTION = 2000


def control_characters(text: str) -> list[str]:
    """:func:`deskorg.core.reading.hidden_characters` of ``text``, whitespace included (a name is one line), as
    ``\\u202e``-style escapes for a message."""
    return [ascii(ch)[1:-1] for ch in hidden_characters(text, whitespace=False)]


def check_name(what: str, text: str, limit: int) -> str:
    """``text`` stripped when it is 1..limit characters of plain text; raises :class:`InputError` naming ``what``.

    U+FFFD counts as a control character: it is what a decoder puts where the bytes were not valid UTF-8.
    """
    if not isinstance(text, str):
        raise InputError(f"{what} {text!r}: expected text")
    text = text.strip()
    if not text or len(text) > limit:
        raise InputError(f"{what} {text[:40]!r}: expected 1-{limit} characters")
    bad = control_characters(text)
    if bad:
        raise InputError(f"{what} {ascii(text[:40])}: contains invisible or control characters {', '.join(bad)} "
                         "(they can hide or reorder what it shows); expected plain text")
    return text


def catalogue_name_problems(catalogue: Sequence[DeskObject]) -> list[str]:
    """Why the ids and names of ``catalogue``'s objects are not plain text (empty: they all are): the pages
    show them, and a bidirectional override (U+202E) or a zero-width character would hide or reorder them."""
    out = []
    for it in catalogue:
        for field, text in (("id", it.id), ("name", it.name)):
            bad = control_characters(text) if isinstance(text, str) else []
            if bad:
                out.append(f"object {ascii(it.id)[1:-1][:40]}: {field} contains invisible or control characters "
                           f"{', '.join(bad)} (they can hide or reorder what it shows); expected plain text")
    return out


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


@dataclass(frozen=True)
class Study:
    """A study as created: its settings, catalogue and desk (it never changes once created)."""

    id: int
    name: str
    created_at: str
    catalogue: tuple[DeskObject, ...]
    scenes_per_participant: int
    objects_per_scene: int
    survey_scenes: int
    seed: int
    desk: Desk

    def item(self, item_id: str) -> DeskObject:
        """The catalogue item ``item_id``; raises :class:`InputError` naming it when the catalogue has none."""
        for it in self.catalogue:
            if it.id == item_id:
                return it
        raise InputError(f"study {self.id}: no catalogue item {item_id!r}")


@dataclass(frozen=True)
class Participant:
    """A participant of a study: their secret token, label, position (order of invitation) and when they consented,
    rated, were locked, expired and finished.
    """

    id: int
    study_id: int
    token: str
    label: str
    position: int
    created_at: str
    consented_at: str | None
    rated_at: str | None
    locked_at: str | None = None
    expired_at: str | None = None
    done_at: str | None = None


@dataclass(frozen=True)
class Progress:
    """Where a participant stands: what is done and what comes next."""

    consented: bool
    rated: bool
    scenes_total: int
    scenes_done: int
    next_scene: int | None  # the first scene not yet submitted
    survey_total: int
    survey_done: int
    next_survey: int | None  # the first survey desk not yet rated
    locked: bool = False  # desks and object ratings are final (see Database.submit_scene)
    done: bool = False  # survey ratings are final too (see Database.rate_survey)

    @property
    def scenes_complete(self) -> bool:
        """Whether every desk is saved."""
        return self.scenes_done >= self.scenes_total


def _item_to_json(it: DeskObject) -> dict[str, Any]:
    return object_to_dict(it)


def _item_from_json(raw: dict[str, Any]) -> DeskObject:
    # Items were validated by load_catalogue when the study was created; this only rebuilds them.
    known = {k: raw[k] for k in OBJECT_KEYS if k in raw and k != "polygon"}
    extra = {k: v for k, v in raw.items() if k not in OBJECT_KEYS}
    return DeskObject(**known, extra=extra)


#: a participant's progress (see Database.progress); every count is over their own rows (indexed by participant)
_PROGRESS = """
SELECT p.consented_at, p.rated_at, p.locked_at, p.done_at,
  (SELECT COUNT(*) FROM scenes WHERE participant_id = :p) AS scenes_total,
  (SELECT COUNT(*) FROM placements WHERE participant_id = :p) AS scenes_done,
  (SELECT MIN(s.n) FROM scenes s WHERE s.participant_id = :p
     AND NOT EXISTS (SELECT 1 FROM placements pl WHERE pl.participant_id = :p AND pl.n = s.n)) AS next_scene,
  (SELECT COUNT(*) FROM survey_items WHERE participant_id = :p) AS survey_total,
  (SELECT COUNT(*) FROM survey_items WHERE participant_id = :p AND rating IS NULL) AS survey_open,
  (SELECT MIN(position) FROM survey_items WHERE participant_id = :p AND rating IS NULL) AS next_survey
FROM participants p WHERE p.id = :p
"""


class Database(Store):
    """The study database at ``path``; :meth:`migrate` brings its schema up to date.

    ``timeout`` and ``max_bytes``: see :class:`deskorg.web.sqlite.Store`.  Every method raises
    :class:`DatabaseBusy`, :class:`DatabaseFull` or :class:`DatabaseError` when SQLite fails, and an
    :class:`~deskorg.errors.InputError` naming the value for a bad argument (an unknown study or
    participant, a bad setting or name).
    """

    PING = "SELECT version FROM schema_version"
    HEARTBEAT = ("INSERT INTO meta (key, value) VALUES ('heartbeat', ?)"
                 " ON CONFLICT (key) DO UPDATE SET value = excluded.value")

    def __init__(self, path: str | Path, timeout: float = 5.0, max_bytes: int | None = None):
        super().__init__(path, timeout=timeout, max_bytes=max_bytes)
        self._studies: dict[int, Study] = {}  # a study never changes once created

    def migrate(self, create: bool = True) -> int:
        """Create or upgrade the schema; returns the version.  Raises :class:`DatabaseError` when unusable.

        A database with tables but no ``schema_version`` is not a deskorg study
        and is refused (nothing is added to it); so is any database without one
        when ``create`` is false (an export reads an existing study).
        """
        parent = Path(self.path).parent
        if not parent.exists():
            raise DatabaseError(f"database {self.path}: directory {parent} does not exist")
        if create and not os.path.exists(self.path):
            try:  # owner-only from the start: it holds every participant's token and the cookie secret
                os.close(os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
            except FileExistsError:
                pass
            except OSError as e:
                raise DatabaseError(f"database {self.path}: cannot create ({e.strerror})") from None
        try:
            conn = self.connect()
        except sqlite3.Error as e:
            raise DatabaseError(f"database {self.path}: cannot open ({e})") from None
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if "schema_version" not in tables and (tables or not create):
                listed = f" (it has tables {', '.join(sorted(tables)[:5])})" if tables else " (it is empty)"
                raise DatabaseError(f"database {self.path}: not a deskorg study database{listed}; "
                                    "expected one made by `deskorg study serve`")
            conn.execute("PRAGMA journal_mode = WAL")
            conn.execute("BEGIN IMMEDIATE")
            try:
                conn.execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
                row = conn.execute("SELECT version FROM schema_version").fetchone()
                version = row[0] if row else 0
                if row is None:
                    conn.execute("INSERT INTO schema_version (version) VALUES (0)")
                if version > SCHEMA_VERSION:
                    raise DatabaseError(f"database {self.path}: schema version {version} is newer than this "
                                        f"deskorg understands ({SCHEMA_VERSION}); upgrade deskorg")
                for v in range(version, SCHEMA_VERSION):
                    for stmt in statements(MIGRATIONS[v]):
                        conn.execute(stmt)
                conn.execute("UPDATE schema_version SET version = ?", (SCHEMA_VERSION,))
                if conn.execute("SELECT 1 FROM meta WHERE key = 'session_secret'").fetchone() is None:
                    conn.execute("INSERT INTO meta (key, value) VALUES ('session_secret', ?)",
                                 (secrets.token_urlsafe(32),))
            except BaseException:
                conn.execute("ROLLBACK")
                raise
            conn.execute("COMMIT")
            return SCHEMA_VERSION
        except sqlite3.DatabaseError as e:
            raise DatabaseError(f"database {self.path}: {e}") from None
        finally:
            conn.close()

    def meta(self, key: str) -> str | None:
        """The value stored under ``key`` in ``meta`` (e.g. the session-signing secret), or None."""
        with self.read() as conn:
            row = conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return row[0] if row else None

    # --- studies ----------------------------------------------------------------------

    def create_study(self, name: str, catalogue: Sequence[DeskObject] | None = None, scenes_per_participant: int = 30,
                     objects_per_scene: int = 7, survey_scenes: int = 5, seed: int = 0,
                     desk: Desk = STUDY_DESK) -> int:
        """Create a study; returns its id.  Raises :class:`InputError` naming a bad setting (the name, a count,
        the seed, a catalogue object whose id or name is not plain text)."""
        name = check_name("study name", name, 200)
        for field, value, low, high in (("scenes per participant", scenes_per_participant, 1, 1000),
                                        ("objects per scene", objects_per_scene, 1, 50),
                                        ("survey scenes", survey_scenes, 0, 1000)):
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise InputError(f"{field} {value!r}: expected a whole number from {low} to {high}")
        if survey_scenes > scenes_per_participant:
            raise InputError(f"survey scenes {survey_scenes}: expected at most the scenes per participant "
                             f"({scenes_per_participant})")
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise InputError(f"seed {str(seed)[:30]}: expected a whole number from 0 to {MAX_SEED} "
                             "(the survey's models take seeds in that range)")
        catalogue = tuple(load_catalogue() if catalogue is None else catalogue)
        bad = catalogue_name_problems(catalogue)
        if bad:
            raise InputError("catalogue: " + "; ".join(bad))
        cat_json = json.dumps([_item_to_json(it) for it in catalogue], ensure_ascii=False)
        with self.write() as conn:
            cur = conn.execute(
                "INSERT INTO studies (name, created_at, catalogue_json, scenes_per_participant, objects_per_scene,"
                " survey_scenes, seed, desk_width, desk_depth) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (name, now(), cat_json, scenes_per_participant, objects_per_scene, survey_scenes, seed,
                 desk.width, desk.depth))
            return int(cur.lastrowid)

    @staticmethod
    def _study(row) -> Study:
        cat = tuple(_item_from_json(r) for r in json.loads(row["catalogue_json"]))
        return Study(id=row["id"], name=row["name"], created_at=row["created_at"], catalogue=cat,
                     scenes_per_participant=row["scenes_per_participant"], objects_per_scene=row["objects_per_scene"],
                     survey_scenes=row["survey_scenes"], seed=row["seed"],
                     desk=Desk(row["desk_width"], row["desk_depth"]))

    def study(self, study_id: int) -> Study | None:
        """Study ``study_id``, or None when there is none (cached: a study never changes)."""
        if study_id in self._studies:
            return self._studies[study_id]
        with self.read() as conn:
            row = conn.execute("SELECT * FROM studies WHERE id = ?", (study_id,)).fetchone()
        if row is None:
            return None
        return self._studies.setdefault(study_id, self._study(row))

    def studies(self) -> list[Study]:
        """Every study, oldest first."""
        with self.read() as conn:
            rows = conn.execute("SELECT * FROM studies ORDER BY id").fetchall()
        return [self._study(r) for r in rows]

    # --- participants -----------------------------------------------------------------

    def invite(self, study_id: int, count: int = 1, labels: Sequence[str] | None = None) -> list[Participant]:
        """Add participants (``labels`` or ``count`` numbered ones), each with an unguessable token.

        Each participant's scenes are drawn here (:func:`deskorg.web.design.scene_items_of`), from the
        study's seed and the participant's position, so a study's scenes are reproducible.  Raises
        :class:`InputError` for an unknown study, a bad count, or labels that are not plain text, repeat,
        or are already used in the study (then no one is added).
        """
        study = self.study(study_id) if isinstance(study_id, int) else None
        if study is None:
            raise InputError(f"study {study_id!r}: no such study")
        labels = [lb.strip() for lb in labels if isinstance(lb, str) and lb.strip()] if labels else None
        if labels is None and (isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 1000):
            raise InputError(f"count {count!r}: expected a whole number from 1 to 1000")
        if labels is not None:
            labels = [check_name("participant label", lb, 100) for lb in labels]
            dup = sorted({lb for lb in labels if labels.count(lb) > 1})
            if dup:
                raise InputError(f"participant labels {', '.join(dup)} appear twice; expected unique labels")
        names = labels if labels is not None else [None] * count
        if labels is not None:  # checked up front too, so that a clash refuses the invite before any is added
            with self.read() as conn:
                taken = {r[0] for r in conn.execute("SELECT label FROM participants WHERE study_id = ?",
                                                    (study_id,))}
            clash = sorted(set(labels) & taken)
            if clash:
                raise InputError(f"participant labels {', '.join(clash)} are already used in this study")
        # Bounded transactions: each adds whole participants (a participant and all their scenes, or
        # nothing), about ROWS_PER_TRANSACTION rows at a time, so participants' saves are never held up
        # for long; an interrupted invite leaves those added so far, each complete.
        per_txn = max(1, ROWS_PER_TRANSACTION // (study.scenes_per_participant + 1))
        out: list[Participant] = []
        for first in range(0, len(names), per_txn):
            out += self._invite_some(study, names[first:first + per_txn])
        self.audit("invite", study_id, None, f"{len(out)} participants")
        return out

    def _invite_some(self, study: Study, names: Sequence[str | None]) -> list[Participant]:
        out = []
        with self.write() as conn:
            study_id = study.id
            start = conn.execute("SELECT COALESCE(MAX(position), 0) FROM participants WHERE study_id = ?",
                                 (study_id,)).fetchone()[0]
            taken = {r[0] for r in conn.execute("SELECT label FROM participants WHERE study_id = ?", (study_id,))}
            clash = sorted(set(n for n in names if n is not None) & taken)
            if clash:
                raise InputError(f"participant labels {', '.join(clash)} are already used in this study")
            for i, label in enumerate(names):
                pos = start + i + 1
                if label is None:
                    label = f"p{pos:02d}"
                    while label in taken:
                        label += "x"
                taken.add(label)
                token = secrets.token_urlsafe(24)
                created = now()
                cur = conn.execute(
                    "INSERT INTO participants (study_id, token, label, position, created_at) VALUES (?, ?, ?, ?, ?)",
                    (study_id, token, label, pos, created))
                pid = int(cur.lastrowid)
                rows = [(pid, n, json.dumps(items)) for n, items in enumerate(scene_items_of(study, pos), start=1)]
                conn.executemany("INSERT INTO scenes (participant_id, n, items_json) VALUES (?, ?, ?)", rows)
                out.append(Participant(pid, study_id, token, label, pos, created, None, None))
        return out

    @staticmethod
    def _participant(row) -> Participant:
        return Participant(**{k: row[k] for k in Participant.__dataclass_fields__})

    def participant_by_token(self, token: str) -> Participant | None:
        """The participant whose link holds ``token``, or None."""
        with self.read() as conn:
            row = conn.execute("SELECT * FROM participants WHERE token = ?", (token,)).fetchone()
        return self._participant(row) if row else None

    def participants(self, study_id: int) -> list[Participant]:
        """A study's participants in invitation order."""
        with self.read() as conn:
            rows = conn.execute("SELECT * FROM participants WHERE study_id = ? ORDER BY position",
                                (study_id,)).fetchall()
        return [self._participant(r) for r in rows]

    def consent(self, participant_id: int) -> None:
        """Record consent (the first time only)."""
        with self.write() as conn:
            conn.execute("UPDATE participants SET consented_at = COALESCE(consented_at, ?) WHERE id = ?",
                         (now(), participant_id))

    def progress(self, participant_id: int) -> Progress:
        """Where the participant stands, read in one query (so in one snapshot)."""
        with self.read() as conn:
            r = conn.execute(_PROGRESS, {"p": participant_id}).fetchone()
        return Progress(consented=r["consented_at"] is not None, rated=r["rated_at"] is not None,
                        scenes_total=r["scenes_total"], scenes_done=r["scenes_done"], next_scene=r["next_scene"],
                        survey_total=r["survey_total"], survey_done=r["survey_total"] - r["survey_open"],
                        next_survey=r["next_survey"], locked=r["locked_at"] is not None, done=r["done_at"] is not None)

    def reopen(self, participant_id: int, who: str = "researcher") -> str:
        """The researcher's way back, logged in ``audit_log``: returns what was reopened.

        Before the survey is prepared, the desks and object ratings are unlocked.
        After, the desks stay as saved (the survey shows them), and the survey
        ratings are unlocked once all were given.  Raises :class:`InputError` for
        an unknown participant, or when there is nothing to reopen.
        """
        with self.write() as conn:
            row = conn.execute("SELECT study_id, label, locked_at, done_at FROM participants WHERE id = ?",
                               (participant_id,)).fetchone()
            if row is None:
                raise InputError(f"participant {participant_id!r}: no such participant")
            has_survey = conn.execute("SELECT 1 FROM survey_items WHERE participant_id = ?",
                                      (participant_id,)).fetchone() is not None
            if has_survey:
                if row["done_at"] is None:
                    raise InputError("their follow-up survey is prepared and shows their desks as saved, so the "
                                     "desks cannot be reopened; the survey ratings are still open")
                conn.execute("UPDATE participants SET done_at = NULL WHERE id = ?", (participant_id,))
                what = "survey ratings"
            else:
                if row["locked_at"] is None:
                    raise InputError("nothing to reopen: their desks and answers are not final yet")
                conn.execute("UPDATE participants SET locked_at = NULL, done_at = NULL WHERE id = ?",
                             (participant_id,))
                what = "desks and object ratings"
            self._audit(conn, "reopen", row["study_id"], participant_id, f"{what} of {row['label']} by {who}")
        log.info("reopened the %s of participant %d", what, participant_id)
        return what

    def expire(self, participant_id: int) -> None:
        """Make a participant's link stop working (their data is kept); logged in ``audit_log``."""
        with self.write() as conn:
            conn.execute("UPDATE participants SET expired_at = COALESCE(expired_at, ?) WHERE id = ?",
                         (now(), participant_id))
            self._audit(conn, "expire", None, participant_id, "link expired")

    @staticmethod
    def _audit(conn: sqlite3.Connection, action: str, study_id: int | None, participant_id: int | None,
               detail: str) -> None:
        if study_id is None and participant_id is not None:
            row = conn.execute("SELECT study_id FROM participants WHERE id = ?", (participant_id,)).fetchone()
            study_id = row[0] if row else None
        conn.execute("INSERT INTO audit_log (at, action, study_id, participant_id, detail) VALUES (?, ?, ?, ?, ?)",
                     (now(), action, study_id, participant_id, detail))

    def audit(self, action: str, study_id: int | None, participant_id: int | None, detail: str) -> None:
        """Record a researcher action in ``audit_log`` (its own transaction)."""
        with self.write() as conn:
            self._audit(conn, action, study_id, participant_id, detail)

    def audit_log(self, study_id: int) -> list[sqlite3.Row]:
        """A study's logged researcher actions, oldest first."""
        with self.read() as conn:
            return conn.execute("SELECT at, action, participant_id, detail FROM audit_log WHERE study_id = ?"
                                " ORDER BY id", (study_id,)).fetchall()

    # --- researcher sessions ----------------------------------------------------------

    def create_admin_session(self, token_mark: str, ttl: float) -> str:
        """A new researcher session valid for ``ttl`` seconds; returns its random id (only its hash is stored)."""
        sid = secrets.token_urlsafe(32)
        with self.write() as conn:
            conn.execute("DELETE FROM admin_sessions WHERE expires_at < ?", (time.time(),))
            conn.execute("INSERT INTO admin_sessions (id_hash, token_mark, created_at, expires_at) VALUES (?, ?, ?, ?)",
                         (_hash(sid), token_mark, now(), time.time() + ttl))
        return sid

    def admin_session_valid(self, sid: str, token_mark: str) -> bool:
        """Whether ``sid`` is a live session made with the admin token whose mark is ``token_mark``."""
        with self.read() as conn:
            row = conn.execute("SELECT token_mark, expires_at FROM admin_sessions WHERE id_hash = ?",
                               (_hash(sid),)).fetchone()
        return row is not None and row["token_mark"] == token_mark and row["expires_at"] > time.time()

    def end_admin_session(self, sid: str) -> None:
        """Delete the researcher session ``sid`` (a logout): its cookie stops working."""
        with self.write() as conn:
            conn.execute("DELETE FROM admin_sessions WHERE id_hash = ?", (_hash(sid),))

    # --- object ratings ---------------------------------------------------------------

    def save_ratings(self, participant_id: int, ratings: dict[str, dict[str, Any]]) -> bool:
        """Store a participant's ratings of every catalogue item (already checked) in one transaction.

        Returns whether anything changed.  Raises :class:`Locked` when the
        participant is locked and the ratings differ from the stored ones.
        """
        with self.write() as conn:
            if _locked(conn, participant_id):
                old = {r["item"]: {"utility": r["utility"], "weight": r["weight"], "size": r["size"]}
                       for r in conn.execute("SELECT * FROM object_ratings WHERE participant_id = ?",
                                             (participant_id,))}
                new = {k: {"utility": int(v["utility"]), "weight": v["weight"], "size": v["size"]}
                       for k, v in ratings.items()}
                if old == new:
                    return False
                raise Locked("your answers are saved and final")
            for item, r in ratings.items():
                conn.execute(
                    "INSERT INTO object_ratings (participant_id, item, utility, weight, size) VALUES (?, ?, ?, ?, ?)"
                    " ON CONFLICT (participant_id, item) DO UPDATE SET utility = excluded.utility,"
                    " weight = excluded.weight, size = excluded.size",
                    (participant_id, item, int(r["utility"]), r["weight"], r["size"]))
            conn.execute("UPDATE participants SET rated_at = COALESCE(rated_at, ?) WHERE id = ?",
                         (now(), participant_id))
            return True

    def ratings(self, participant_id: int) -> dict[str, dict[str, Any]]:
        """A participant's object ratings: item -> {utility, weight, size} (empty before they rate)."""
        with self.read() as conn:
            rows = conn.execute("SELECT item, utility, weight, size FROM object_ratings WHERE participant_id = ?",
                                (participant_id,)).fetchall()
        return {r["item"]: {"utility": r["utility"], "weight": r["weight"], "size": r["size"]} for r in rows}

    def study_ratings(self, study_id: int) -> dict[int, dict[str, dict[str, Any]]]:
        """participant id -> item -> ratings, for participants who finished rating."""
        with self.read() as conn:
            rows = conn.execute(
                "SELECT r.participant_id, r.item, r.utility, r.weight, r.size FROM object_ratings r"
                " JOIN participants p ON p.id = r.participant_id WHERE p.study_id = ? AND p.rated_at IS NOT NULL",
                (study_id,)).fetchall()
        out: dict[int, dict[str, dict[str, Any]]] = {}
        for r in rows:
            out.setdefault(r["participant_id"], {})[r["item"]] = {"utility": r["utility"], "weight": r["weight"],
                                                                  "size": r["size"]}
        return out

    # --- scenes -----------------------------------------------------------------------

    def scene_items(self, participant_id: int, n: int) -> list[str] | None:
        """The catalogue item ids of a participant's scene ``n``, or None when they have no such scene."""
        with self.read() as conn:
            row = conn.execute("SELECT items_json FROM scenes WHERE participant_id = ? AND n = ?",
                               (participant_id, n)).fetchone()
        return json.loads(row[0]) if row else None

    def placement(self, participant_id: int, n: int) -> dict | None:
        """The stored placement of a participant's scene ``n`` (as submitted, checked), or None before it is saved."""
        with self.read() as conn:
            row = conn.execute("SELECT positions_json FROM placements WHERE participant_id = ? AND n = ?",
                               (participant_id, n)).fetchone()
        return json.loads(row[0]) if row else None

    def submit_scene(self, participant_id: int, n: int, positions: dict) -> bool:
        """Store a checked placement of scene n; returns whether anything changed.

        A repeated submit of the same placement changes nothing; a different
        one replaces the stored placement (the participant redid the scene).
        The (participant, scene) primary key keeps exactly one row either way.
        Saving the last unsaved scene locks the participant: later changes (of
        desks or ratings) raise :class:`Locked` until :meth:`reopen`.
        """
        text = json.dumps(positions, sort_keys=True)
        stamp = now()
        with self.write() as conn:
            row = conn.execute("SELECT positions_json FROM placements WHERE participant_id = ? AND n = ?",
                               (participant_id, n)).fetchone()
            if row is not None and row[0] == text:
                return False
            if _locked(conn, participant_id):
                raise Locked("your desks are saved and final")
            conn.execute(
                "INSERT INTO placements (participant_id, n, positions_json, submitted_at, updated_at)"
                " VALUES (?, ?, ?, ?, ?) ON CONFLICT (participant_id, n) DO UPDATE SET"
                " positions_json = excluded.positions_json, updated_at = excluded.updated_at",
                (participant_id, n, text, stamp, stamp))
            left = conn.execute("SELECT COUNT(*) FROM scenes s WHERE s.participant_id = ? AND NOT EXISTS (SELECT 1"
                                " FROM placements pl WHERE pl.participant_id = s.participant_id AND pl.n = s.n)",
                                (participant_id,)).fetchone()[0]
            if left == 0:
                conn.execute("UPDATE participants SET locked_at = COALESCE(locked_at, ?) WHERE id = ?",
                             (stamp, participant_id))
            return True

    def study_placements(self, study_id: int) -> list[sqlite3.Row]:
        """Every submitted scene of a study: participant id, label, n, items_json, positions_json."""
        with self.read() as conn:
            return conn.execute(
                "SELECT p.id AS participant_id, p.label, p.position, s.n, s.items_json, pl.positions_json,"
                " pl.submitted_at FROM placements pl"
                " JOIN scenes s ON s.participant_id = pl.participant_id AND s.n = pl.n"
                " JOIN participants p ON p.id = pl.participant_id WHERE p.study_id = ? ORDER BY p.position, s.n",
                (study_id,)).fetchall()

    # --- the follow-up survey ---------------------------------------------------------

    def add_survey(self, participant_id: int, items: Sequence[dict[str, Any]]) -> bool:
        """Store a participant's survey desks (``position, n, condition, method, scene_json, png``), all or none.

        Returns False (storing nothing) when they already have one, e.g. prepared by a concurrent request.
        """
        with self.write() as conn:
            if conn.execute("SELECT 1 FROM survey_items WHERE participant_id = ?", (participant_id,)).fetchone():
                return False
            # the survey shows their desks as they are now: keep them so
            conn.execute("UPDATE participants SET locked_at = COALESCE(locked_at, ?) WHERE id = ?",
                         (now(), participant_id))
            for it in items:
                conn.execute(
                    "INSERT INTO survey_items (participant_id, position, n, condition, method, scene_json, png)"
                    " VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (participant_id, it["position"], it["n"], it["condition"], it["method"], it["scene_json"],
                     it["png"]))
            return True

    def survey_item(self, participant_id: int, position: int) -> sqlite3.Row | None:
        """A participant's survey desk at ``position`` (its row, picture included), or None."""
        with self.read() as conn:
            return conn.execute("SELECT * FROM survey_items WHERE participant_id = ? AND position = ?",
                                (participant_id, position)).fetchone()

    def rate_survey(self, participant_id: int, position: int, rating: int) -> bool:
        """Store a survey rating; returns whether anything changed.

        Rating the last unrated desk makes the participant done: from then on a
        different rating raises :class:`Locked` (re-sending the stored one is
        fine) until the researcher's :meth:`reopen`.
        """
        stamp = now()
        with self.write() as conn:
            row = conn.execute("SELECT rating FROM survey_items WHERE participant_id = ? AND position = ?",
                               (participant_id, position)).fetchone()
            if row is None:
                raise InputError(f"participant {participant_id}: no survey desk {position!r}")
            if row["rating"] == rating:
                return False
            if conn.execute("SELECT done_at FROM participants WHERE id = ?", (participant_id,)).fetchone()[0]:
                raise Locked("your answers are saved and final")
            conn.execute("UPDATE survey_items SET rating = ?, rated_at = ? WHERE participant_id = ? AND position = ?",
                         (rating, stamp, participant_id, position))
            left = conn.execute("SELECT COUNT(*) FROM survey_items WHERE participant_id = ? AND rating IS NULL",
                                (participant_id,)).fetchone()[0]
            if left == 0:
                conn.execute("UPDATE participants SET done_at = COALESCE(done_at, ?) WHERE id = ?",
                             (stamp, participant_id))
            return True

    def study_survey(self, study_id: int) -> list[sqlite3.Row]:
        """Every survey desk of a study (without the picture), in participant and position order."""
        with self.read() as conn:
            return conn.execute(
                "SELECT p.label, p.id AS participant_id, si.position, si.n, si.condition, si.method, si.scene_json,"
                " si.rating, si.rated_at FROM survey_items si JOIN participants p ON p.id = si.participant_id"
                " WHERE p.study_id = ? ORDER BY p.position, si.position", (study_id,)).fetchall()


def _hash(session_id: str) -> str:
    return hashlib.sha256(session_id.encode()).hexdigest()


def _locked(conn: sqlite3.Connection, participant_id: int) -> bool:
    row = conn.execute("SELECT locked_at FROM participants WHERE id = ?", (participant_id,)).fetchone()
    return row is not None and row[0] is not None
