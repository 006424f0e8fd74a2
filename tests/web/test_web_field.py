"""Ready for the field: final answers stay final, every input is bounded, backups and exports stay private."""

from __future__ import annotations

import json
import os
import sqlite3
import stat
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deskorg.cli import main
from deskorg.web import create_app
from deskorg.web.export import md_text, summarize_ratings
from tests.web.test_web_support import (
    ADMIN,
    TOKEN,
    client,
    complete,
    create_study,
    csrf_of,
    double_organizer,
    invite,
    ready,
    scene_data,
    submit,
)


def _surveyed(app, admin):
    """Two participants who finished their desks, with their survey prepared: (study id, [(client, token, csrf)])."""
    sid = create_study(admin, scenes="2", objects="3", survey_scenes="1")
    toks = invite(admin, sid, 2)
    people = []
    for i, tok in enumerate(toks):
        c = client(app)
        people.append((c, tok, complete(c, tok, seed=10 * i)))
    r = admin.post(f"/admin/studies/{sid}/survey", headers=ADMIN)
    assert r.status_code == 200 and sorted(r.json()["prepared"]) == ["p01", "p02"], r.text
    return sid, people


# --- finished means finished ----------------------------------------------------------------


def test_survey_ratings_lock_when_done_and_only_the_logged_reopen_unlocks_them(app, admin):
    sid, people = _surveyed(app, admin)
    c, tok, csrf = people[0]
    db = app.state.db
    pid = db.participant_by_token(tok).id
    total = db.progress(pid).survey_total
    # before the last rating, an earlier one may still change
    assert c.post(f"/p/{tok}/survey/1", data={"csrf_token": csrf, "rating": "5"}).status_code == 200
    assert c.post(f"/p/{tok}/survey/1", data={"csrf_token": csrf, "rating": "4"}).status_code == 200
    for i in range(2, total + 1):
        assert c.post(f"/p/{tok}/survey/{i}", data={"csrf_token": csrf, "rating": "3"}).status_code == 200
    assert db.progress(pid).done
    # done: desk 1 re-rated from 4 to 1 is refused and not stored (it was stored before this fix)
    r = c.post(f"/p/{tok}/survey/1", data={"csrf_token": csrf, "rating": "1"})
    assert r.status_code == 409 and "final" in r.text
    assert db.survey_item(pid, 1)["rating"] == 4
    # re-sending the stored rating is fine; the page reached with Back shows it locked
    assert c.post(f"/p/{tok}/survey/1", data={"csrf_token": csrf, "rating": "4"}).status_code == 200
    page = c.get(f"/p/{tok}/survey/1").text
    assert 'id="locked"' in page and 'id="survey-submit" disabled' in page
    # desks stay locked too
    data = scene_data(c, tok, 1)
    assert data["locked"] is True
    # the researcher's reopen unlocks the survey ratings (not the desks the survey shows) and is logged
    r = admin.post(f"/admin/studies/{sid}/participants/{pid}/reopen", headers=ADMIN)
    assert r.status_code == 200 and r.json()["what"] == "survey ratings"
    log = db.audit_log(sid)
    assert [row["action"] for row in log][-1] == "reopen" and "survey ratings of p01" in log[-1]["detail"]
    assert c.post(f"/p/{tok}/survey/1", data={"csrf_token": csrf, "rating": "1"}).status_code == 200
    assert db.survey_item(pid, 1)["rating"] == 1
    assert db.progress(pid).done  # all rated again: final again


