"""Benchmark the study app: scene submit latency under concurrent participants, and a soak test.

Run: `python benchmarks/run.py study` (or this file; `--quick` for a smoke run, `--no-soak`
to skip the soak). A real `deskorg study serve` on loopback; participants are invited,
consent and rate before the clock starts. Measured in the same run:

* baseline: `GET /healthz` (a query and the write lock taken and released) from the same
  number of concurrent clients;
* scene submit: `POST /p/<token>/scene/<n>` of a 7-object desk (rules checked, one write,
  answered after its fsync'd commit: `synchronous = FULL`, group-committed with the writes queued
  beside it), each client submitting its own participant's scenes in order.

Prints requests per second, p50, p95 and max latency of both, the CPU time per request of the
server (user + system, from /proc) and of this client (a figure the machine's load hardly
changes, unlike latency), and the ratio of submit to healthz throughput. Targets: p95 of a submit under 200 ms with 50 concurrent clients, and at
least 10 submits per second (50 people each saving a desk every 5 s; real participants take
far longer per desk).

The soak (bounded: 50 participants x 30 desks, a 600 s deadline, loopback only): every
participant does the whole flow (consent, ratings, 30 desks, the survey) while the server is
killed with SIGKILL once in the middle and restarted on the same database; clients retry what
was not acknowledged. It then checks that every acknowledged write is stored exactly once, with
what was sent, that `PRAGMA integrity_check` is ok and that the export holds the same. The soak's
server is the study app under uvicorn with the `random` model as the survey's organiser (the
forest would train 50 leave-one-out models, which measures the model, not the app).  A missed
target, or a soak problem, prints ``MISSED:`` and exits 1.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import signal
import socket
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import numpy as np

from deskorg.core.catalogue import load_catalogue
from deskorg.core.domain import Desk, DeskObject
from deskorg.web.db import Database
from deskorg.web.rules import sample_placement
from deskorg.web.scenes import scene_objects

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, load, quick_args  # noqa: E402

TOKEN = "Bn7c-Hq2x_Lk9vTw4ZpR8mYd"  # a fixed strong token (benchmark only)
ADMIN = {"Authorization": f"Bearer {TOKEN}"}
CSRF = re.compile(r'name="csrf_token" value="([^"]+)"')


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: the soak's server: the study app with a model that trains instantly (see the module docstring)
SOAK_SERVER = """
import os, sys, uvicorn
from deskorg.models.registry import make_model
from deskorg.web import create_app
from deskorg.web.serve import Limits, server_config
app = create_app(sys.argv[1], os.environ["DESKORG_ADMIN_TOKEN"], per_client_requests=400,
                 organizer=lambda study: make_model("random", random_state=study.seed))
uvicorn.Server(server_config(app, port=int(sys.argv[2]), limits=Limits(per_client=400), log_level="warning")).run()
"""


def start(db: Path, port: int | None = None, soak: bool = False) -> tuple[subprocess.Popen, str, object]:
    port = port or free_port()
    log = open(db.with_suffix(".log"), "ab")
    cmd = ([sys.executable, "-c", SOAK_SERVER, str(db), str(port)] if soak else
           # every client is on loopback (one address): its cap raised as for a lab behind one NAT
           [sys.executable, "-m", "deskorg", "study", "serve", "--db", str(db), "--port", str(port),
            "--per-client-connections", "400"])
    return launch(cmd, port, log)


def launch(cmd: list[str], port: int, log, **popen) -> tuple[subprocess.Popen, str, object]:
    """Run the server command ``cmd`` (admin token in its environment) and wait until /healthz answers."""
    proc = subprocess.Popen(cmd, env=dict(os.environ, DESKORG_ADMIN_TOKEN=TOKEN), stdout=log, stderr=subprocess.STDOUT,
                            **popen)
    url = f"http://127.0.0.1:{port}"
    for _ in range(600):
        try:
            if httpx.get(url + "/healthz", timeout=1).status_code == 200:
                return proc, url, log
        except httpx.TransportError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("the server did not start")


def stop(proc: subprocess.Popen, log, timeout: float = 10.0) -> None:
    """Stop a server :func:`launch` started (SIGTERM, then wait up to ``timeout`` s) and close its log."""
    proc.terminate()
    proc.wait(timeout=timeout)
    log.close()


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


def run(workers: list[dict], job, pace: float | None = None) -> tuple[float, list[float]]:
    """Each worker's requests from ``job(worker)``, all workers at once; returns (wall time, latencies).

    Closed loop by default (a client sends its next request as soon as the last one is answered);
    with ``pace`` each client starts a request every ``pace`` seconds, from a random offset.
    """
    lat: list[float] = []
    start_at = time.perf_counter() + 0.5
    offsets = np.random.default_rng(7).uniform(0, pace or 0, size=len(workers))

    def one(iw):
        i, w = iw
        mine = []
        for k, req in enumerate(job(w)):
            if pace:
                time.sleep(max(0.0, start_at + offsets[i] + k * pace - time.perf_counter()))
            t = time.perf_counter()
            r = req()
            mine.append(time.perf_counter() - t)
            assert r.status_code == 200, r.text
        return mine

    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=len(workers)) as pool:
        for m in pool.map(one, enumerate(workers)):
            lat.extend(m)
    return time.perf_counter() - t0, lat


def cpu_seconds(pid: int) -> float | None:
    """CPU time (user + system) the process ``pid`` has used so far; None where /proc is not there."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def report(name: str, wall: float, lat: list[float], cpu: tuple[float | None, float] | None = None
           ) -> tuple[float, float]:
    """Print throughput and p50/p95/max latency (and CPU time per request when ``cpu``, the server's and
    the client's CPU seconds over the run, is given); returns (requests per second, p95 in seconds)."""
    rate = len(lat) / wall
    q = statistics.quantiles(lat, n=20)
    print(f"{name:14s} {len(lat):5d} requests  {rate:7.1f} req/s  p50 {statistics.median(lat) * 1e3:6.1f} ms  "
          f"p95 {q[18] * 1e3:6.1f} ms  max {max(lat) * 1e3:7.1f} ms")
    if cpu is not None:
        server, client = cpu
        print(f"{'':14s} CPU per request: server {'?' if server is None else f'{server / len(lat) * 1e3:.2f}'} ms, "
              f"client {client / len(lat) * 1e3:.2f} ms")
    return rate, q[18]


