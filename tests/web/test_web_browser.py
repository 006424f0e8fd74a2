"""The study app in real headless Chromium (Debian's package, driven by Playwright).

A participant consents, rates, organises a desk by drag and drop, reloads,
closes the browser and resumes, and the export holds what they did; the
researcher's pages; the security rules as a browser meets them.
"""

from __future__ import annotations

import http.server
import json
import threading
import zipfile

import pytest

from deskorg.core.scenefile import read_scenes
from deskorg.web.export import export_study
from tests.web.test_web_support import (
    ADMIN,
    BROWSER_MARKS,
    TOKEN,
    client,
    complete,
    create_study,
    invite,
    legal_positions,
)

pytestmark = BROWSER_MARKS
pytest.importorskip("playwright.sync_api")


@pytest.fixture
def new_page(browser):
    contexts = []

    def make(**kw):
        ctx = browser.new_context(viewport={"width": 1100, "height": 1150}, **kw)
        contexts.append(ctx)
        page = ctx.new_page()
        page.on("dialog", lambda d: pytest.fail(f"a page opened a dialog: {d.message}"))
        return page

    yield make
    for ctx in contexts:
        ctx.close()


def desk_frame(page):
    page.wait_for_selector(".obj")  # the desk script has run
    return page.evaluate("""() => { const d = document.getElementById('desk'), r = d.getBoundingClientRect();
        const data = JSON.parse(document.getElementById('scene-data').textContent);
        return {left: r.left + d.clientLeft, top: r.top + d.clientTop, scale: d.clientWidth / data.desk.width,
                W: data.desk.width, D: data.desk.depth, data: data}; }""")


def to_screen(f, x, y):
    return f["left"] + (x + f["W"] / 2) * f["scale"], f["top"] + (f["D"] / 2 - y) * f["scale"]


def drag(page, oid, sx, sy):
    bb = page.locator(f'.obj[data-id="{oid}"]').bounding_box()
    page.mouse.move(bb["x"] + bb["width"] / 2, bb["y"] + bb["height"] / 2)
    page.mouse.down()
    page.mouse.move(sx, sy, steps=6)
    page.mouse.up()


def client_state(page):
    return page.evaluate("""() => Array.from(document.querySelectorAll('#desk .obj')).map(e => e.dataset.id)""")


def organise(page, seed=0):
    """Drag every object to a legal spot (containers first, tools dropped onto them); returns the targets."""
    f = desk_frame(page)
    target = legal_positions(f["data"], seed)
    order = sorted(target, key=lambda k: target[k]["in"] is not None)
    for oid in order:
        t = target[oid]
        if t["in"]:  # drop onto the container's centre: the page stands it up in a free slot
            c = target[t["in"]]
            drag(page, oid, *to_screen(f, c["x"], c["y"]))
        else:
            drag(page, oid, *to_screen(f, t["x"], t["y"]))
    return target, f


def fill_ratings(page, skip=None):
    page.wait_for_selector("tr[data-item]")
    for row in page.locator("tr[data-item]").all():
        if row.get_attribute("data-item") == skip:
            continue
        row.locator("td.scale input[value='5']").check()
        row.locator("input[value='heavy']").check()
        row.locator("input[value='small']").check()


def to_first_desk(page, url, tok):
    """Open the link, consent and rate every object: the page shows desk 1."""
    page.goto(f"{url}/p/{tok}/")
    page.check("#agree")
    page.click("#consent-submit")
    fill_ratings(page)
    page.click("#ratings-submit")
    page.wait_for_url("**/scene/1")


