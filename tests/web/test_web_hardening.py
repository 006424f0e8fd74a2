"""The study app hardened for a real lab study (issue 15): one test (or more) per finding."""

from __future__ import annotations

import asyncio
import base64
import csv
import io
import json
import logging
import os
import sqlite3
import stat
import threading

import pytest
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

from deskorg.cli import main
from deskorg.web import create_app
from deskorg.web.app import RedactTokens
from deskorg.web.auth import FailureLimiter, WeakTokenError
from deskorg.web.db import Database
from deskorg.web.export import FORMULA_STARTS, csv_cell, export_study
from tests.web.test_web_support import (
    ADMIN,
    TOKEN,
    LiveServer,
    client,
    complete,
    consent,
    create_study,
    csrf_of,
    double_organizer,
    invite,
    legal_positions,
    rate,
    ratings_form,
    scene_data,
    submit,
)


def snapshot(app) -> dict:
    """Everything participants and researchers can change, for 'nothing was stored' checks."""
    out = {}
    with app.state.db.read() as conn:
        for table in ("studies", "participants", "object_ratings", "placements", "survey_items"):
            out[table] = [tuple(r) for r in conn.execute(f"SELECT * FROM {table} ORDER BY rowid")]
    return out


def login(app, c=None):
    c = c or client(app)
    csrf = csrf_of(c.get("/admin/login").text)
    r = c.post("/admin/login", data={"csrf_token": csrf, "token": TOKEN}, follow_redirects=False)
    assert r.status_code == 303, r.text
    return c


def asgi_post(app, path: str, chunks: int, chunk: bytes, headers=()) -> tuple[int, int]:
    """POST a chunked body (no Content-Length) straight into the ASGI app; returns (status, chunks pulled)."""
    pulled = 0
    status = []

    async def run():
        async def receive():
            nonlocal pulled
            if pulled < chunks:
                pulled += 1
                return {"type": "http.request", "body": chunk, "more_body": pulled < chunks}
            return {"type": "http.disconnect"}

        async def send(msg):
            if msg["type"] == "http.response.start":
                status.append(msg["status"])

        scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "path": path,
                 "raw_path": path.encode(), "query_string": b"", "root_path": "", "scheme": "http",
                 "server": ("127.0.0.1", 80), "client": ("127.0.0.1", 5000),
                 "headers": [(b"host", b"127.0.0.1"), (b"transfer-encoding", b"chunked"), *headers]}
        await app(scope, receive, send)

    asyncio.run(run())
    return status[0], pulled


# --- 1. body size --------------------------------------------------------------------------


def test_a_content_length_of_other_digits_is_refused_not_a_crash(app):
    # '\u00b2' (latin-1 0xb2, as a header decodes) is str.isdigit() but int() refuses it; '\u0663' is not latin-1
    status, pulled = asgi_post(app, "/admin/login", 1, b"x", [(b"content-length", b"\xb2")])
    assert status == 413 and pulled == 0


def test_a_chunked_body_is_cut_off_at_the_limit_and_logout_reads_nothing_unauthenticated(app):
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)
    chunk = b"[" + b" " * (64 * 1024 - 1)
    json_hdr = [(b"content-type", b"application/json"), (b"x-csrf-token", b"x")]
    # no session: the CSRF check refuses before the body is read
    status, pulled = asgi_post(app, f"/p/{tok}/scene/1", 3200, chunk, json_hdr)  # 200 MiB offered
    assert status == 403 and pulled == 0
    status, pulled = asgi_post(app, "/admin/logout", 3200, chunk,
                               [(b"content-type", b"application/x-www-form-urlencoded")])
    assert status == 403 and pulled == 0
    status, pulled = asgi_post(app, "/admin/studies", 3200, b"a" * (64 * 1024),
                               [(b"content-type", b"application/x-www-form-urlencoded"),
                                (b"authorization", f"Bearer {TOKEN}".encode())])
    assert status == 413 and pulled <= 17  # stopped just past 1 MiB, not after 200 MiB
    assert app.state.db.studies()[0].id == sid and len(app.state.db.studies()) == 1