def _own_cpu() -> float:
    t = os.times()
    return t.user + t.system


def timed(proc: subprocess.Popen, workers: list[dict], job, pace: float | None = None):
    """:func:`run`, and the CPU seconds the server (None without /proc) and this client used over it:
    (wall, latencies, (server, client))."""
    before, mine = cpu_seconds(proc.pid), _own_cpu()
    wall, lat = run(workers, job, pace)
    after, mine = cpu_seconds(proc.pid), _own_cpu() - mine
    return wall, lat, (None if before is None or after is None else after - before, mine)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--scenes", type=int, default=6)
    ap.add_argument("--no-soak", action="store_true", help="skip the soak test")
    ap.add_argument("--pace", type=float, default=2.0,
                    help="seconds between one client's desks in the paced run (real participants take minutes)")
    args = quick_args(ap, "10 clients x 2 scenes; soak of 10 x 4").parse_args()
    if args.quick:
        args.clients, args.scenes = 10, 2
    targets = Targets()
    latency(args, targets)
    if not args.no_soak:
        problems = soak(10 if args.quick else 50, 4 if args.quick else 30)
        targets.check("soak: every acknowledged write stored exactly once, export matches", problems == 0,
                      f"{problems} problem(s)")
    return targets.exit_code()


def latency(args, targets: Targets) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        proc, url, log = start(Path(tmp) / "bench.sqlite")
        try:
            workers = prepare(url, Path(tmp) / "bench.sqlite", args.clients, 2 * args.scenes)
            print(f"{args.clients} concurrent clients, {args.scenes} scenes each, 7 objects per scene ({load()}; "
                  "the client runs on the same cores)")

            def submits(first: int):
                return lambda w: [
                    (lambda n=n, b=b: w["client"].post(f"/p/{w['token']}/scene/{n}", content=b,
                                                       headers={"X-CSRF-Token": w["csrf"],
                                                                "Content-Type": "application/json"}))
                    for n, b in enumerate(w["bodies"][first:first + args.scenes], start=first + 1)]

            wall, lat, cpu = timed(proc, workers, lambda w: [lambda: w["client"].get("/healthz")] * args.scenes)
            base, _ = report("GET /healthz", wall, lat, cpu)
            wall, lat, cpu = timed(proc, workers, submits(0))
            sub, p95 = report("scene submit", wall, lat, cpu)
            print(f"submit / healthz throughput: {sub / base:.2f}")
            targets.check("submit p95 < 200 ms (closed loop, every client at full speed)", p95 < 0.2,
                          f"{p95 * 1e3:.0f} ms")
            targets.check(">= 10 submits/s", sub >= 10, f"{sub:.1f}/s")
            wall, lat, cpu = timed(proc, workers, submits(args.scenes), pace=args.pace)
            _, p95 = report("paced submit", wall, lat, cpu)
            print(f"  (each client one desk every {args.pace:g} s: {args.clients / args.pace:.0f} submits/s offered)")
            targets.check("submit p95 < 200 ms (paced)", p95 < 0.2, f"{p95 * 1e3:.0f} ms")
            for w in workers:
                w["client"].close()
        finally:
            stop(proc, log)


