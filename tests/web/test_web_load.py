"""Load: 50 simulated participants at once against `deskorg study serve` on loopback.

Every participant consents, rates the catalogue and submits every scene, some
scenes twice at the same moment (a double click, a retry); afterwards every
submission must be stored exactly once, with the positions that were sent.
"""

from __future__ import annotations

import json
import os
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from tests.web.test_web_support import (
    ADMIN,
    CSRF_RE,
    DATA_RE,
    TOKEN,
    legal_positions,
    ratings_form,
)

pytestmark = pytest.mark.slow  # whole-system tests: `pytest -m "not slow"` leaves them out

httpx = pytest.importorskip("httpx")
pytest.importorskip("uvicorn")

PARTICIPANTS = 50
SCENES = 3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def server(tmp_path):
    db = tmp_path / "load.sqlite"
    port = _free_port()
    env = dict(os.environ, DESKORG_ADMIN_TOKEN=TOKEN)
    log = open(tmp_path / "server.log", "wb")  # a file, not a pipe: a full pipe would stall the server
    # 50 participants all on loopback: one address, so its connection cap is raised as for a lab behind one NAT
    proc = subprocess.Popen([sys.executable, "-m", "deskorg", "study", "serve", "--db", str(db), "--port", str(port),
                             "--per-client-connections", "400"],
                            env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(url + "/healthz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"deskorg study serve did not come up: {(tmp_path / 'server.log').read_text()}")
            time.sleep(0.1)
        yield url, db
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover
            proc.kill()
        log.close()


def _participant(url: str, token: str, index: int) -> dict:
    sent = {}
    with httpx.Client(base_url=url, timeout=60, follow_redirects=True) as c:
        r = c.get(f"/p/{token}/")
        csrf = CSRF_RE.search(r.text).group(1)
        assert c.post(f"/p/{token}/consent", data={"csrf_token": csrf, "agree": "yes"}).status_code == 200
        r = c.post(f"/p/{token}/ratings", data=ratings_form(csrf, seed=index))
        assert r.status_code == 200 and "/scene/1" in str(r.url)
        for n in range(1, SCENES + 1):
            data = json.loads(DATA_RE.search(c.get(f"/p/{token}/scene/{n}").text).group(1))
            pos = legal_positions(data, seed=1000 * index + n)
            body = {"positions": pos}
            hdr = {"X-CSRF-Token": csrf}
            if n == 1 and index % 2 == 0:  # the same scene sent twice at the same moment
                results = []
                barrier = threading.Barrier(2)

                def send():
                    barrier.wait()
                    results.append(c.post(f"/p/{token}/scene/{n}", json=body, headers=hdr))

                twins = [threading.Thread(target=send) for _ in range(2)]
                for t in twins:
                    t.start()
                for t in twins:
                    t.join()
                assert [r.status_code for r in results] == [200, 200], [r.text for r in results]
                assert sorted(r.json()["changed"] for r in results) == [False, True]
            else:
                r = c.post(f"/p/{token}/scene/{n}", json=body, headers=hdr)
                assert r.status_code == 200, r.text
                if n == SCENES:  # a late retry of the last scene
                    assert c.post(f"/p/{token}/scene/{n}", json=body, headers=hdr).json()["changed"] is False
            sent[n] = pos
    return sent


def test_fifty_concurrent_participants_every_submission_stored_once(server):
    url, db = server
    with httpx.Client(base_url=url, timeout=60) as adm:
        r = adm.post("/admin/studies", headers=ADMIN, data={"name": "load", "scenes": str(SCENES), "objects": "7",
                                                             "survey_scenes": "1"})
        assert r.status_code == 303
        sid = int(r.headers["location"].rsplit("/", 1)[1])
        r = adm.post(f"/admin/studies/{sid}/invite", headers=ADMIN, data={"count": str(PARTICIPANTS)})
        tokens = [p["token"] for p in r.json()["participants"]]
    assert len(tokens) == PARTICIPANTS
    with ThreadPoolExecutor(max_workers=PARTICIPANTS) as pool:
        sent = list(pool.map(lambda it: _participant(url, it[1], it[0]), enumerate(tokens)))

    with sqlite3.connect(db) as conn:
        rows = conn.execute("SELECT p.token, pl.n, pl.positions_json FROM placements pl "
                            "JOIN participants p ON p.id = pl.participant_id").fetchall()
        n_ratings = conn.execute("SELECT COUNT(*) FROM object_ratings").fetchone()[0]
        rated = conn.execute("SELECT COUNT(*) FROM participants WHERE rated_at IS NOT NULL").fetchone()[0]
    assert len(rows) == PARTICIPANTS * SCENES
    assert len({(t, n) for t, n, _ in rows}) == len(rows)  # exactly once each
    stored = {(t, n): json.loads(p) for t, n, p in rows}
    for tok, mine in zip(tokens, sent):
        for n, pos in mine.items():
            assert stored[(tok, n)] == pos
    assert rated == PARTICIPANTS and n_ratings == PARTICIPANTS * 17
    with httpx.Client(base_url=url, timeout=60) as adm:
        prog = adm.get(f"/admin/studies/{sid}/progress.json", headers=ADMIN).json()["participants"]
    assert all(p["scenes_done"] == SCENES for p in prog)
    # participant links are keys: the server's log (uvicorn's access log included) names none of them
    log = (db.parent / "server.log").read_text()
    assert '"GET /p/<token>/' in log and not [t for t in tokens if t in log]
