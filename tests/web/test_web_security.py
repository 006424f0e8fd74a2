"""The study app's security rules: researcher auth, participant isolation, CSRF, escaping, SQL."""

from __future__ import annotations

import json

import pytest

from deskorg.web import create_app
from tests.web.test_web_support import (
    ADMIN,
    TOKEN,
    client,
    complete,
    consent,
    create_study,
    csrf_of,
    invite,
    legal_positions,
    rate,
    scene_data,
    submit,
)

EVIL = '<script>alert("x")</script>'


@pytest.mark.parametrize("token", [None, ""])
def test_researcher_pages_are_off_without_a_configured_token(tmp_path, token):
    c = client(create_app(tmp_path / "s.sqlite", token))
    for path in ("/admin/", "/admin/login", "/admin/studies/1", "/admin/studies/1/export.zip"):
        assert c.get(path).status_code == 403, path
    assert c.get("/admin/", headers={"Authorization": "Bearer "}).status_code == 403
    r = c.post("/admin/studies", data={"name": "x"}, headers={"Authorization": "Bearer anything"})
    assert r.status_code == 403
    assert c.post("/admin/login", data={"token": ""}).status_code == 403


def test_researcher_pages_need_the_token(app):
    c = client(app)
    sid = create_study(c)
    for path in ("/admin/", f"/admin/studies/{sid}", f"/admin/studies/{sid}/progress.json",
                 f"/admin/studies/{sid}/export.zip"):
        assert c.get(path).status_code == 401, path
        assert c.get(path, headers={"Authorization": "Bearer wrong"}).status_code == 401, path
        assert c.get(path, headers={"Authorization": f"Basic {TOKEN}"}).status_code == 401, path
        assert c.get(path, headers={"Authorization": "Bearer t\u00f6ken".encode()}).status_code == 401, path
        assert c.get(path, headers=ADMIN).status_code == 200, path
    r = c.post(f"/admin/studies/{sid}/invite", data={"count": "3"}, headers={"Authorization": "Bearer wrong"})
    assert r.status_code == 401
    assert c.post(f"/admin/studies/{sid}/invite", data={"count": "3"}).status_code == 401
    assert app.state.db.participants(sid) == []


def test_a_session_from_another_admin_token_is_not_accepted(tmp_path):
    path = tmp_path / "s.sqlite"
    c = client(create_app(path, "F1rst-kT9q_Xv2LpW8zR4mNc"))
    csrf = csrf_of(c.get("/admin/login").text)
    assert c.post("/admin/login", data={"csrf_token": csrf, "token": "F1rst-kT9q_Xv2LpW8zR4mNc"}).status_code == 200
    # the same database (same cookie-signing secret), restarted with a new token
    c2 = client(create_app(path, "S3cnd-Yh7u_Qb5JdE1tK6wPa"))
    c2.cookies = c.cookies
    assert c2.get("/admin/").status_code == 401


def test_participant_tokens_are_unguessable_and_wrong_ones_get_404(app):
    c = client(app)
    sid = create_study(c)
    toks = invite(c, sid, 20)
    assert len(set(toks)) == 20 and all(len(t) >= 32 for t in toks)
    for bad in ("nope", "x" * 32, toks[0][:-1] + ("A" if toks[0][-1] != "A" else "B"), "' OR '1'='1", "%00" * 10):
        for path in ("/", "/consent", "/ratings", "/scene/1", "/survey/1", "/survey/1/picture.png", "/done"):
            assert c.get(f"/p/{bad}{path}").status_code == 404, (bad, path)
    assert c.get("/p/").status_code == 404


def test_participants_see_only_their_own_pages(app):
    adm = client(app)
    sid = create_study(adm, scenes="2", objects="4", survey_scenes="1")
    a, b = invite(adm, sid, 2)
    ca, cb = client(app), client(app)
    complete(ca, a, seed=1)
    complete(cb, b, seed=2)
    assert adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN).status_code == 200
    # Each link is the only key to its participant's data: A's pages show nothing of B's.
    for path in ("/consent", "/ratings", "/scene/1", "/scene/2", "/survey/1", "/done"):
        html = ca.get(f"/p/{a}{path}").text
        assert b not in html and "p02" not in html, path
    with app.state.db.read() as conn:
        rows = {(r[0], r[1]): bytes(r[2]) for r in conn.execute(
            "SELECT p.token, si.position, si.png FROM survey_items si JOIN participants p ON p.id = si.participant_id")}
    for pos in (1, 2, 3):
        assert ca.get(f"/p/{a}/survey/{pos}/picture.png").content == rows[(a, pos)]
    assert ca.get(f"/p/{a}/survey/4").status_code == 404  # only 1 scene x 3 conditions
    # the researcher's pages are not reachable with a participant's session
    assert ca.get("/admin/").status_code == 401


