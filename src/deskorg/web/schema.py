"""The study database's schema: one SQL script per version (``Database.migrate`` applies them in order).

Version 1: ``studies``, ``participants``, ``object_ratings`` (one row per
participant and catalogue item), ``scenes`` (the items drawn for each
participant's scene n), ``placements`` (one row per submitted scene: primary
key (participant, n), which makes a repeated submit idempotent),
``survey_items`` (the follow-up survey's desks and their 1-5 ratings) and
``meta`` (the session-signing secret).  Version 2 adds
``participants.locked_at`` (set when the last desk is saved: desks and object
ratings no longer change until the researcher reopens them), ``expired_at``
(the link no longer opens) and ``admin_sessions`` (researcher logins: a random
id per login, revoked on logout).  Version 3 adds ``participants.done_at`` (set
when the last survey desk is rated: the survey ratings are final too) and
``audit_log`` (the researcher's reopen, expire, invite: who, when, what).
"""

from __future__ import annotations

#: the schema, one script per version; a database at version v gets scripts v+1.. applied in order
MIGRATIONS: tuple[str, ...] = (
    """
    CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
    CREATE TABLE studies (
        id INTEGER PRIMARY KEY,
        name TEXT NOT NULL,
        created_at TEXT NOT NULL,
        catalogue_json TEXT NOT NULL,
        scenes_per_participant INTEGER NOT NULL CHECK (scenes_per_participant >= 1),
        objects_per_scene INTEGER NOT NULL CHECK (objects_per_scene >= 1),
        survey_scenes INTEGER NOT NULL CHECK (survey_scenes >= 0),
        seed INTEGER NOT NULL,
        desk_width REAL NOT NULL,
        desk_depth REAL NOT NULL
    );
    CREATE TABLE participants (
        id INTEGER PRIMARY KEY,
        study_id INTEGER NOT NULL REFERENCES studies(id),
        token TEXT NOT NULL UNIQUE,
        label TEXT NOT NULL,
        position INTEGER NOT NULL,
        created_at TEXT NOT NULL,
        consented_at TEXT,
        rated_at TEXT,
        UNIQUE (study_id, label),
        UNIQUE (study_id, position)
    );
    CREATE TABLE object_ratings (
        participant_id INTEGER NOT NULL REFERENCES participants(id),
        item TEXT NOT NULL,
        utility INTEGER NOT NULL CHECK (utility BETWEEN 1 AND 7),
        weight TEXT NOT NULL CHECK (weight IN ('light', 'heavy')),
        size TEXT NOT NULL CHECK (size IN ('small', 'large')),
        PRIMARY KEY (participant_id, item)
    );
    CREATE TABLE scenes (
        participant_id INTEGER NOT NULL REFERENCES participants(id),
        n INTEGER NOT NULL,
        items_json TEXT NOT NULL,
        PRIMARY KEY (participant_id, n)
    );
    CREATE TABLE placements (
        participant_id INTEGER NOT NULL,
        n INTEGER NOT NULL,
        positions_json TEXT NOT NULL,
        submitted_at TEXT NOT NULL,
        updated_at TEXT NOT NULL,
        PRIMARY KEY (participant_id, n),
        FOREIGN KEY (participant_id, n) REFERENCES scenes(participant_id, n)
    );
    CREATE TABLE survey_items (
        id INTEGER PRIMARY KEY,
        participant_id INTEGER NOT NULL REFERENCES participants(id),
        position INTEGER NOT NULL,
        n INTEGER NOT NULL,
        condition TEXT NOT NULL CHECK (condition IN ('own', 'model', 'random')),
        method TEXT NOT NULL,
        scene_json TEXT NOT NULL,
        png BLOB NOT NULL,
        rating INTEGER CHECK (rating BETWEEN 1 AND 5),
        rated_at TEXT,
        UNIQUE (participant_id, position)
    );
    """,
    """
    ALTER TABLE participants ADD COLUMN locked_at TEXT;
    ALTER TABLE participants ADD COLUMN expired_at TEXT;
    CREATE TABLE admin_sessions (
        id_hash TEXT PRIMARY KEY,
        token_mark TEXT NOT NULL,
        created_at TEXT NOT NULL,
        expires_at REAL NOT NULL
    );
    """,
    """
    ALTER TABLE participants ADD COLUMN done_at TEXT;
    CREATE TABLE audit_log (
        id INTEGER PRIMARY KEY,
        at TEXT NOT NULL,
        action TEXT NOT NULL,
        study_id INTEGER,
        participant_id INTEGER,
        detail TEXT NOT NULL
    );
    """,
)
SCHEMA_VERSION = len(MIGRATIONS)


def statements(script: str) -> list[str]:
    """Split a migration script into statements (the scripts contain no ';' inside literals)."""
    return [s.strip() for s in script.split(";") if s.strip()]