def test_a_chunked_body_over_the_limit_on_a_participant_link_is_413(app, tmp_path):
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)
    c = client(app)
    csrf = consent(c, tok)
    rate(c, tok, csrf)

    def body():
        for _ in range(40):  # 2.5 MiB, sent without a Content-Length
            yield b" " * (64 * 1024)

    r = c.post(f"/p/{tok}/scene/1", content=body(),
               headers={"X-CSRF-Token": csrf, "Content-Type": "application/json"})
    assert r.status_code == 413 and "too large" in r.json()["error"]
    assert app.state.db.placement(app.state.db.participants(sid)[0].id, 1) is None


# --- 2. the admin token ---------------------------------------------------------------------


@pytest.mark.parametrize("token", ["a", "short-token", " " * 20, "\t" * 3, f" {TOKEN} ",
                                   # long enough, but repeated, sequential or dictionary-like (all accepted before)
                                   "passwordpassword", "aaaaaaaaaaaaaaaa", "0000000000000000", "1234567890123456",
                                   "adminadminadmin1", "researcher-secret-token", "P4ssw0rdP4ssw0rd",
                                   "abcdefghijklmnopqrstuvwxyz",
                                   # keyboard walks (accepted before)
                                   "1q2w3e4r5t6y7u8i", "qazwsxedcrfvtgby", "1qaz2wsx3edc4rfv", "!QAZ2wsx#EDC4rfv",
                                   "zaq12wsxcde34rfv", "asdfghjkl;qwerty"])
def test_weak_admin_tokens_are_refused_at_start(tmp_path, token):
    with pytest.raises(WeakTokenError, match="deskorg study token"):
        create_app(tmp_path / "s.sqlite", token)


def test_study_token_prints_a_token_the_server_accepts(tmp_path):
    from deskorg.web.auth import check_admin_token, token_bits

    tokens = set()
    for _ in range(3):
        r = CliRunner().invoke(main, ["study", "token"])
        assert r.exit_code == 0, r.output
        tok = r.output.strip()
        assert check_admin_token(tok) == tok and token_bits(tok) >= 128
        tokens.add(tok)
    assert len(tokens) == 3


def test_serve_refuses_a_short_token_and_warns_about_the_flag(tmp_path, monkeypatch):
    import uvicorn

    ran = []
    monkeypatch.setattr(uvicorn.Server, "run", lambda self: ran.append(self.config.port))
    db = str(tmp_path / "s.sqlite")
    r = CliRunner().invoke(main, ["study", "serve", "--db", db], env={"DESKORG_ADMIN_TOKEN": "a"})
    assert r.exit_code != 0 and "at least 16" in r.output and "deskorg study token" in r.output
    assert ran == []
    r = CliRunner().invoke(main, ["study", "serve", "--db", db, "--admin-token", TOKEN, "--port", "8123"],
                           env={"DESKORG_ADMIN_TOKEN": None})
    assert r.exit_code == 0, r.output
    assert "visible to other users" in r.output and ran == [8123]
    r = CliRunner().invoke(main, ["study", "serve", "--db", db], env={"DESKORG_ADMIN_TOKEN": TOKEN})
    assert r.exit_code == 0 and "visible to other users" not in r.output


def test_failed_admin_attempts_are_rate_limited_per_client(tmp_path):
    app = create_app(tmp_path / "s.sqlite", TOKEN, admin_attempts=(5, 60.0))
    c = client(app)
    for _ in range(5):
        assert c.get("/admin/", headers={"Authorization": "Bearer wrong-guess"}).status_code == 401
    r = c.get("/admin/", headers=ADMIN)  # even the right token waits: guessing gains nothing
    assert r.status_code == 429 and int(r.headers["retry-after"]) >= 1
    csrf = csrf_of(c.get("/admin/login").text) if c.get("/admin/login").status_code == 200 else None
    assert csrf is None  # the login page is refused too
    # the form counts as well
    app2 = create_app(tmp_path / "t.sqlite", TOKEN, admin_attempts=(3, 60.0))
    c2 = client(app2)
    csrf = csrf_of(c2.get("/admin/login").text)
    for _ in range(3):
        assert c2.post("/admin/login", data={"csrf_token": csrf, "token": "guess"}).status_code == 401
    assert c2.post("/admin/login", data={"csrf_token": csrf, "token": TOKEN}).status_code == 429