def test_reopen_of_desks_is_logged_and_nothing_to_reopen_is_refused(app, admin):
    c, tok, csrf = ready(app, admin, scenes="1", objects="3", survey_scenes="0")
    db = app.state.db
    pid = db.participant_by_token(tok).id
    sid = db.participants(db.participant_by_token(tok).study_id)[0].study_id
    r = admin.post(f"/admin/studies/{sid}/participants/{pid}/reopen", headers=ADMIN)
    assert r.status_code == 409 and "nothing to reopen" in r.text
    data = scene_data(c, tok, 1)
    from tests.web.test_web_support import legal_positions

    assert submit(c, tok, 1, legal_positions(data), csrf).status_code == 200
    assert scene_data(c, tok, 1)["locked"] is True
    r = admin.post(f"/admin/studies/{sid}/participants/{pid}/reopen", headers=ADMIN)
    assert r.status_code == 200 and r.json()["what"] == "desks and object ratings"
    assert scene_data(c, tok, 1)["locked"] is False
    assert [row["action"] for row in db.audit_log(sid)] == ["invite", "reopen"]
    from deskorg.web.export import export_study

    export_study(db, db.study(sid), db.path + "-out")
    audit = open(db.path + "-out/audit.csv").read().splitlines()
    assert audit[0] == "at,action,participant,detail" and ",reopen,p01," in audit[2]


def test_healthz_answers_within_a_second_while_a_long_write_holds_the_lock(app):
    import threading
    import time

    c = client(app)
    assert c.get("/healthz").status_code == 200
    held, release = threading.Event(), threading.Event()

    def writer():
        with app.state.db.write():
            held.set()
            release.wait(10)

    th = threading.Thread(target=writer)
    th.start()
    held.wait(5)
    try:
        t = time.monotonic()
        r = c.get("/healthz")
        took = time.monotonic() - t
    finally:
        release.set()
        th.join()
    # a bound, not a speed test: the old check waited the whole write timeout (5 s, 10 s seen) for the lock
    assert r.status_code == 503 and "Retry-After" in r.headers and took < 2.0, took
    assert c.get("/healthz").status_code == 200


