"""Benchmark the study app: scene submissions per second under concurrent participants.

Run: `python benchmarks/run.py study` (or this file; `--quick` for a smoke run).
A real `deskorg study serve` on loopback; participants are invited, consent and rate
before the clock starts. Measured in the same run:

* baseline: `GET /healthz` (one database query) from the same number of concurrent clients;
* scene submit: `POST /p/<token>/scene/<n>` of a 7-object desk (rules checked, one write
  transaction), each client submitting its own participant's scenes in order.

Prints requests per second, median and 95th-percentile latency of both, and the ratio of
submit to healthz throughput. Each submit is a durable commit (SQLite's default synchronous
mode fsyncs it), so the disk bounds the rate. Target: at least 10 submits per second with 50
clients (50 people each saving a desk every 5 s; real participants take far longer per desk).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np

from deskorg.core.catalogue import load_catalogue
from deskorg.web.db import Database
from deskorg.web.rules import sample_placement
from deskorg.web.scenes import scene_objects

TOKEN = "bench-token-0123456789"
ADMIN = {"Authorization": f"Bearer {TOKEN}"}
CSRF = re.compile(r'name="csrf_token" value="([^"]+)"')


def start(db: Path) -> tuple[subprocess.Popen, str, object]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    log = open(db.with_suffix(".log"), "wb")
    proc = subprocess.Popen([sys.executable, "-m", "deskorg", "study", "serve", "--db", str(db), "--port", str(port)],
                            env=dict(os.environ, DESKORG_ADMIN_TOKEN=TOKEN), stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    for _ in range(600):
        try:
            if httpx.get(url + "/healthz", timeout=1).status_code == 200:
                return proc, url, log
        except httpx.TransportError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("the server did not start")


def prepare(url: str, db_path: Path, clients: int, scenes: int) -> list[dict]:
    """Invite one participant per client; consent, rate and fetch their scenes (not timed)."""
    with httpx.Client(base_url=url, timeout=120) as adm:
        r = adm.post("/admin/studies", headers=ADMIN, data={"name": "bench", "scenes": str(scenes), "objects": "7",
                                                            "survey_scenes": "0"})
        sid = r.headers["location"].rsplit("/", 1)[1]
        tokens = [p["token"] for p in adm.post(f"/admin/studies/{sid}/invite", headers=ADMIN,
                                               data={"count": str(clients)}).json()["participants"]]
    cat = load_catalogue()
    db = Database(db_path)  # later scenes' pages open only after the earlier ones: read their objects here
    study = db.study(int(sid))
    out = []
    for i, tok in enumerate(tokens):
        c = httpx.Client(base_url=url, timeout=120, follow_redirects=True)
        csrf = CSRF.search(c.get(f"/p/{tok}/").text).group(1)
        c.post(f"/p/{tok}/consent", data={"csrf_token": csrf, "agree": "yes"})
        form = {"csrf_token": csrf}
        for it in cat:
            form.update({f"utility-{it.id}": str(it.utility), f"weight-{it.id}": it.weight, f"size-{it.id}": it.size})
        c.post(f"/p/{tok}/ratings", data=form)
        bodies = []
        pid = db.participant_by_token(tok).id
        for n in range(1, scenes + 1):
            objs = scene_objects(study, db.scene_items(pid, n))
            bodies.append(json.dumps({"positions": sample_placement(objs, study.desk,
                                                                    np.random.default_rng(1000 * i + n))}))
        out.append({"client": c, "token": tok, "csrf": csrf, "bodies": bodies})
    return out


def run(workers: list[dict], job) -> tuple[float, list[float]]:
    lat: list[float] = []

    def one(w):
        mine = []
        for req in job(w):
            t = time.perf_counter()
            r = req()
            mine.append(time.perf_counter() - t)
            assert r.status_code == 200, r.text
        return mine

    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=len(workers)) as pool:
        for m in pool.map(one, workers):
            lat.extend(m)
    return time.perf_counter() - t0, lat


def report(name: str, wall: float, lat: list[float]) -> float:
    rate = len(lat) / wall
    q = statistics.quantiles(lat, n=20)
    print(f"{name:14s} {len(lat):5d} requests  {rate:7.1f} req/s  median {statistics.median(lat) * 1e3:6.1f} ms  "
          f"p95 {q[18] * 1e3:6.1f} ms")
    return rate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--quick", action="store_true", help="10 clients x 2 scenes")
    args = ap.parse_args()
    if args.quick:
        args.clients, args.scenes = 10, 2
    with tempfile.TemporaryDirectory() as tmp:
        proc, url, log = start(Path(tmp) / "bench.sqlite")
        try:
            workers = prepare(url, Path(tmp) / "bench.sqlite", args.clients, args.scenes)
            print(f"{args.clients} concurrent clients, {args.scenes} scenes each, 7 objects per scene")
            wall, lat = run(workers, lambda w: [lambda: w["client"].get("/healthz")] * args.scenes)
            base = report("GET /healthz", wall, lat)
            wall, lat = run(workers, lambda w: [
                (lambda n=n, b=b: w["client"].post(f"/p/{w['token']}/scene/{n}", content=b,
                                                   headers={"X-CSRF-Token": w["csrf"],
                                                            "Content-Type": "application/json"}))
                for n, b in enumerate(w["bodies"], start=1)])
            sub = report("scene submit", wall, lat)
            print(f"submit / healthz throughput: {sub / base:.2f}")
            print(f"target >= 10 submits/s: {'met' if sub >= 10 else 'MISSED'} ({sub:.1f}/s)")
            for w in workers:
                w["client"].close()
        finally:
            proc.terminate()
            proc.wait(timeout=10)
            log.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