def test_failure_limiter_forgets_after_the_window():
    now = [0.0]
    lim = FailureLimiter(2, 10.0, clock=lambda: now[0])
    lim.fail("a")
    lim.fail("a")
    assert lim.wait("a") == pytest.approx(10.0) and lim.wait("b") == 0
    now[0] = 10.5
    assert lim.wait("a") == 0


def test_the_session_cookie_is_a_random_id_revoked_on_logout(app):
    import hashlib

    c = login(app)
    cookie = c.cookies.get("deskorg_session")
    payload = base64.b64decode(cookie.split(".")[0] + "==").decode()
    assert hashlib.sha256(TOKEN.encode()).hexdigest() not in payload and TOKEN not in payload
    assert c.get("/admin/").status_code == 200
    saved = dict(c.cookies)
    csrf = csrf_of(c.get("/admin/").text)
    assert c.post("/admin/logout", data={"csrf_token": csrf}, follow_redirects=False).status_code == 303
    thief = client(app)
    thief.cookies.update(saved)  # a cookie copied before the logout
    assert thief.get("/admin/").status_code == 401


# --- 3. finished work is locked ------------------------------------------------------------


def test_finished_desks_and_ratings_are_locked_until_the_researcher_reopens_them(app):
    adm = client(app)
    sid = create_study(adm, scenes="2", objects="4", survey_scenes="1")
    tok, other = invite(adm, sid, 2)
    c = client(app)
    csrf = complete(c, tok, seed=1)
    complete(client(app), other, seed=2)
    pid = app.state.db.participant_by_token(tok).id
    before = snapshot(app)
    data = scene_data(c, tok, 1)
    changed = legal_positions(data, 77)
    assert changed != data["placement"]
    r = submit(c, tok, 1, changed, csrf)
    assert r.status_code == 409 and "reopen" in r.json()["error"]
    assert submit(c, tok, 2, scene_data(c, tok, 2)["placement"], csrf).json()["changed"] is False  # a retry is fine
    r = c.post(f"/p/{tok}/ratings", data=ratings_form(csrf, seed=9))
    assert r.status_code == 409 and "saved and final" in r.text
    assert 'id="locked"' in c.get(f"/p/{tok}/scene/1").text and 'id="locked"' in c.get(f"/p/{tok}/ratings").text
    assert snapshot(app) == before
    # the researcher reopens them (from the study page, with the login session)
    lc = login(app)
    page = lc.get(f"/admin/studies/{sid}").text
    assert f"/participants/{pid}/reopen" in page
    r = lc.post(f"/admin/studies/{sid}/participants/{pid}/reopen", data={"csrf_token": csrf_of(page)})
    assert r.status_code == 200 and "again" in r.text
    assert submit(c, tok, 1, changed, csrf).json()["changed"] is True  # saving it locks again
    assert submit(c, tok, 1, legal_positions(data, 78), csrf).status_code == 409
    # once the survey is prepared it shows the desks as saved: they cannot be reopened
    assert adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN).json()["prepared"] == ["p01", "p02"]
    r = adm.post(f"/admin/studies/{sid}/participants/{pid}/reopen", headers=ADMIN)
    assert r.status_code == 409 and "survey" in r.text