def test_a_long_invite_is_split_into_bounded_transactions(app, admin, monkeypatch):
    from deskorg.web import db as dbmod

    sid = create_study(admin, scenes="500", objects="5", survey_scenes="0")
    db = app.state.db
    sizes = []
    real = db._invite_some
    monkeypatch.setattr(db, "_invite_some", lambda study, names: sizes.append(len(names)) or real(study, names))
    made = db.invite(sid, 9)
    assert len(made) == 9 and len({p.token for p in made}) == 9
    per = dbmod.ROWS_PER_TRANSACTION // 501
    assert sizes == [per] * (9 // per) + ([9 % per] if 9 % per else [])  # each at most ~2,000 rows
    with db.read() as conn:
        assert conn.execute("SELECT COUNT(*) FROM scenes s JOIN participants p ON p.id = s.participant_id "
                            "WHERE p.study_id = ?", (sid,)).fetchone()[0] == 9 * 500
    # labels that clash are refused before anyone is added
    with pytest.raises(ValueError, match="already used"):
        db.invite(sid, labels=["new1", made[0].label])
    assert len(db.participants(sid)) == 9


# --- bounded input --------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["x", "y", "rot"])
def test_huge_integers_in_a_scene_submit_are_refused_not_500(app, admin, field):
    c, tok, csrf = ready(app, admin)
    data = scene_data(c, tok, 1)
    pos = {o["id"]: {"x": 0.1, "y": 0.1} for o in data["objects"]}
    body = json.dumps({"positions": pos}).replace('"x": 0.1' if field != "rot" else '"y": 0.1',
                                                  f'"{field}": {"9" * 5000}' if field != "rot" else
                                                  f'"y": 0.1, "rot": {"9" * 5000}', 1)
    r = c.post(f"/p/{tok}/scene/1", content=body, headers={"X-CSRF-Token": csrf, "Content-Type": "application/json"})
    assert 400 <= r.status_code < 500, r.text


@pytest.mark.parametrize("key, number", [("w", "9" * 5000), ("w", "9" * 401), ("utility", "9" * 5000),
                                         ("d", "-" + "9" * 401), ("w", "1e999")])
def test_catalogue_uploads_with_huge_numbers_are_refused_not_500(app, admin, key, number):
    item = {"id": "cup", "name": "cup", "color": "red", "shape": "cylinder", "size": "small", "weight": "light",
            "rigidity": "hard", "utility": 3, "w": 0.08, "d": 0.08}
    item[key] = "NUMBER"
    text = json.dumps({"objects": [item]}).replace('"NUMBER"', number)
    r = admin.post("/admin/studies", data={"name": "c", "scenes": "1", "objects": "2", "survey_scenes": "0"},
                   files={"catalogue": ("mine.json", text.encode(), "application/json")}, headers=ADMIN)
    assert r.status_code == 422 and "mine.json" in r.text, r.text[:500]
    assert app.state.db.studies() == []


def test_seeds_are_checked_against_what_the_survey_needs(app, admin):
    r = admin.post("/admin/studies", data={"name": "s", "seed": str(2**32)}, headers=ADMIN)
    assert r.status_code == 422 and "4294967295" in r.text
    r = admin.post("/admin/studies", data={"name": "s", "seed": str(2**63 - 1)}, headers=ADMIN)
    assert r.status_code == 422
    assert create_study(admin, seed=str(2**32 - 1)) == 1


@pytest.mark.parametrize("name", ["evil\u202etxt.exe", "zero\u200bwidth", "bom\ufeff", "iso\u2066late"])
def test_study_names_and_labels_free_of_bidi_and_zero_width_characters(app, admin, name):
    r = admin.post("/admin/studies", data={"name": name}, headers=ADMIN)
    assert r.status_code == 422 and "invisible" in r.text
    sid = create_study(admin)
    r = admin.post(f"/admin/studies/{sid}/invite", data={"labels": name}, headers=ADMIN)
    assert r.status_code == 422 and "invisible" in r.text


@pytest.mark.parametrize("field", ["name", "id"])
def test_catalogue_names_with_bidi_controls_are_refused(app, admin, field):
    import json

    doc = {"objects": [{"id": "pen", "name": "pen", "w": 0.15, "d": 0.02, "color": "blue", "shape": "rectangle",
                        "size": "small", "weight": "light", "rigidity": "hard", "utility": 5}]}
    doc["objects"][0][field] = "gpj\u202eexe.txt"
    r = admin.post("/admin/studies", data={"name": "Pilot"}, headers=ADMIN,
                   files={"catalogue": ("cat.json", json.dumps(doc).encode(), "application/json")})
    # (an id is refused by the catalogue reader itself, a name by the study's check: both name the file)
    assert r.status_code == 422 and "cat.json" in r.text and "control character" in r.text, r.text
    assert "202e" in r.text.lower() and app.state.db.studies() == []
    from deskorg.core.domain import DeskObject
    from deskorg.errors import InputError

    with pytest.raises(InputError, match="u202e"):  # the Python API refuses it too
        app.state.db.create_study("s", [DeskObject(id="pen", name="a\u202eb", w=0.1, d=0.1)])


@pytest.mark.parametrize("raw", [b"labels=ok%0Abad%FF%FElabel", b"labels=caf%C3", b"labels=%ED%A0%80x"])
def test_labels_that_are_not_valid_utf8_are_refused_not_stored_as_replacement_characters(app, admin, raw):
    sid = create_study(admin)
    r = admin.post(f"/admin/studies/{sid}/invite", content=raw,
                   headers={**ADMIN, "Content-Type": "application/x-www-form-urlencoded"})
    assert r.status_code == 422 and "ufffd" in r.text, r.text
    assert app.state.db.participants(sid) == []


def test_the_database_api_raises_family_errors_for_bad_arguments(app):
    from deskorg.errors import DeskorgError, InputError

    db = app.state.db
    for call in (lambda: db.create_study(""), lambda: db.invite(999), lambda: db.reopen(999),
                 lambda: db.create_study("s", seed=-1), lambda: db.invite(db.create_study("t"), count=0)):
        with pytest.raises(InputError) as e:
            call()
        assert isinstance(e.value, DeskorgError) and str(e.value)
    with pytest.raises(InputError, match="study 999"):
        db.invite(999)


def test_summary_md_escapes_the_study_name(app, admin, tmp_path):
    sid = create_study(admin, name="<img src=x onerror=alert(1)> *bold* [link](http://x)")
    from deskorg.web.export import export_study

    export_study(app.state.db, app.state.db.study(sid), tmp_path / "out")
    text = (tmp_path / "out" / "summary.md").read_text()
    first = text.splitlines()[0]
    assert "<img" not in first and "&lt;img" in first and "\\*bold\\*" in first and "\\[link\\]" in first
    assert md_text("a\nb|c") == "a b\\|c"


def test_confidence_intervals_stay_on_the_rating_scale():
    rows = [{"condition": "own", "rating": r} for r in (5, 5, 4)] + \
           [{"condition": "random", "rating": r} for r in (1, 1, 2)]
    s = summarize_ratings(rows)
    for c in ("own", "random"):
        lo, hi = s["conditions"][c]["ci95"]
        assert 1 <= lo <= hi <= 5, (c, lo, hi)
    assert s["conditions"]["own"]["ci95"][1] == 5 and s["conditions"]["random"]["ci95"][0] == 1


def test_cookie_is_secure_whenever_the_public_url_is_https(tmp_path):
    c = client(create_app(tmp_path / "s.sqlite", TOKEN, public_url="https://study.example.org"))
    r = c.get("/admin/login")
    assert "secure" in r.headers["set-cookie"].lower()
    c = client(create_app(tmp_path / "t.sqlite", TOKEN, public_url="http://127.0.0.1:8000"))
    assert "secure" not in c.get("/admin/login").headers["set-cookie"].lower()


def test_invite_json_gives_absolute_links_with_a_public_url(tmp_path):
    app = create_app(tmp_path / "s.sqlite", TOKEN, public_url="https://study.example.org/")
    c = client(app)
    sid = create_study(c)
    r = c.post(f"/admin/studies/{sid}/invite", data={"count": "2"}, headers=ADMIN)
    links = [p["link"] for p in r.json()["participants"]]
    assert all(link.startswith("https://study.example.org/p/") and link.endswith("/") for link in links)
    prog = c.get(f"/admin/studies/{sid}/progress.json", headers=ADMIN).json()
    assert [p["link"] for p in prog["participants"]] == links


# --- backups --------------------------------------------------------------------------------


def test_study_backup_writes_a_private_consistent_copy_atomically(app, admin, tmp_path):
    sid = create_study(admin)
    invite(admin, sid, 3)
    db_path = app.state.db.path
    out = tmp_path / "copy.sqlite"
    out.write_text("an older backup")
    os.chmod(out, 0o644)
    old_umask = os.umask(0o022)
    try:
        r = CliRunner().invoke(main, ["study", "backup", "--db", db_path, "-o", str(out)])
    finally:
        os.umask(old_umask)
    assert r.exit_code == 0, r.output
    assert stat.S_IMODE(out.stat().st_mode) == 0o600
    with sqlite3.connect(out) as conn:
        assert conn.execute("SELECT COUNT(*) FROM participants").fetchone()[0] == 3
        assert conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".copy")] == []  # no temporary left
    r = CliRunner().invoke(main, ["study", "backup", "--db", db_path, "-o", str(tmp_path / "nodir" / "x.sqlite")])
    assert r.exit_code == 2 and "does not exist" in r.output
    before = Path(db_path).read_bytes()
    r = CliRunner().invoke(main, ["study", "backup", "--db", db_path, "-o", db_path])  # over its own database
    assert r.exit_code == 2 and "is the input" in r.output
    assert Path(db_path).read_bytes() == before