def test_participant_drags_a_desk_reloads_resumes_and_the_export_has_it(site, new_page, tmp_path):
    app, url = site
    adm = client(app)
    sid = create_study(adm, scenes="2", objects="7")
    (tok,) = invite(adm, sid)
    page = new_page()
    page.goto(f"{url}/p/{tok}/")
    assert page.url.endswith("/consent")
    page.click("#consent-submit")  # not ticked: refused with a message
    assert "tick the box" in page.inner_text("#errors")
    page.check("#agree")
    page.click("#consent-submit")
    page.wait_for_url("**/ratings")
    fill_ratings(page, skip="mug")
    page.click("#ratings-submit")
    assert "coffee mug: choose a usefulness" in page.inner_text("#errors")
    assert page.locator("tr[data-item='mouse'] td.scale input[value='5']").is_checked()  # answers kept
    fill_ratings(page)
    page.click("#ratings-submit")
    page.wait_for_url("**/scene/1")

    assert page.is_disabled("#submit-scene")
    target, f = organise(page, seed=3)
    assert sorted(client_state(page)) == sorted(target)
    assert "All objects placed" in page.inner_text("#message")
    page.screenshot(path=str(tmp_path / "scene.png"), full_page=True)

    # a reload keeps the unsaved desk (a draft in the browser) ...
    page.reload()
    assert sorted(client_state(page)) == sorted(target)
    page.click("#submit-scene")
    page.wait_for_url("**/scene/2")

    # ... and after closing the browser the same link resumes where they were, with desk 1 saved on the server
    page.context.close()
    page = new_page()
    page.goto(f"{url}/p/{tok}/")
    assert page.url.endswith("/scene/2")
    page.goto(f"{url}/p/{tok}/scene/1")
    assert sorted(client_state(page)) == sorted(target)
    assert page.locator("#tray .obj").count() == 0

    export_study(app.state.db, app.state.db.study(sid), tmp_path / "export")
    (scene,) = read_scenes(tmp_path / "export" / "scenes.jsonl")
    assert scene.scene == "p01-s01"
    px = 1.5 / f["scale"]  # a pixel and a half of rounding
    for o in scene.objects:
        t = target[o.id]
        assert o.utility == 5 and o.weight == "heavy" and o.size == "small"
        if t["in"]:
            assert scene.relations.dir[(o.id, t["in"])] == "IN"
        else:
            assert abs(o.x - t["x"]) <= px and abs(o.y - t["y"]) <= px, (o.id, o.x, o.y, t)
            assert scene.relations.quad[o.id] == (1 if t["x"] >= 0 and t["y"] >= 0 else 2 if t["y"] >= 0
                                                  else 3 if t["x"] < 0 else 4)


def test_rule_breaking_desk_shows_the_servers_message_and_saves_nothing(site, new_page):
    app, url = site
    adm = client(app)
    sid = create_study(adm, scenes="1", objects="3")
    (tok,) = invite(adm, sid)
    page = new_page()
    to_first_desk(page, url, tok)
    target, f = organise(page, seed=1)
    first = sorted(t for t in target if not target[t]["in"])[0]
    drag(page, first, *to_screen(f, 0.0, 0.2))  # onto the line between quadrants 1 and 2
    assert "crosses a quadrant line" in page.inner_text("#message")
    assert "bad" in page.get_attribute(f'.obj[data-id="{first}"]', "class")
    assert page.is_disabled("#submit-scene")  # Save waits while a rule is broken
    # a client that sends it anyway (an old page, a script): the server refuses it with its own message
    page.evaluate("document.getElementById('submit-scene').disabled = false")
    page.click("#submit-scene")
    page.wait_for_selector("#message.error")
    assert "spans the quadrant line x = 0" in page.inner_text("#message")
    assert page.url.endswith("/scene/1")
    with app.state.db.read() as conn:
        assert conn.execute("SELECT COUNT(*) FROM placements").fetchone()[0] == 0


def test_researcher_flow_in_the_browser(site, new_page, tmp_path):
    app, url = site
    page = new_page(accept_downloads=True)
    page.goto(f"{url}/admin/")
    assert "Researcher login" in page.inner_text("h1")
    page.fill("#token", "wrong")
    page.click("#login-submit")
    assert "not right" in page.inner_text("#errors")
    page.fill("#token", TOKEN)
    page.click("#login-submit")
    name = "Desk <b>study</b> & co"
    page.fill("#study-name", name)
    page.click("#create-submit")
    assert page.inner_text("#study-title") == name  # shown as text, not markup
    page.fill("#invite-labels", "anna\n<i>ben</i>")
    page.click("#invite-submit")
    page.wait_for_selector("#participants")
    cells = page.locator("#participants tbody tr td:first-child").all_inner_texts()
    assert cells == ["anna", "<i>ben</i>"]
    page.click("#survey-submit")
    assert "No participant is waiting" in page.inner_text(".note")
    with page.expect_download() as dl:
        page.click("#export-link")
    path = tmp_path / "export.zip"
    dl.value.save_as(path)
    assert "study-1/summary.md" in zipfile.ZipFile(path).namelist()
    page.screenshot(path=str(tmp_path / "admin.png"), full_page=True)
    link = page.locator("code.link").first.inner_text()
    assert link.startswith(url + "/p/")
    page2 = new_page()
    page2.goto(link)
    assert page2.url.endswith("/consent") and "anna" in page2.inner_text("main")


def test_follow_up_survey_in_the_browser(site, new_page):
    app, url = site
    adm = client(app)
    sid = create_study(adm, scenes="1", objects="4", survey_scenes="1")
    a, b = invite(adm, sid, 2)
    complete(client(app), a, seed=1)
    complete(client(app), b, seed=2)
    assert adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN).json()["prepared"] == ["p01", "p02"]
    page = new_page()
    page.goto(f"{url}/p/{a}/")
    for i in (1, 2, 3):
        page.wait_for_url(f"**/survey/{i}")
        page.wait_for_load_state("load")  # the picture included
        assert page.evaluate("document.querySelector('img.survey').naturalWidth") > 100
        page.click("#survey-submit")  # nothing chosen: refused
        assert "choose a rating" in page.inner_text("#errors")
        page.check(f"input[name=rating][value='{i + 2}']")
        page.click("#survey-submit")
    page.wait_for_url("**/done")
    assert "including the follow-up survey" in page.inner_text("main")
    with app.state.db.read() as conn:
        got = [r[0] for r in conn.execute("SELECT rating FROM survey_items WHERE participant_id = 1 ORDER BY position")]
    assert got == [3, 4, 5]