def test_the_researcher_can_expire_a_link(app):
    adm = client(app)
    sid = create_study(adm)
    tok, keep = invite(adm, sid, 2)
    pid = app.state.db.participant_by_token(tok).id
    assert client(app).get(f"/p/{tok}/").status_code == 200
    assert adm.post(f"/admin/studies/{sid}/participants/{pid}/expire", headers=ADMIN).json() == {"expired": "p01"}
    for path in ("/", "/consent", "/scene/1", "/done"):
        r = client(app).get(f"/p/{tok}{path}")
        assert r.status_code == 410 and "closed" in r.text
    assert client(app).get(f"/p/{keep}/").status_code == 200
    # a participant of another study cannot be reached through this one
    sid2 = create_study(adm)
    assert adm.post(f"/admin/studies/{sid2}/participants/{pid}/expire", headers=ADMIN).status_code == 404


# --- 4. malformed input answers 4xx and stores nothing ------------------------------------


BIG = "9223372036854775808"  # 2**63: past SQLite's integers


@pytest.fixture(scope="module")
def surveyed(tmp_path_factory):
    """A study whose first participant finished and has a survey: app, token, a logged-in client, its CSRF."""
    app = create_app(tmp_path_factory.mktemp("s") / "study.sqlite", TOKEN, organizer=double_organizer)
    adm = client(app)
    sid = create_study(adm, scenes="1", objects="3", survey_scenes="1")
    a, b = invite(adm, sid, 2)
    c = client(app)
    csrf = complete(c, a, seed=1)
    complete(client(app), b, seed=2)
    assert adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN).status_code == 200
    return app, sid, a, c, csrf


def _cases():
    file = ("f.txt", b"yes", "text/plain")
    return [
        ("utility superscript", "ratings", {"data": {"utility-mouse": "\u00b2"}}),
        ("utility 5000 digits", "ratings", {"data": {"utility-mouse": "9" * 5000}}),
        ("utility arabic digit", "ratings", {"data": {"utility-mouse": "\u0663"}}),
        ("utility as a file", "ratings", {"files": {"utility-mouse": file}}),
        ("survey superscript", "survey", {"data": {"rating": "\u00b9"}}),
        ("survey 5000 digits", "survey", {"data": {"rating": "9" * 5000}}),
        ("survey rating as a file", "survey", {"files": {"rating": file}}),
        ("consent as a file", "consent", {"files": {"agree": file}}),
        ("csrf token as a file", "consent-csrf-file", {}),
        ("x = 10**400", "scene-raw", {"content": None}),
        ("deeply nested JSON", "scene-deep", {}),
        ("study id 2**63", "GET", {"path": f"/admin/studies/{BIG}"}),
        ("progress of study 2**63", "GET", {"path": f"/admin/studies/{BIG}/progress.json"}),
        ("export of study 2**63", "GET", {"path": f"/admin/studies/{BIG}/export.zip"}),
        ("invite to study 2**63", "ADMIN-POST", {"path": f"/admin/studies/{BIG}/invite", "data": {"count": "1"}}),
        ("survey index 2**63", "P-GET", {"path": f"/survey/{BIG}"}),
        ("survey picture 2**63", "P-GET", {"path": f"/survey/{BIG}/picture.png"}),
        ("survey post 2**63", "survey-big", {"data": {"rating": "3"}}),
        ("scene 2**63", "P-GET", {"path": f"/scene/{BIG}"}),
        ("seed of 5000 digits", "ADMIN-POST", {"path": "/admin/studies", "data": {"name": "x", "seed": "9" * 5000}}),
        ("scenes superscript", "ADMIN-POST", {"path": "/admin/studies", "data": {"name": "x", "scenes": "\u00b2"}}),
        ("invite count as a file", "ADMIN-POST", {"path": "/admin/studies/1/invite", "files": {"count": file}}),
        ("study name as a file", "ADMIN-POST", {"path": "/admin/studies", "files": {"name": file}}),
        ("participant id 2**63", "ADMIN-POST", {"path": f"/admin/studies/1/participants/{BIG}/expire"}),
    ]