# --- fuzzing the submit and upload handlers -----------------------------------------------------

_json = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
                     lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
                     max_leaves=20)
_pos = st.fixed_dictionaries({"x": _json, "y": _json}, optional={"in": _json, "rot": _json})


@pytest.fixture(scope="module")
def fuzz_site(tmp_path_factory):
    app = create_app(tmp_path_factory.mktemp("fuzz") / "s.sqlite", TOKEN, organizer=double_organizer)
    admin = client(app)
    c, tok, csrf = ready(app, admin)
    ids = [o["id"] for o in scene_data(c, tok, 1)["objects"]]
    return app, admin, c, tok, csrf, ids


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_fuzzed_scene_submits_never_answer_500(fuzz_site, data):
    app, admin, c, tok, csrf, ids = fuzz_site
    keys = st.sampled_from(ids + ["zz", ""]) | st.text(max_size=6)
    body = data.draw(st.one_of(
        st.fixed_dictionaries({"positions": st.dictionaries(keys, _pos | _json, max_size=6)}),
        _json,
        st.binary(max_size=60).map(lambda b: b.decode("latin-1")),
        st.integers(min_value=4200, max_value=4400).map(lambda k: '{"positions": {"o1": {"x": %s}}}' % ("9" * k))))
    content = body if isinstance(body, str) else json.dumps(body, allow_nan=True)
    r = c.post(f"/p/{tok}/scene/1", content=content.encode("utf-8", "surrogatepass"),
               headers={"X-CSRF-Token": csrf, "Content-Type": "application/json"})
    assert r.status_code < 500, (content[:200], r.text[:200])
    assert r.status_code in (200, 400, 409, 422), r.status_code