# --- the soak ---------------------------------------------------------------------------------


class Server:
    """The soak's server process, which the main thread may kill and restart on the same port."""

    def __init__(self, db: Path):
        self.db = db
        self.port = free_port()
        self.up = threading.Event()
        self.start()

    def start(self):
        self.proc, self.url, self.log = start(self.db, self.port, soak=True)
        self.up.set()

    def kill_and_restart(self):
        self.up.clear()
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        self.log.close()
        self.start()

    def stop(self):
        stop(self.proc, self.log)


def soak(participants: int, scenes: int, deadline_s: float = 600.0) -> int:
    """Run the soak; returns the number of problems found."""
    print(f"soak: {participants} participants x {scenes} desks, whole flow, one kill -9 mid-way ({load()})")
    t_end = time.monotonic() + deadline_s
    with tempfile.TemporaryDirectory() as tmp:
        db_path = Path(tmp) / "soak.sqlite"
        srv = Server(db_path)
        acked_lock = threading.Lock()
        acked: dict = {"consent": set(), "ratings": {}, "scenes": {}, "survey": {}}
        count = [0]

        def call(c: httpx.Client, method: str, path: str, **kw) -> httpx.Response:
            """The request, retried until the server answers (it may be down); 5xx answers are retried too."""
            while True:
                if time.monotonic() > t_end:
                    raise TimeoutError("soak deadline passed")
                srv.up.wait(60)
                try:
                    r = c.request(method, path, **kw)
                    if r.status_code < 500:
                        return r
                except httpx.TransportError:
                    pass
                time.sleep(0.2)

        def ack(kind, key, value):
            with acked_lock:
                if kind == "consent":
                    acked[kind].add(key)
                else:
                    acked[kind][key] = value
                count[0] += 1

        with httpx.Client(base_url=srv.url, timeout=120) as adm:
            sid = call(adm, "POST", "/admin/studies", headers=ADMIN, data={
                "name": "soak", "scenes": str(scenes), "objects": "7", "survey_scenes": "1"}).headers["location"]
            sid = int(sid.rsplit("/", 1)[1])
            tokens = [p["token"] for p in call(adm, "POST", f"/admin/studies/{sid}/invite", headers=ADMIN,
                                               data={"count": str(participants)}).json()["participants"]]
        cat = load_catalogue()
        data_re = re.compile(r'<script type="application/json" id="scene-data">(.*?)</script>', re.S)

        def scenes_part(i: int, tok: str) -> httpx.Client:
            c = httpx.Client(base_url=srv.url, timeout=60)
            csrf = CSRF.search(call(c, "GET", f"/p/{tok}/consent").text).group(1)
            r = call(c, "POST", f"/p/{tok}/consent", data={"csrf_token": csrf, "agree": "yes"})
            assert r.status_code == 303, r.text
            ack("consent", tok, True)
            rng = np.random.default_rng(i)
            form = {"csrf_token": csrf}
            mine = {}
            for it in cat:
                mine[it.id] = (int(rng.integers(1, 8)), ("light", "heavy")[int(rng.integers(2))],
                               ("small", "large")[int(rng.integers(2))])
                form.update({f"utility-{it.id}": str(mine[it.id][0]), f"weight-{it.id}": mine[it.id][1],
                             f"size-{it.id}": mine[it.id][2]})
            r = call(c, "POST", f"/p/{tok}/ratings", data=form)
            assert r.status_code == 303, r.text
            ack("ratings", tok, mine)
            for n in range(1, scenes + 1):
                page = call(c, "GET", f"/p/{tok}/scene/{n}").text
                d = json.loads(data_re.search(page).group(1))
                objs = [DeskObject(id=o["id"], name=o["name"], color=o["color"], shape=o["shape"], size="small",
                                   weight="light", rigidity="hard", utility=4, w=o["w"], d=o["d"],
                                   extra={"container": o["container"], "writing": o["writing"],
                                          "upright": o["upright"]}) for o in d["objects"]]
                pos = sample_placement(objs, Desk(d["desk"]["width"], d["desk"]["depth"]),
                                       np.random.default_rng(1000 * i + n))
                r = call(c, "POST", f"/p/{tok}/scene/{n}", json={"positions": pos}, headers={"X-CSRF-Token": csrf})
                assert r.status_code == 200, r.text
                ack("scenes", (tok, n), pos)
            c.headers["X-Soak-CSRF"] = csrf
            return c

        def killer():
            target = participants * (2 + scenes) // 2  # about half of the acknowledged writes
            while count[0] < target and time.monotonic() < t_end:
                time.sleep(0.05)
            srv.kill_and_restart()
            print(f"  killed (SIGKILL) and restarted after {count[0]} acknowledged writes")

        kt = threading.Thread(target=killer)
        kt.start()
        t0 = time.perf_counter()
        with ThreadPoolExecutor(max_workers=participants) as pool:
            clients = list(pool.map(lambda it: scenes_part(*it), enumerate(tokens)))
        kt.join()
        with httpx.Client(base_url=srv.url, timeout=600) as adm:
            prepared = call(adm, "POST", f"/admin/studies/{sid}/survey", headers=ADMIN).json()["prepared"]
        assert len(prepared) == participants, prepared

        def survey_part(i: int, tok: str, c: httpx.Client):
            csrf = c.headers.pop("X-Soak-CSRF")
            for pos in range(1, 4):
                rating = 1 + (i + pos) % 5
                r = call(c, "POST", f"/p/{tok}/survey/{pos}", data={"csrf_token": csrf, "rating": str(rating)})
                assert r.status_code == 303, r.text
                ack("survey", (tok, pos), rating)
            c.close()

        with ThreadPoolExecutor(max_workers=participants) as pool:
            list(pool.map(lambda it: survey_part(it[0], *it[1]), enumerate(zip(tokens, clients))))
        wall = time.perf_counter() - t0
        srv.stop()
        problems = check_soak(db_path, sid, acked, Path(tmp) / "export")
        print(f"  {count[0]} acknowledged writes in {wall:.1f} s; "
              f"{'every one stored exactly once, export matches, integrity ok' if not problems else 'FAILED'}")
        for p in problems[:20]:
            print("  problem:", p)
        return len(problems)