@pytest.mark.parametrize("name, kind, args", _cases(), ids=[c[0] for c in _cases()])
def test_malformed_input_gets_a_4xx_with_a_message_and_stores_nothing(surveyed, name, kind, args):
    app, sid, tok, c, csrf = surveyed
    before = snapshot(app)
    base = f"/p/{tok}"
    if kind == "ratings":
        form = ratings_form(csrf)
        form.update(args.get("data", {}))
        for k in args.get("files", {}):
            form.pop(k)
        r = c.post(f"{base}/ratings", data=form, files=args.get("files"))
    elif kind in ("survey", "survey-big"):
        i = BIG if kind == "survey-big" else "1"
        r = c.post(f"{base}/survey/{i}", data={"csrf_token": csrf, **args.get("data", {})}, files=args.get("files"))
    elif kind == "consent":
        r = c.post(f"{base}/consent", data={"csrf_token": csrf}, files=args["files"])
    elif kind == "consent-csrf-file":
        r = c.post(f"{base}/consent", data={"agree": "yes"}, files={"csrf_token": ("t", csrf.encode(), "text/plain")})
    elif kind == "scene-raw":
        data = scene_data(c, tok, 1)
        huge = int("1" + "0" * 400)
        raw = json.dumps({"positions": {o: {"x": huge, "y": 0.1} for o in legal_positions(data)}})
        r = c.post(f"{base}/scene/1", content=raw, headers={"X-CSRF-Token": csrf, "Content-Type": "application/json"})
    elif kind == "scene-deep":
        r = c.post(f"{base}/scene/1", content="[" * 100_000 + "]" * 100_000,
                   headers={"X-CSRF-Token": csrf, "Content-Type": "application/json"})
    elif kind == "GET":
        r = c.get(args["path"], headers=ADMIN)
    elif kind == "P-GET":
        r = c.get(base + args["path"])
    elif kind == "ADMIN-POST":
        r = c.post(args["path"], data=args.get("data"), files=args.get("files"), headers=ADMIN)
    else:  # pragma: no cover
        raise AssertionError(kind)
    assert 400 <= r.status_code < 500, (r.status_code, r.text[:300])
    if "png" not in args.get("path", ""):
        assert len(r.text.strip()) > 10  # a message, not an empty answer
    assert r.headers["x-content-type-options"] == "nosniff"
    assert snapshot(app) == before


def test_an_unexpected_error_answers_500_with_the_security_headers(app, monkeypatch, caplog):
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)

    def broken(*a, **k):
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(app.state.db, "progress", broken)
    with caplog.at_level(logging.ERROR, "deskorg.web"):
        r = client(app).get(f"/p/{tok}/consent")
    assert r.status_code == 500 and "disk on fire" not in r.text
    assert r.headers["content-security-policy"].startswith("default-src 'self'")
    assert r.headers["x-frame-options"] == "DENY" and r.headers["cache-control"] == "no-store"
    assert "disk on fire" in caplog.text and tok not in caplog.text


# --- 5. CSV formula injection ------------------------------------------------------------


@given(st.text())
def test_csv_cells_never_start_a_formula_and_hold_no_nul(text):
    out = csv_cell(text)
    assert "\0" not in out and not out.startswith(FORMULA_STARTS)
    assert out.removeprefix("'") == text.replace("\0", "") or out == text.replace("\0", "")


@pytest.mark.slow
def test_export_neutralises_formulas_and_nul_in_csv(app, tmp_path):
    adm = client(app)
    sid = create_study(adm, scenes="1", objects="3", survey_scenes="1")
    labels = ["=HYPERLINK(\"http://x\")", "+1+2", "-3", "@SUM(A1)", "\tx", "\rcr"]
    toks = invite(adm, sid, labels=labels[:5])
    for i, t in enumerate(toks):
        complete(client(app), t, seed=i)
    assert adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN).status_code == 200
    with app.state.db.write() as conn:  # labels from an older database may hold anything
        conn.execute("UPDATE participants SET label = ? WHERE token = ?", ("nul\0here", toks[4]))
    out = tmp_path / "export"
    export_study(app.state.db, app.state.db.study(sid), out)
    for name in ("object_ratings.csv", "ratings.csv"):
        text = (out / name).read_text()
        assert "\0" not in text
        rows = list(csv.reader(io.StringIO(text)))[1:]
        assert rows and all(not cell.startswith(FORMULA_STARTS) for row in rows for cell in row), name
        assert {row[0] for row in rows} >= {"'=HYPERLINK(\"http://x\")", "'+1+2", "'-3", "'@SUM(A1)", "nulhere"}