_num = st.integers() | st.floats() | st.text(max_size=5) | st.none() | st.booleans() | \
    st.integers(min_value=10**300, max_value=10**420)
_item = st.fixed_dictionaries(
    {"id": st.text(min_size=1, max_size=6), "w": _num, "d": _num},
    optional={"name": st.text(max_size=8), "color": st.sampled_from(["red", "blue", "x"]) | _num,
              "shape": st.sampled_from(["box", "cylinder"]) | _num, "size": st.sampled_from(["small", "large"]),
              "weight": st.sampled_from(["light", "heavy"]), "rigidity": st.sampled_from(["hard", "soft"]),
              "utility": _num, "container": _json, "writing": _json, "upright": _json})


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck))
@given(doc=st.one_of(st.fixed_dictionaries({"objects": st.lists(_item, max_size=3)}), _json),
       form=st.dictionaries(st.sampled_from(["name", "scenes", "objects", "survey_scenes", "seed"]),
                            st.text(max_size=12) | st.integers(min_value=-10, max_value=2**70).map(str)))
def test_fuzzed_study_creations_never_answer_500(fuzz_site, doc, form):
    app, admin, *_ = fuzz_site
    try:
        text = json.dumps(doc, allow_nan=True)
    except ValueError:  # an int too long for str(): send its digits by hand
        text = '{"objects": [{"id": "a", "w": %s, "d": 1}]}' % ("9" * 5000)
    r = admin.post("/admin/studies", data=form, headers=ADMIN,
                   files={"catalogue": ("f.json", text.encode("utf-8", "surrogatepass"), "application/json")},
                   follow_redirects=False)
    assert r.status_code in (303, 422), (text[:200], form, r.status_code, r.text[:300])


def test_locked_desk_page_says_so_and_the_script_disables_it(app, admin):
    c, tok, csrf = ready(app, admin, scenes="1", objects="3", survey_scenes="0")
    from tests.web.test_web_support import legal_positions

    assert submit(c, tok, 1, legal_positions(scene_data(c, tok, 1)), csrf).status_code == 200
    page = c.get(f"/p/{tok}/scene/1").text
    assert 'id="locked"' in page and "Saved (final)" in page and 'class="desk-layout locked"' in page
    assert csrf_of(page)
    # the object ratings reached with Back are shown locked too
    page = c.get(f"/p/{tok}/ratings").text
    assert 'id="locked"' in page and '<fieldset class="plain" disabled>' in page