def test_csrf_is_required_on_every_cookie_authenticated_post(app):
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)
    c = client(app)
    r = c.get(f"/p/{tok}/")
    csrf = csrf_of(r.text)
    for sent in (None, "", "forged", csrf[:-1], "f\u00f6rged \u2603"):
        data = {"agree": "yes"} if sent is None else {"agree": "yes", "csrf_token": sent}
        assert c.post(f"/p/{tok}/consent", data=data).status_code == 403
    assert app.state.db.participants(sid)[0].consented_at is None
    # a token from another session does not work either
    other = csrf_of(client(app).get(f"/p/{tok}/").text)
    assert c.post(f"/p/{tok}/consent", data={"agree": "yes", "csrf_token": other}).status_code == 403
    c.post(f"/p/{tok}/consent", data={"agree": "yes", "csrf_token": csrf})
    rate(c, tok, csrf)
    data = scene_data(c, tok, 1)
    pos = legal_positions(data)
    # the JSON API needs the header; a form field or nothing is refused
    assert c.post(f"/p/{tok}/scene/1", json={"positions": pos}).status_code == 403
    assert c.post(f"/p/{tok}/scene/1", json={"positions": pos}, headers={"X-CSRF-Token": "forged"}).status_code == 403
    assert "security token" in c.post(f"/p/{tok}/scene/1", json={"positions": pos}).json()["error"]
    assert submit(c, tok, 1, pos, csrf).status_code == 200
    # researcher forms with the login cookie need it too (bearer requests carry no cookie and need none)
    csrf_l = csrf_of(adm.get("/admin/login").text)
    adm.post("/admin/login", data={"csrf_token": csrf_l, "token": TOKEN})
    assert adm.post(f"/admin/studies/{sid}/invite", data={"count": "2"}).status_code == 403
    assert adm.post("/admin/login", data={"token": TOKEN}).status_code == 403
    assert len(app.state.db.participants(sid)) == 1


def test_names_are_escaped_in_pages(app):
    adm = client(app)
    cat = {"objects": [{"id": "evil", "name": EVIL + "</script><b>x", "color": "red", "shape": "cube",
                        "size": "small", "weight": "light", "rigidity": "hard", "utility": 3, "w": 0.1, "d": 0.1}]}
    r = adm.post("/admin/studies", data={"name": EVIL, "scenes": "1", "objects": "2", "survey_scenes": "0"},
                 files={"catalogue": ("c.json", json.dumps(cat).encode(), "application/json")}, headers=ADMIN)
    assert r.status_code == 200
    sid = app.state.db.studies()[0].id
    (tok,) = invite(adm, sid, labels=['<img src=x onerror="alert(1)">'])
    pages = [adm.get("/admin/", headers=ADMIN).text, adm.get(f"/admin/studies/{sid}", headers=ADMIN).text]
    c = client(app)
    csrf = consent(c, tok)
    pages.append(c.get(f"/p/{tok}/consent").text)
    pages.append(c.get(f"/p/{tok}/ratings").text)
    c.post(f"/p/{tok}/ratings", data={"csrf_token": csrf, "utility-evil": "3", "weight-evil": "light",
                                      "size-evil": "small"})
    scene_page = c.get(f"/p/{tok}/scene/1").text
    pages.append(scene_page)
    for html in pages:
        assert EVIL not in html and "<img src=x" not in html and "<b>x" not in html
    assert "&lt;script&gt;" in pages[0]
    # the scene's data block is JSON with < escaped, so it cannot close its <script> element
    block = scene_page.split('id="scene-data">', 1)[1].split("</script>", 1)[0]
    assert json.loads(block)["objects"][0]["name"] == EVIL + "</script><b>x"


def test_security_headers_and_cookie_flags(app):
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)
    r = client(app).get(f"/p/{tok}/consent")
    csp = r.headers["content-security-policy"]
    assert "default-src 'self'" in csp and "script-src 'self'" in csp and "frame-ancestors 'none'" in csp
    assert r.headers["x-frame-options"] == "DENY" and r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["referrer-policy"] == "no-referrer" and r.headers["cache-control"] == "no-store"
    cookie = r.headers["set-cookie"].lower()
    assert "httponly" in cookie and "samesite=lax" in cookie


def test_sql_metacharacters_are_data(app):
    adm = client(app)
    name = "Robert'); DROP TABLE studies;--"
    sid = create_study(adm, name=name)
    (tok,) = invite(adm, sid, labels=["p' OR '1'='1"])
    assert app.state.db.study(sid).name == name
    assert app.state.db.participants(sid)[0].label == "p' OR '1'='1"
    assert client(app).get(f"/p/{tok}/").status_code == 200
    assert client(app).get("/p/' OR '1'='1' --/").status_code == 404


def test_oversized_requests_are_refused(app):
    adm = client(app)
    sid = create_study(adm)
    (tok,) = invite(adm, sid)
    c = client(app)
    csrf = consent(c, tok)
    r = c.post(f"/p/{tok}/ratings", content=b"x" * (2 << 20),
               headers={"Content-Type": "application/x-www-form-urlencoded", "X-CSRF-Token": csrf})
    assert r.status_code == 413