def test_labels_and_names_with_control_characters_are_refused(app):
    adm = client(app)
    sid = create_study(adm)
    r = adm.post(f"/admin/studies/{sid}/invite", data={"labels": "ok\nbad\0label"}, headers=ADMIN)
    assert r.status_code == 422 and "control characters" in r.text
    r = adm.post("/admin/studies", data={"name": "Pilot \x1b[31mred"}, headers=ADMIN)
    assert r.status_code == 422 and "control characters" in r.text


# --- 6. the export CLI ------------------------------------------------------------------------


def test_export_cli_prints_names_without_markup_or_escape_sequences(app, tmp_path):
    path = app.state.db.path
    adm = client(app)
    sid = create_study(adm, name="Pilot [/bold] x")
    sid2 = create_study(adm, name="second")
    with app.state.db.write() as conn:
        conn.execute("UPDATE studies SET name = ? WHERE id = ?", ("evil\x1b]0;owned\x07\x1b[2J", sid2))
    r = CliRunner().invoke(main, ["study", "export", "--db", path, "--study", str(sid), "-o", str(tmp_path / "a")])
    assert r.exit_code == 0, r.output
    assert "Pilot [/bold] x" in r.output
    r = CliRunner().invoke(main, ["study", "export", "--db", path, "--study", str(sid2), "-o", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    assert "\x1b" not in r.output and "\x07" not in r.output and "evil\\x1b]0;owned" in r.output
    r = CliRunner().invoke(main, ["study", "export", "--db", path, "-o", str(tmp_path / "c")])
    assert r.exit_code != 0 and "\x1b" not in r.output


@pytest.mark.parametrize("kind", ["other tables", "empty"])
def test_export_cli_refuses_a_database_that_is_not_a_study(tmp_path, kind):
    path = tmp_path / "other.sqlite"
    with sqlite3.connect(path) as conn:
        if kind == "other tables":
            conn.execute("CREATE TABLE accounts (id INTEGER PRIMARY KEY, name TEXT)")
    before = path.read_bytes()
    r = CliRunner().invoke(main, ["study", "export", "--db", str(path), "-o", str(tmp_path / "out")])
    assert r.exit_code != 0 and "not a deskorg study database" in r.output
    assert path.read_bytes() == before and not (tmp_path / "out").exists()
    with sqlite3.connect(path) as conn:
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master")}
    assert "schema_version" not in tables and "studies" not in tables


# --- 7. leaks -------------------------------------------------------------------------------


def test_access_log_lines_do_not_carry_participant_tokens():
    rec = logging.LogRecord("uvicorn.access", logging.INFO, __file__, 1, '%s - "%s %s HTTP/%s" %d',
                            ("127.0.0.1:5000", "GET", "/p/SECRETtoken1234567890abcd/scene/2?x=1", "1.1", 200), None)
    RedactTokens().filter(rec)
    line = rec.getMessage()
    assert "SECRETtoken" not in line and "/p/<token>/scene/2" in line


def test_database_and_export_files_are_private(tmp_path):
    path = tmp_path / "study.sqlite"
    app = create_app(path, TOKEN, organizer=double_organizer)
    adm = client(app)
    sid = create_study(adm)
    invite(adm, sid)
    with app.state.db.read() as conn:  # the -wal and -shm files exist while a connection is open
        conn.execute("SELECT COUNT(*) FROM participants").fetchone()
        for f in (path, tmp_path / "study.sqlite-wal", tmp_path / "study.sqlite-shm"):
            assert stat.S_IMODE(os.stat(f).st_mode) == 0o600, f
    out = tmp_path / "export"
    export_study(app.state.db, app.state.db.study(sid), out)
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o700
    assert {stat.S_IMODE(os.stat(f).st_mode) for f in out.iterdir()} == {0o600}


# --- 8. a locked database ------------------------------------------------------------------


def test_a_locked_database_answers_503_with_a_retry_hint(tmp_path):
    path = tmp_path / "study.sqlite"
    app = create_app(path, TOKEN, db_timeout=0.2)
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)
    c = client(app)
    csrf = csrf_of(c.get(f"/p/{tok}/").text)
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")  # another process holding the write lock
    try:
        r = client(app).get("/healthz")
        assert r.status_code == 503 and "retry-after" in r.headers
        r = c.post(f"/p/{tok}/consent", data={"csrf_token": csrf, "agree": "yes"})
        assert r.status_code == 503 and int(r.headers["retry-after"]) > 0 and "Try again" in r.text
        assert r.headers["x-frame-options"] == "DENY"
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    assert app.state.db.participants(sid)[0].consented_at is None
    assert client(app).get("/healthz").status_code == 200
    assert c.post(f"/p/{tok}/consent", data={"csrf_token": csrf, "agree": "yes"}).status_code == 200


# --- 9. durability --------------------------------------------------------------------------


def test_every_connection_asks_for_synchronous_full_whatever_the_build_default(tmp_path, monkeypatch):
    import deskorg.web.db as dbmod

    real = sqlite3.connect

    def lax_build(*a, **k):  # a build whose default is NORMAL would fsync WAL commits only at checkpoints
        conn = real(*a, **k)
        conn.execute("PRAGMA synchronous = NORMAL")
        return conn

    monkeypatch.setattr(dbmod.sqlite3, "connect", lax_build)
    db = Database(tmp_path / "s.sqlite")
    db.migrate()
    for ctx in (db.read(), db.write()):
        with ctx as conn:
            assert conn.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL


# --- 10. smaller ------------------------------------------------------------------------------


def test_admin_links_use_the_public_url_not_the_host_header(tmp_path):
    app = create_app(tmp_path / "s.sqlite", TOKEN, public_url="https://study.example.org/")
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)
    html = adm.get(f"/admin/studies/{sid}", headers={**ADMIN, "Host": "evil.example"}).text
    assert f"https://study.example.org/p/{tok}/" in html and "evil.example" not in html


