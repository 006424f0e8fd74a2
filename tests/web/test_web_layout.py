"""The participant's pages on a laptop screen, in headless Chromium: 1366x768 and 1280x720.

Desk, tray and Save in view without scrolling; positions in metres whatever the scale; no jump when an
object is picked up; a whole desk placed and saved with the keyboard alone, with visible focus; a locked
desk reached with Back looks and behaves locked; survey controls above the fold; and axe-core
(axe-playwright-python bundles it) finds no serious or critical accessibility violation.

Screenshots are kept in ``build/test-artefacts/web/`` (ignored by git; ``$DESKORG_ARTEFACTS`` moves it).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.web.test_web_browser import desk_frame, drag, to_first_desk, to_screen
from tests.web.test_web_support import (
    ADMIN,
    BROWSER_MARKS,
    client,
    complete,
    create_study,
    invite,
)

pytestmark = BROWSER_MARKS
pytest.importorskip("playwright.sync_api")
SIZES = [(1366, 768), (1280, 720)]
ARTEFACTS = Path(os.environ.get("DESKORG_ARTEFACTS") or Path(__file__).resolve().parents[2] / "build" /
                 "test-artefacts" / "web")


def shot(page, name: str) -> None:
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTEFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    print(f"screenshot: {path}")


def open_page(browser, size, **kw):
    ctx = browser.new_context(viewport={"width": size[0], "height": size[1]}, **kw)
    page = ctx.new_page()
    page.on("dialog", lambda d: pytest.fail(f"a page opened a dialog: {d.message}"))
    return ctx, page


def in_view(page, selector: str) -> dict:
    box = page.locator(selector).first.bounding_box()
    vw, vh = page.evaluate("[innerWidth, innerHeight]")
    assert box is not None, f"{selector} is not shown"
    assert box["x"] >= 0 and box["y"] >= 0 and box["x"] + box["width"] <= vw + 0.5 and \
        box["y"] + box["height"] <= vh + 0.5, f"{selector} at {box} is not inside the {vw}x{vh} window"
    return box


def first_desk(site, browser, size, **study):
    """A new study (``create_study`` fields) and a participant on its desk 1 in a ``size`` window:
    (app, token, context, page)."""
    app, url = site
    adm = client(app)
    (tok,) = invite(adm, create_study(adm, survey_scenes="0", **study))
    ctx, page = open_page(browser, size)
    to_first_desk(page, url, tok)
    return app, tok, ctx, page


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_desk_tray_and_save_in_view_and_positions_in_metres(site, browser, size):
    app, tok, ctx, page = first_desk(site, browser, size, scenes="2", objects="7")
    f = desk_frame(page)
    assert page.evaluate("scrollY") == 0
    desk = in_view(page, "#desk")
    in_view(page, "#submit-scene")
    in_view(page, "#tray")
    for el in page.locator("#tray .obj").all():  # every object to place is in sight
        b = el.bounding_box()
        assert b["y"] + b["height"] <= size[1], b
    assert desk["width"] >= 0.55 * size[0], "the desk should use the room it has"
    shot(page, f"desk-{size[0]}x{size[1]}")
    # the desk is scaled to the window, positions are still metres: drop o1 at (0.4, 0.2) and read it back
    drag(page, "o1", *to_screen(f, 0.4, 0.2))
    got = page.evaluate("JSON.parse(localStorage.getItem('deskorg-draft:' + "
                        "JSON.parse(document.getElementById('scene-data').textContent).submit))")
    assert abs(got["o1"]["x"] - 0.4) < 2 / f["scale"] and abs(got["o1"]["y"] - 0.2) < 2 / f["scale"], got
    ctx.close()


def test_picking_up_from_the_tray_moves_nothing_under_the_pointer(site, browser):
    app, tok, ctx, page = first_desk(site, browser, SIZES[0], scenes="1", objects="7")
    desk_frame(page)
    boxes = lambda: {e.get_attribute("data-id"): e.bounding_box() for e in page.locator("#tray .obj").all()}  # noqa: E731
    before = boxes()
    first = page.locator("#tray .obj").first
    b = first.bounding_box()
    cx, cy = b["x"] + b["width"] / 2, b["y"] + b["height"] / 2
    page.mouse.move(cx, cy)
    page.mouse.down()
    page.mouse.move(cx + 1, cy + 1)
    lifted = page.locator(".obj.dragging").bounding_box()
    assert abs(lifted["x"] + lifted["width"] / 2 - cx - 1) < 2 and abs(lifted["y"] + lifted["height"] / 2 - cy - 1) < 2
    after = boxes()
    for oid, bb in after.items():
        assert abs(bb["x"] - before[oid]["x"]) < 0.5 and abs(bb["y"] - before[oid]["y"]) < 0.5, oid
    assert page.evaluate("scrollY") == 0
    page.mouse.up()
    ctx.close()


def test_a_whole_desk_placed_and_saved_with_the_keyboard(site, browser):
    app, tok, ctx, page = first_desk(site, browser, SIZES[1], scenes="2", objects="5")
    desk_frame(page)
    n = page.locator("#tray .obj").count()
    for k in range(n):
        # Tab reaches an object still in the tray; its focus is visible
        for _ in range(60):
            page.keyboard.press("Tab")
            if page.evaluate("document.activeElement.matches('#tray .obj')"):
                break
        else:
            pytest.fail("Tab never reached an object in the tray")
        assert page.evaluate("getComputedStyle(document.activeElement).outlineStyle") != "none"
        oid = page.evaluate("document.activeElement.dataset.id")
        page.keyboard.press("Enter")  # picked up: onto the desk, held
        assert page.locator(f'#desk .obj.held[data-id="{oid}"]').count() == 1
        if k == 0:
            x0 = page.locator(f'.obj[data-id="{oid}"]').bounding_box()["x"]
            page.keyboard.press("ArrowLeft")
            page.keyboard.press("ArrowLeft")
            assert page.locator(f'.obj[data-id="{oid}"]').bounding_box()["x"] < x0  # arrows move it
            page.keyboard.press("Escape")  # cancelled: back to the tray
            assert page.locator(f'#tray .obj[data-id="{oid}"]').count() == 1
            page.keyboard.press("Enter")
        page.keyboard.press("Enter")  # put down
        assert page.locator(f'#desk .obj[data-id="{oid}"]:not(.held)').count() == 1
    assert page.locator("#tray .obj").count() == 0
    assert page.locator(".obj.bad").count() == 0, page.inner_text("#message")
    shot(page, "keyboard-placed-1280x720")
    # spread out, not lined up along the top edge, and no label over another object or label
    boxes = page.evaluate("""() => Array.from(document.querySelectorAll('#desk .obj')).map(e => {
        const r = e.getBoundingClientRect(), l = e.querySelector('.label').getBoundingClientRect();
        return {id: e.dataset.id, obj: [r.left, r.top, r.right, r.bottom], label: [l.left, l.top, l.right, l.bottom],
                inside: e.classList.contains('inside')}; })""")
    desk = page.locator("#desk").bounding_box()

    def hit(a, b):
        return min(a[2], b[2]) - max(a[0], b[0]) > 0.5 and min(a[3], b[3]) - max(a[1], b[1]) > 0.5

    for a in boxes:
        for b in boxes:
            if a["id"] != b["id"] and not a["inside"]:
                assert not hit(a["label"], b["label"]), (a, b)
                assert not hit(a["label"], b["obj"]), (a, b)
    near_top = [b["id"] for b in boxes if b["obj"][1] - desk["y"] < 0.12 * desk["height"]]
    assert len(near_top) <= 1, f"{near_top} line up along the desk's top edge"
    page.focus("#submit-scene")
    page.keyboard.press("Enter")
    page.wait_for_url("**/scene/2")
    pid = app.state.db.participant_by_token(tok).id
    assert set(app.state.db.placement(pid, 1)) == {f"o{i}" for i in range(1, n + 1)}
    ctx.close()


def _overlap(a: dict, b: dict) -> bool:
    return (min(a["x"] + a["width"], b["x"] + b["width"]) - max(a["x"], b["x"]) > 0.5 and
            min(a["y"] + a["height"], b["y"] + b["height"]) - max(a["y"], b["y"]) > 0.5)


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_a_long_rule_message_covers_no_control_and_save_waits_for_the_rules(site, browser, size):
    app, tok, ctx, page = first_desk(site, browser, size, scenes="1", objects="9")
    desk_frame(page)
    # every object in a heap across the middle: each crosses a line and lies on every other one
    page.evaluate("""() => { const d = JSON.parse(document.getElementById('scene-data').textContent), s = {};
        d.objects.forEach((o, i) => { s[o.id] = {x: 0.001 * i, y: 0.001 * i, in: null}; });
        localStorage.setItem('deskorg-draft:' + d.submit, JSON.stringify(s)); }""")
    page.reload()
    desk_frame(page)
    text = page.inner_text("#message")
    assert len(text) > 900, text[:200]
    msg = page.locator("#message").bounding_box()
    for sel in ("#submit-scene", "#hint summary", "#desk", "h1"):
        box = in_view(page, sel)
        assert not _overlap(msg, box), f"the message at {msg} covers {sel} at {box}"
    tray = page.locator("#tray").bounding_box()
    assert not _overlap(msg, tray)
    in_view(page, "#message")
    shot(page, f"long-message-{size[0]}x{size[1]}")
    assert page.locator("#message li").count() >= 9  # one line per broken rule
    assert page.is_disabled("#submit-scene")  # violations show: Save waits
    # fixing the heap (a legal desk) enables Save and empties the list
    page.evaluate("""() => { const d = JSON.parse(document.getElementById('scene-data').textContent);
        localStorage.removeItem('deskorg-draft:' + d.submit); }""")
    page.reload()
    desk_frame(page)
    assert page.locator("#message li").count() == 0
    ctx.close()


def test_a_locked_desk_reached_with_back_looks_and_behaves_locked(site, browser):
    app, url = site
    adm = client(app)
    sid = create_study(adm, scenes="1", objects="3", survey_scenes="0")
    (tok,) = invite(adm, sid)
    c = client(app)
    complete(c, tok)
    pid = app.state.db.participant_by_token(tok).id
    stored = app.state.db.placement(pid, 1)
    ctx, page = open_page(browser, SIZES[0])
    page.goto(f"{url}/p/{tok}/scene/1")
    f = desk_frame(page)
    assert page.is_visible("#locked") and page.is_disabled("#submit-scene")
    # the notice once: the page's note, not the note and the message again
    assert page.inner_text("main").count("saved and final") == 1, page.inner_text("main")
    assert not page.is_visible("#message")
    box = page.locator('.obj[data-id="o1"]').bounding_box()
    drag(page, "o1", *to_screen(f, -0.6, -0.3))
    assert page.locator('.obj[data-id="o1"]').bounding_box() == box  # did not move
    page.focus('.obj[data-id="o1"]')
    page.keyboard.press("Enter")
    assert page.locator(".obj.held").count() == 0
    assert page.is_disabled("#submit-scene")
    shot(page, "locked-1366x768")
    assert app.state.db.placement(pid, 1) == stored
    ctx.close()


@pytest.mark.parametrize("size", SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_survey_controls_above_the_fold(site, browser, size):
    app, url = site
    adm = client(app)
    sid = create_study(adm, scenes="1", objects="7", survey_scenes="1")
    a, b = invite(adm, sid, 2)
    complete(client(app), a, seed=1)
    complete(client(app), b, seed=2)
    assert adm.post(f"/admin/studies/{sid}/survey", headers=ADMIN).json()["prepared"] == ["p01", "p02"]
    ctx, page = open_page(browser, size)
    page.goto(f"{url}/p/{a}/")
    page.wait_for_url("**/survey/1")
    page.wait_for_load_state("load")
    in_view(page, "img.survey")
    in_view(page, "#survey-submit")
    for r in range(1, 6):
        in_view(page, f"input[name=rating][value='{r}']")
    shot(page, f"survey-{size[0]}x{size[1]}")
    ctx.close()


def test_no_serious_accessibility_violations(site, browser):
    from axe_playwright_python.sync_playwright import Axe

    app, url = site
    adm = client(app)
    sid = create_study(adm, scenes="1", objects="4", survey_scenes="1")
    a, b = invite(adm, sid, 2)
    complete(client(app), b, seed=2)
    # axe is injected as a script: the pages' CSP (script-src 'self') would refuse it
    ctx, page = open_page(browser, SIZES[0], bypass_csp=True)
    axe = Axe()
    found = {}

    def audit(name):
        res = axe.run(page)
        bad = [v for v in res.response["violations"] if v.get("impact") in ("serious", "critical")]
        found[name] = [f"{v['id']}: {v['help']} ({len(v['nodes'])}: "
                       f"{'; '.join(n['target'][0] for n in v['nodes'][:3])})" for v in bad]

    page.goto(f"{url}/p/{a}/")
    audit("consent")
    page.check("#agree")
    page.click("#consent-submit")
    page.wait_for_selector("tr[data-item]")
    audit("ratings")
    from tests.web.test_web_browser import fill_ratings

    fill_ratings(page)
    page.click("#ratings-submit")
    page.wait_for_url("**/scene/1")
    desk_frame(page)
    audit("desk")
    page.goto(f"{url}/admin/login")
    audit("admin login")
    assert found == {k: [] for k in found}, found
    ctx.close()