def check_soak(db_path: Path, sid: int, acked: dict, outdir: Path) -> list[str]:
    from deskorg.web.export import export_study

    problems = []
    with sqlite3.connect(db_path) as conn:
        if conn.execute("PRAGMA integrity_check").fetchone()[0] != "ok":
            problems.append("PRAGMA integrity_check is not ok")
        rows = conn.execute("SELECT p.token, pl.n, pl.positions_json FROM placements pl "
                            "JOIN participants p ON p.id = pl.participant_id").fetchall()
        keys = [(t, n) for t, n, _ in rows]
        if len(keys) != len(set(keys)):
            problems.append("a scene is stored more than once")
        stored = {(t, n): json.loads(js) for t, n, js in rows}
        for key, pos in acked["scenes"].items():
            if stored.get(key) != pos:
                problems.append(f"acknowledged scene {key[1]} of a participant is not stored as sent")
        if set(stored) != set(acked["scenes"]):
            problems.append(f"{len(set(stored) - set(acked['scenes']))} stored scenes were never acknowledged")
        consented = {r[0] for r in conn.execute("SELECT token FROM participants WHERE consented_at IS NOT NULL")}
        if consented != acked["consent"]:
            problems.append("consents stored differ from those acknowledged")
        ratings = {}
        for tok, item, u, w, sz in conn.execute("SELECT p.token, r.item, r.utility, r.weight, r.size FROM "
                                                "object_ratings r JOIN participants p ON p.id = r.participant_id"):
            ratings.setdefault(tok, {})[item] = (u, w, sz)
        if ratings != acked["ratings"]:
            problems.append("object ratings stored differ from those acknowledged")
        survey = {(t, pos): r for t, pos, r in conn.execute(
            "SELECT p.token, si.position, si.rating FROM survey_items si JOIN participants p ON p.id = si.participant_id")}
        if survey != acked["survey"]:
            problems.append("survey ratings stored differ from those acknowledged")
        labels = dict(conn.execute("SELECT token, label FROM participants"))
    db = Database(db_path)
    summary = export_study(db, db.study(sid), outdir)
    lines = (outdir / "scenes.jsonl").read_text().splitlines()
    if summary["scenes"] != len(acked["scenes"]) or len(lines) != len(acked["scenes"]):
        problems.append(f"the export holds {len(lines)} scenes, {len(acked['scenes'])} were acknowledged")
    with open(outdir / "ratings.csv", newline="") as fh:
        exported = {(r["participant"], int(r["position"])): int(r["rating"]) for r in csv.DictReader(fh)}
    if exported != {(labels[t], pos): r for (t, pos), r in acked["survey"].items()}:
        problems.append("the export's ratings.csv differs from the acknowledged survey ratings")
    return problems


if __name__ == "__main__":
    sys.exit(main())