def test_bearer_requests_get_no_cookie(app):
    adm = client(app)
    sid = create_study(adm)
    for r in (adm.get("/admin/", headers=ADMIN), adm.get(f"/admin/studies/{sid}", headers=ADMIN),
              adm.post(f"/admin/studies/{sid}/invite", data={"count": "1"}, headers=ADMIN),
              adm.get("/admin/studies/99", headers=ADMIN)):
        assert "set-cookie" not in r.headers, r.request.url
    assert "set-cookie" in client(app).get("/admin/login").headers  # the login form still gets its session


@pytest.mark.slow
def test_a_double_clicked_prepare_survey_prepares_once_and_names_no_row_id(app):
    adm = client(app)
    sid = create_study(adm, scenes="1", objects="3", survey_scenes="1")
    for i, t in enumerate(invite(adm, sid, 3)):
        complete(client(app), t, seed=i)
    results = []
    barrier = threading.Barrier(2)

    def press():
        c = client(app)
        barrier.wait()
        results.append(c.post(f"/admin/studies/{sid}/survey", headers=ADMIN))

    threads = [threading.Thread(target=press) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [r.status_code for r in results] == [200, 200], [r.text for r in results]
    assert sorted(len(r.json()["prepared"]) for r in results) == [0, 3]
    with app.state.db.read() as conn:
        assert conn.execute("SELECT COUNT(*) FROM survey_items").fetchone()[0] == 3 * 3


def test_names_that_look_like_mathtext_do_not_break_the_survey(app):
    adm = client(app)
    cat = {"objects": [{"id": f"m{i}", "name": name, "color": "red", "shape": "cube", "size": "small",
                        "weight": "light", "rigidity": "hard", "utility": 3, "w": 0.1, "d": 0.1}
                       for i, name in enumerate(["$\\foo{$", "$x^$", "cost $5 and $6"])]}
    r = adm.post("/admin/studies", data={"name": "math", "scenes": "1", "objects": "3", "survey_scenes": "1"},
                 files={"catalogue": ("c.json", json.dumps(cat).encode(), "application/json")}, headers=ADMIN,
                 follow_redirects=False)
    assert r.status_code == 303, r.text
    sid = int(r.headers["location"].rsplit("/", 1)[1])
    for i, t in enumerate(invite(adm, sid, 2)):
        c = client(app)
        csrf = consent(c, t)
        form = {"csrf_token": csrf}
        for it in cat["objects"]:
            form.update({f"utility-{it['id']}": "3", f"weight-{it['id']}": "light", f"size-{it['id']}": "small"})
        assert c.post(f"/p/{t}/ratings", data=form).status_code == 200
        assert submit(c, t, 1, legal_positions(scene_data(c, t, 1), i), csrf).status_code == 200
    r = adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN)
    assert r.status_code == 200 and r.json()["prepared"] == ["p01", "p02"], r.text