class _EvilSite:
    """Another origin serving a page that auto-submits a forged form to the study app."""

    def __init__(self, action: str):
        html = (f'<form id="f" method="post" action="{action}"><input name="agree" value="yes"></form>'
                '<script>document.getElementById("f").submit()</script>').encode()

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                self.send_response(200)
                self.send_header("Content-Type", "text/html")
                self.end_headers()
                self.wfile.write(html)

            def log_message(self, *a):
                pass

        self.httpd = http.server.HTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_port}/"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def close(self):
        self.httpd.shutdown()


def test_security_rules_in_the_browser(site, new_page):
    app, url = site
    adm = client(app)
    cat = {"objects": [{"id": "evil", "name": '<img src=x onerror="alert(1)">', "color": "red", "shape": "cube",
                        "size": "small", "weight": "light", "rigidity": "hard", "utility": 3, "w": 0.1, "d": 0.1}]}
    r = adm.post("/admin/studies", data={"name": "<script>alert(2)</script>", "scenes": "1", "objects": "2",
                                         "survey_scenes": "0"},
                 files={"catalogue": ("c.json", json.dumps(cat).encode(), "application/json")}, headers=ADMIN)
    assert r.status_code == 200
    (tok,) = invite(adm, 1)
    page = new_page()
    # a wrong link
    resp = page.goto(f"{url}/p/{'x' * 32}/")
    assert resp.status == 404 and "Link not found" in page.inner_text("h1")
    # researcher pages without login
    assert page.goto(f"{url}/admin/studies/1").status == 401
    # the participant opens their link, then visits a hostile page that posts a forged consent form
    page.goto(f"{url}/p/{tok}/")
    evil = _EvilSite(f"{url}/p/{tok}/consent")
    try:
        with page.expect_response(lambda r: r.url.endswith("/consent") and r.request.method == "POST") as forged:
            page.goto(evil.url)
        assert forged.value.status == 403
    finally:
        evil.close()
    assert app.state.db.participants(1)[0].consented_at is None
    # names are shown as text; the dialog handler fails the test if any script ran
    page.goto(f"{url}/p/{tok}/")
    assert "<script>alert(2)</script>" in page.inner_text(".brand")
    page.check("#agree")
    page.click("#consent-submit")
    assert '<img src=x onerror="alert(1)">' in page.inner_text("table.ratings")
    page.check("input[name='utility-evil'][value='3']")
    page.check("input[name='weight-evil'][value='light']")
    page.check("input[name='size-evil'][value='small']")
    page.click("#ratings-submit")
    page.wait_for_url("**/scene/1")
    page.wait_for_selector(".obj .label")
    labels = page.locator(".obj .label").all_inner_texts()
    assert labels == ['<img src=x onerror="alert(1)">'] * 2
    assert page.locator("img").count() == 0


def test_turning_an_object_swaps_its_footprint(site, new_page, tmp_path):
    app, url = site
    adm = client(app)
    cat = {"objects": [{"id": "notebook", "name": "notebook", "color": "blue", "shape": "rectangle", "size": "large",
                        "weight": "heavy", "rigidity": "soft", "utility": 5, "w": 0.15, "d": 0.2}]}
    r = adm.post("/admin/studies", data={"name": "turn", "scenes": "1", "objects": "1", "survey_scenes": "0"},
                 files={"catalogue": ("c.json", json.dumps(cat).encode(), "application/json")}, headers=ADMIN)
    assert r.status_code == 200
    (tok,) = invite(adm, 1)
    page = new_page()
    to_first_desk(page, url, tok)
    f = desk_frame(page)
    drag(page, "o1", *to_screen(f, 0.4, 0.2))
    box = page.locator('.obj[data-id="o1"]').bounding_box()
    page.dblclick('.obj[data-id="o1"]')
    turned = page.locator('.obj[data-id="o1"]').bounding_box()
    assert turned["width"] == pytest.approx(box["height"], abs=1) and turned["height"] == pytest.approx(box["width"], abs=1)
    page.click("#submit-scene")
    page.wait_for_url("**/done")
    export_study(app.state.db, app.state.db.study(1), tmp_path / "export")
    (scene,) = read_scenes(tmp_path / "export" / "scenes.jsonl")
    (o,) = scene.objects
    assert (o.w, o.d) == (0.2, 0.15)
    assert abs(o.x - 0.4) < 2 / f["scale"] and abs(o.y - 0.2) < 2 / f["scale"]
