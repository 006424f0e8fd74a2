"""Helpers for the study-app tests (no tests here): a participant driven over HTTP, legal placements."""

from __future__ import annotations

import json
import os
import re
import warnings

import numpy as np
import pytest

from deskorg.core.catalogue import load_catalogue
from deskorg.core.domain import Desk, DeskObject
from deskorg.core.packing import place_by_quadrant
from deskorg.web.rules import sample_placement

pytest.importorskip("fastapi")
with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # starlette's testclient warns about httpx on import
    from fastapi.testclient import TestClient  # noqa: E402

TOKEN = "Zq8v-N3kLx_p7RtY2mWc9bHs"  # a fixed strong token (tests only)
ADMIN = {"Authorization": f"Bearer {TOKEN}"}
CSRF_RE = re.compile(r'(?:name="csrf_token"|id="csrf") value="([^"]+)"')
DATA_RE = re.compile(r'<script type="application/json" id="scene-data">(.*?)</script>', re.S)
#: the browser tests' Chromium (Debian's package) and its headless flags
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
#: a browser test module's marks (``pytestmark = BROWSER_MARKS``): slow, browser, skipped without Chromium
BROWSER_MARKS = [
    pytest.mark.slow,
    pytest.mark.browser,
    pytest.mark.skipif(not os.path.exists(CHROMIUM), reason=f"{CHROMIUM} is absent (Debian's chromium package; "
                                                            "scripts/test.sh installs it)"),
]


class QuadrantOrganizer:
    """A test double for the survey's generalised model: every object in the quadrant most often seen
    for its catalogue item in training (learned state: ``quad_``), laid out in rows."""

    def fit(self, scenes, y=None):
        votes: dict[str, list[int]] = {}
        for s in scenes:
            for o in s.objects:
                votes.setdefault(o.extra.get("item", o.id), []).append(s.relations.quad[o.id])
        self.quad_ = {k: max(set(v), key=v.count) for k, v in votes.items()}
        return self

    def organize(self, scenes):
        from deskorg.core.annotation import annotate

        out = []
        for s in scenes:
            quads = {o.id: self.quad_.get(o.extra.get("item"), 1) for o in s.objects}
            placed = place_by_quadrant(s.desk, s.objects, quads, order_key=lambda o: (o.id,), reverse=False, rng=None, into_container=True)
            out.append(annotate(s.with_objects(placed)))
        return out


def double_organizer(study):
    return QuadrantOrganizer()


def client(app) -> TestClient:
    return TestClient(app)


def create_study(c: TestClient, **form) -> int:
    data = {"name": "Pilot", "scenes": "2", "objects": "4", "survey_scenes": "1", "seed": "3"}
    data.update(form)
    r = c.post("/admin/studies", data=data, headers=ADMIN, follow_redirects=False)
    assert r.status_code == 303, r.text
    return int(r.headers["location"].rsplit("/", 1)[1])


def invite(c: TestClient, study_id: int, count: int = 1, labels=None) -> list[str]:
    data = {"count": str(count)} if labels is None else {"labels": "\n".join(labels)}
    r = c.post(f"/admin/studies/{study_id}/invite", data=data, headers=ADMIN)
    assert r.status_code == 200, r.text
    return [p["token"] for p in r.json()["participants"]]


def csrf_of(html: str) -> str:
    m = CSRF_RE.search(html)
    assert m, "page has no CSRF token"
    return m.group(1)


def consent(c: TestClient, token: str) -> str:
    """Open the participant's link and consent; returns the session's CSRF token."""
    r = c.get(f"/p/{token}/")
    assert r.status_code == 200 and "/consent" in str(r.url)
    csrf = csrf_of(r.text)
    r = c.post(f"/p/{token}/consent", data={"csrf_token": csrf, "agree": "yes"})
    assert r.status_code == 200 and str(r.url).endswith("/ratings"), r.url
    return csrf


def ratings_form(csrf: str, catalogue=None, seed: int = 0) -> dict[str, str]:
    rng = np.random.default_rng(seed)
    form = {"csrf_token": csrf}
    for it in catalogue or load_catalogue():
        form[f"utility-{it.id}"] = str(int(rng.integers(1, 8)))
        form[f"weight-{it.id}"] = ("light", "heavy")[int(rng.integers(2))]
        form[f"size-{it.id}"] = ("small", "large")[int(rng.integers(2))]
    return form


def rate(c: TestClient, token: str, csrf: str, seed: int = 0) -> dict[str, str]:
    form = ratings_form(csrf, seed=seed)
    r = c.post(f"/p/{token}/ratings", data=form)
    assert r.status_code == 200 and "/scene/1" in str(r.url), (r.status_code, r.url)
    return form


def ready(app, admin: TestClient, **study) -> tuple[TestClient, str, str]:
    """A new study (``create_study`` fields) and one participant who consented and rated: client, token, CSRF."""
    sid = create_study(admin, **study)
    (tok,) = invite(admin, sid)
    c = client(app)
    csrf = consent(c, tok)
    rate(c, tok, csrf)
    return c, tok, csrf


def scene_data(c: TestClient, token: str, n: int) -> dict:
    r = c.get(f"/p/{token}/scene/{n}")
    assert r.status_code == 200, r.text
    return json.loads(DATA_RE.search(r.text).group(1))


def objects_of(data: dict) -> list[DeskObject]:
    """The scene's objects as the page describes them (with catalogue flags, for placing)."""
    out = []
    for o in data["objects"]:
        extra = {"container": o["container"], "writing": o["writing"], "upright": o["upright"]}
        out.append(DeskObject(id=o["id"], name=o["name"], color=o["color"], shape=o["shape"], size="small",
                              weight="light", rigidity="hard", utility=4, w=o["w"], d=o["d"], extra=extra))
    return out


def legal_positions(data: dict, seed: int = 0) -> dict:
    """A placement of the page's scene that follows the study's rules (writing tools IN a container)."""
    desk = Desk(data["desk"]["width"], data["desk"]["depth"])
    return sample_placement(objects_of(data), desk, np.random.default_rng(seed))


def submit(c: TestClient, token: str, n: int, positions: dict, csrf: str):
    return c.post(f"/p/{token}/scene/{n}", json={"positions": positions}, headers={"X-CSRF-Token": csrf})


def complete(c: TestClient, token: str, seed: int = 0) -> str:
    """Consent, rate and submit every scene; returns the CSRF token."""
    csrf = consent(c, token)
    rate(c, token, csrf, seed)
    n = 1
    while True:
        data = scene_data(c, token, n)
        r = submit(c, token, n, legal_positions(data, seed + n), csrf)
        assert r.status_code == 200, r.text
        if "/scene/" not in r.json()["next"]:
            return csrf
        n += 1


class LiveServer:
    """A real uvicorn server for ``app`` on a free loopback port, in a background thread."""

    def __init__(self, app):
        import socket
        import threading

        import uvicorn

        sock = socket.socket()
        sock.bind(("127.0.0.1", 0))
        self.port = sock.getsockname()[1]
        sock.close()
        self.url = f"http://127.0.0.1:{self.port}"
        self.server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=self.port, log_level="warning",
                                                    lifespan="off"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self):
        import time

        self.thread.start()
        deadline = time.monotonic() + 20
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("uvicorn did not start")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc):
        self.server.should_exit = True
        self.thread.join(timeout=10)
