"""A full disk: writes answer 507 with Retry-After (nothing half-written), /healthz fails saying why, and
both recover without a restart once there is room.  Emulated two ways: the database's size limit
(``max_bytes``, SQLite's ``max_page_count``: SQLITE_FULL) and, where a user namespace may mount one, a
real 4 MiB tmpfs filled with a file (ENOSPC)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap

import pytest

from deskorg.errors import DatabaseError, DatabaseFull
from deskorg.web.db import Database
from tests.web.test_web_support import ADMIN, TOKEN, client, consent, legal_positions, rate, scene_data, submit

pytest.importorskip("fastapi")

from deskorg.web import create_app  # noqa: E402


def _fill(db: Database) -> int:
    """Write rows into ``meta`` until the database is full (16 KiB ones, then ever smaller ones into what
    is left of the pages); returns how many fitted."""
    n = 0
    for size in (16384, 2048, 256, 32):
        with pytest.raises(DatabaseFull, match="full"):
            while n < 100_000:
                with db.write() as conn:
                    conn.execute("INSERT INTO meta (key, value) VALUES (?, ?)", (f"junk{n}", "x" * size))
                n += 1
    return n


def test_a_write_past_the_size_limit_raises_database_full_and_stores_nothing(tmp_path):
    db = Database(tmp_path / "s.sqlite", max_bytes=600_000)
    db.migrate()
    sid = db.create_study("full")
    assert db.health(min_free=1) is None
    fitted = _fill(db)
    assert fitted > 0
    with pytest.raises(DatabaseFull):  # a whole invite: none of it is stored
        db.invite(sid, 5)
    assert db.participants(sid) == []
    why = db.health(min_free=64 << 10)
    assert "room left" in why or "is full" in why, why
    assert isinstance(DatabaseFull("x"), DatabaseError)
    with db.write() as conn:  # room again: the same write succeeds, no restart
        conn.execute("DELETE FROM meta WHERE key LIKE 'junk%'")
    assert len(db.invite(sid, 5)) == 5 and db.health(min_free=64 << 10) is None


def test_a_full_database_answers_507_with_retry_after_and_healthz_503(tmp_path):
    app = create_app(tmp_path / "s.sqlite", TOKEN, db_max_bytes=800_000, min_free=64 << 10)
    adm = client(app)
    assert adm.get("/healthz").status_code == 200
    r = adm.post("/admin/studies", data={"name": "Pilot", "scenes": "60", "objects": "7", "survey_scenes": "0"},
                 headers=ADMIN, follow_redirects=False)
    sid = int(r.headers["location"].rsplit("/", 1)[1])
    tok = adm.post(f"/admin/studies/{sid}/invite", data={"count": "1"}, headers=ADMIN).json()["participants"][0]["token"]
    c = client(app)
    csrf = consent(c, tok)
    rate(c, tok, csrf)
    _fill(app.state.db)
    pid = app.state.db.participant_by_token(tok).id
    # the desks' table still has room in its pages for a few; the first that needs a new page is refused
    for n in range(1, 61):
        data = scene_data(c, tok, n)
        r = submit(c, tok, n, legal_positions(data, n), csrf)
        if r.status_code != 200:
            break
    assert r.status_code == 507 and r.headers["retry-after"] == "60" and "disk is full" in r.json()["error"], r.text
    assert app.state.db.placement(pid, n) is None and app.state.db.progress(pid).scenes_done == n - 1
    h = adm.get("/healthz")
    assert h.status_code == 503 and h.headers["retry-after"] and h.json()["status"] == "unavailable"

    with app.state.db.write() as conn:  # room again: no restart needed
        conn.execute("DELETE FROM meta WHERE key LIKE 'junk%'")
    assert adm.get("/healthz").status_code == 200
    assert submit(c, tok, n, legal_positions(data, n), csrf).status_code == 200


CHILD = textwrap.dedent('''
    import json, os, sys
    sys.path[:0] = sys.argv[2:]
    from fastapi.testclient import TestClient
    from deskorg.web import create_app
    from tests.web.test_web_support import ADMIN, TOKEN, consent, legal_positions, rate, scene_data, submit
    root = sys.argv[1]
    app = create_app(os.path.join(root, "s.sqlite"), TOKEN, min_free=256 << 10)
    adm = TestClient(app)
    out = {"before": adm.get("/healthz").status_code}
    adm.post("/admin/studies", data={"name": "Pilot", "scenes": "2", "objects": "4", "survey_scenes": "0"},
             headers=ADMIN)
    tok = adm.post("/admin/studies/1/invite", data={"count": "1"}, headers=ADMIN).json()["participants"][0]["token"]
    c = TestClient(app)
    csrf = consent(c, tok)
    rate(c, tok, csrf)
    data = scene_data(c, tok, 1)
    with open(os.path.join(root, "filler"), "wb") as f:  # fill the disk
        try:
            while True:
                f.write(b"x" * 65536)
                f.flush()
        except OSError:
            pass
    # whatever SQLite's WAL still had room for, the disk is full: the health check says so at once
    h = adm.get("/healthz")
    out["full_health"] = [h.status_code, h.headers.get("retry-after"), h.json().get("error", "")]
    codes = []
    for i in range(30):  # bigger and bigger desks' worth of writes until one no longer fits
        r = submit(c, tok, 1, legal_positions(data, i), csrf)
        codes.append([r.status_code, r.headers.get("retry-after")])
        if r.status_code != 200:
            break
        with app.state.db.write() as conn:
            conn.execute("INSERT INTO meta (key, value) VALUES (?, ?)", (f"junk{i}", "x" * 200_000))
    out["codes"] = codes
    os.unlink(os.path.join(root, "filler"))
    out["after_health"] = adm.get("/healthz").status_code
    with app.state.db.write() as conn:
        conn.execute("DELETE FROM meta WHERE key LIKE 'junk%'")
    out["after_submit"] = submit(c, tok, 1, legal_positions(data, 99), csrf).status_code
    print(json.dumps(out))
''')


def test_a_real_full_disk_a_small_tmpfs(tmp_path):
    unshare = shutil.which("unshare")
    if unshare is None or subprocess.run([unshare, "-r", "-m", "true"], capture_output=True).returncode != 0:
        pytest.skip("no user namespaces here to mount a small tmpfs in")
    mnt = tmp_path / "disk"
    mnt.mkdir()
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    cmd = (f"mount -t tmpfs -o size=4m tmpfs {mnt} && exec {sys.executable} {script} {mnt} "
           f"{os.path.join(root, 'src')} {root}")
    r = subprocess.run([unshare, "-r", "-m", "sh", "-c", cmd], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    import json

    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["before"] == 200
    status, retry, why = out["full_health"]
    assert status == 503 and retry and ("room" in why or "full" in why), out
    last = out["codes"][-1]
    assert last[0] in (503, 507) and last[1], out  # the write that no longer fit: refused with a retry hint
    assert out["after_health"] == 200 and out["after_submit"] == 200, out