@pytest.mark.parametrize("w, d, says", [(50.0, 0.1, "does not fit in a quadrant"), (0.9, 0.9, "does not fit")])
def test_a_catalogue_object_that_cannot_be_placed_is_refused(app, w, d, says):
    adm = client(app)
    cat = {"objects": [{"id": "table", "name": "huge", "color": "red", "shape": "cube", "size": "large",
                        "weight": "heavy", "rigidity": "hard", "utility": 3, "w": w, "d": d}]}
    r = adm.post("/admin/studies", data={"name": "big", "scenes": "1", "objects": "1", "survey_scenes": "0"},
                 files={"catalogue": ("big.json", json.dumps(cat).encode(), "application/json")}, headers=ADMIN)
    assert r.status_code == 422 and says in r.text and "big.json" in r.text and "table" in r.text
    assert app.state.db.studies() == []


# --- 11. database work off the event loop -------------------------------------------------


def test_a_slow_database_call_does_not_stall_other_requests(tmp_path):
    import httpx

    app = create_app(tmp_path / "s.sqlite", TOKEN)
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)
    db = app.state.db
    release = threading.Event()
    entered = threading.Event()
    real = db.progress

    def slow(pid):
        entered.set()
        release.wait(20)
        return real(pid)

    db.progress = slow
    with LiveServer(app) as srv:
        stuck = threading.Thread(target=lambda: httpx.get(f"{srv.url}/p/{tok}/consent", timeout=30))
        stuck.start()
        try:
            assert entered.wait(10)
            # the event loop is free: another request is answered while that one waits for the database
            assert httpx.get(f"{srv.url}/healthz", timeout=3).status_code == 200
        finally:
            release.set()
            stuck.join()


def test_thread_connections_see_every_commit_and_survive_a_replaced_file(tmp_path):
    path = tmp_path / "s.sqlite"
    db = Database(path)
    db.migrate()
    sid = db.create_study("first")
    assert db.study(sid).name == "first"
    other = Database(path)  # another process's view: its commits must be seen at once
    pid = other.invite(sid, 1)[0].id
    assert [p.id for p in db.participants(sid)] == [pid]
    other.consent(pid)
    assert db.participants(sid)[0].consented_at is not None
    with db.write() as conn:  # a read inside this thread's write sees (and keeps) the transaction
        conn.execute("UPDATE participants SET label = 'renamed' WHERE id = ?", (pid,))
        assert db.participants(sid)[0].label == "renamed"
    assert other.participants(sid)[0].label == "renamed"
    for f in tmp_path.iterdir():
        f.unlink()
    assert not db.ping()  # the thread's old connection is not used on a removed file
