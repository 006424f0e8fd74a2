"""Benchmark the study app's resistance: half-open connections, a long researcher write, fuzzed requests.

Run: `python benchmarks/run.py web` (or this file; `--quick` for a short run; `--with-study` also runs
bench_study's 50-client latency and SIGKILL soak). Prints the load average before each part: the
figures depend on it (this is a 2-core machine shared with other work).

* **half-open**: `deskorg study serve` under `ulimit -n 1024`; one client (127.0.0.2) opens 1,100
  connections and sends each an unfinished request head; `GET /healthz` from another address
  (127.0.0.1) is timed meanwhile. Baseline in the same run: `/healthz` before the attack, and the
  same attack against uvicorn's defaults (what `study serve` ran before). Target: `/healthz` within
  1 s during the attack; every half-open connection closed by the server within the header timeout
  (+2 s).  Then the spread attack: the same 1,100 from 20 addresses (127.0.0.2-21, 55 each: under the
  per-client cap of 64, over the 512 in all). Target: `/healthz` from 127.0.0.1 answers within 2 s in
  10 of 10 probes, and the refused connections are answered 503 with Retry-After, none reset.
* **long write**: 15 participants of one study save desks at full speed while the researcher
  invites 300 people to another study of 1,000 scenes of 50 objects (300,000 scene rows). Target:
  no save waits more than 1 s, `/healthz` within 1 s; baseline: the same saves with no invite.
* **fuzz**: requests to every route (participant, researcher, static, health) with random path
  parameters, headers, forms, JSON and bytes, in-process. Target: 0 answers 500 over 10,000 requests.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import resource
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_study  # noqa: E402  (its server start, participant preparation and soak)
from targets import Targets, quick_args  # noqa: E402

TOKEN = bench_study.TOKEN
ADMIN = bench_study.ADMIN
ATTACKER = "127.0.0.2"
TARGETS = Targets()
#: why probes failed (printed with the part that made them)
FAILED_PROBES: list[str] = []
T0 = 0.0  # when the attack's probes began


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def target(ok: bool, text: str) -> None:
    TARGETS.check(text, ok)


def _limit_fds():
    resource.setrlimit(resource.RLIMIT_NOFILE, (1024, 1024))


def serve(db: Path, *, defaults: bool = False) -> tuple[subprocess.Popen, str, object]:
    """`deskorg study serve` (or, with ``defaults``, the app under uvicorn's default settings) with 1024 fds."""
    port = bench_study.free_port()
    log = open(db.with_suffix(".log"), "ab")
    if defaults:
        code = ("import sys, uvicorn; from deskorg.web import create_app; "
                "uvicorn.run(create_app(sys.argv[1], sys.argv[3]), host='127.0.0.1', port=int(sys.argv[2]), "
                "log_level='warning')")
        cmd = [sys.executable, "-c", code, str(db), str(port), TOKEN]
    else:
        cmd = [sys.executable, "-m", "deskorg", "study", "serve", "--db", str(db), "--port", str(port)]
    return bench_study.launch(cmd, port, log, preexec_fn=_limit_fds)


def healthz(url: str, timeout: float = 5.0) -> float | None:
    """Seconds `/healthz` took to answer 200, None when it did not."""
    t = time.perf_counter()
    try:
        r = httpx.get(url + "/healthz", timeout=timeout)
    except httpx.HTTPError as e:
        FAILED_PROBES.append(f"{type(e).__name__} after {time.perf_counter() - t:.2f} s (probe at {t - T0:.1f} s)")
        return None
    if r.status_code != 200:
        FAILED_PROBES.append(f"{r.status_code} {r.text[:80]} after {time.perf_counter() - t:.2f} s")
    return time.perf_counter() - t if r.status_code == 200 else None


def half_open(n: int, url: str, seconds: float, addresses: int = 1,
              probes_wanted: int | None = None) -> tuple[list[float | None], int, int, dict[str, int]]:
    """Open ``n`` half-sent requests, spread over ``addresses`` client addresses from 127.0.0.2 on (one:
    all from 127.0.0.2), probe /healthz from 127.0.0.1 for ``seconds`` (or ``probes_wanted`` times, 2 s
    each at most); returns (probe times, connections the server closed, connections that could not even be
    opened, what the closed ones got: ``503``, ``408``, ``reset``...)."""
    port = int(url.rsplit(":", 1)[1])
    socks, failed = [], 0
    for i in range(n):
        s = socket.socket()
        s.setblocking(False)
        try:
            s.bind((ATTACKER if addresses == 1 else f"127.0.0.{2 + i * addresses // n}", 0))
            s.connect_ex(("127.0.0.1", port))
            socks.append(s)
        except OSError:
            failed += 1
            s.close()
    time.sleep(0.5)
    for s in socks:
        try:
            s.send(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: ")
        except OSError:
            pass
    probes = []
    global T0
    T0 = time.perf_counter()
    end = time.perf_counter() + seconds
    while (len(probes) < probes_wanted) if probes_wanted else (time.perf_counter() < end):
        probes.append(healthz(url, timeout=2.0 if probes_wanted else 3.0))
        time.sleep(0.5)
    closed, got = 0, {}
    for s in socks:
        try:
            data = s.recv(4096)
            what = data.split(b" ", 2)[1].decode() if data.startswith(b"HTTP/1.1 ") else "closed, nothing sent"
            closed += 1
        except BlockingIOError:
            continue  # still open, nothing sent
        except ConnectionResetError:
            what = "reset"
            closed += 1
        except OSError:
            what = "error"
            closed += 1
        finally:
            s.close()
        got[what] = got.get(what, 0) + 1
    return probes, closed, failed, got


def bench_half_open(quick: bool) -> None:
    n = 1100
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))  # this client needs > 1,100 of its own
    for addresses in (1, 20):
        print(f"== half-open connections from {addresses} address{'es' if addresses > 1 else ''} ({load()})")
        with tempfile.TemporaryDirectory() as tmp:
            for defaults in (True, False):
                name = "uvicorn defaults (before)" if defaults else "deskorg study serve"
                proc, url, log = serve(Path(tmp) / f"{'d' if defaults else 's'}.sqlite", defaults=defaults)
                try:
                    quiet = [healthz(url) for _ in range(5)]
                    if addresses == 1:
                        probes, closed, failed, got = half_open(n, url, 5.0 if quick else 13.0)
                    else:  # 55 each: under the per-client cap of 64, over the 512 in all
                        probes, closed, failed, got = half_open(n, url, 0, addresses, probes_wanted=10)
                    answered = [p for p in probes if p is not None]
                    worst = max(answered) if len(answered) == len(probes) else None
                    print(f"{name:26s} healthz quiet p50 {statistics.median(quiet) * 1e3:6.1f} ms; during {n} "
                          f"half-open: {len(answered)}/{len(probes)} answered, max "
                          f"{'timeout' if worst is None else f'{worst * 1e3:.0f} ms'}; server closed {closed} of "
                          f"{n - failed} half-open connections ({', '.join(f'{k}: {v}' for k, v in sorted(got.items()))})")
                    if FAILED_PROBES:
                        print(f"{'':26s} failed probes: {'; '.join(FAILED_PROBES[:5])}")
                        FAILED_PROBES.clear()
                    if defaults:
                        continue
                    if addresses == 1:
                        target(worst is not None and worst <= 1.0,
                               "/healthz within 1 s during 1,100 half-open connections")
                        if not quick:
                            target(closed == n - failed, "every half-open connection closed within the header "
                                                         "timeout (10 s) + 3 s")
                    else:
                        target(len(answered) == 10 and worst is not None and worst <= 2.0,
                               "/healthz answers another client within 2 s in 10 of 10 probes during 1,100 "
                               "half-open connections from 20 addresses")
                        target(got.get("reset", 0) == 0 and got.get("503", 0) >= n - failed - 512,
                               "the spread attack's refused connections get 503 with Retry-After, not resets")
                finally:
                    proc.kill()
                    proc.wait()
                    log.close()
    resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))


def bench_long_write(quick: bool) -> None:
    people, scenes = (100, 1000) if quick else (300, 1000)
    print(f"== long researcher write: invite {people} to a {scenes}-scene, 50-object study ({load()})")
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "w.sqlite"
        proc, url, log = bench_study.start(db)
        try:
            workers = bench_study.prepare(url, db, 15, 500)  # each save a new desk: a real write
            with httpx.Client(base_url=url, timeout=120) as adm:
                r = adm.post("/admin/studies", headers=ADMIN, data={"name": "big", "scenes": str(scenes),
                                                                     "objects": "50", "survey_scenes": "0"})
                big = r.headers["location"].rsplit("/", 1)[1]

            def saves(stop: threading.Event, out: list[float], codes: list[int]):
                def one(w):
                    while not stop.is_set() and w["next"] <= len(w["bodies"]):
                        n = w["next"]
                        t = time.perf_counter()
                        r = w["client"].post(f"/p/{w['token']}/scene/{n}", content=w["bodies"][n - 1],
                                             headers={"X-CSRF-Token": w["csrf"], "Content-Type": "application/json"})
                        out.append(time.perf_counter() - t)
                        codes.append(r.status_code)
                        w["next"] += 1
                with ThreadPoolExecutor(len(workers)) as pool:
                    list(pool.map(one, workers))
                if any(w["next"] > len(w["bodies"]) for w in workers):
                    print("   (a participant ran out of desks before the end)")

            for w in workers:
                w["next"] = 1
            for inviting in (False, True):
                stop, lat, codes, probes = threading.Event(), [], [], []
                th = threading.Thread(target=saves, args=(stop, lat, codes))
                th.start()
                t0 = time.perf_counter()
                if inviting:
                    def do_invite():
                        with httpx.Client(base_url=url, timeout=600) as adm:
                            r = adm.post(f"/admin/studies/{big}/invite", headers=ADMIN, data={"count": str(people)})
                            assert r.status_code == 200, r.text[:300]
                    inv = threading.Thread(target=do_invite)
                    inv.start()
                    while inv.is_alive():
                        probes.append(healthz(url, timeout=5.0))
                        time.sleep(0.3)
                else:
                    while time.perf_counter() - t0 < 5:
                        probes.append(healthz(url, timeout=5.0))
                        time.sleep(0.3)
                wall = time.perf_counter() - t0
                stop.set()
                th.join()
                q = statistics.quantiles(lat, n=20)
                bad = sum(c != 200 for c in codes)
                if bad:
                    print("   answers:", {k: codes.count(k) for k in set(codes)})
                answered = [p for p in probes if p is not None]
                print(f"{'during the invite' if inviting else 'no invite (baseline)':22s} {wall:5.1f} s: {len(lat)} saves, "
                      f"p50 {statistics.median(lat) * 1e3:.0f} ms, p95 {q[18] * 1e3:.0f} ms, max {max(lat) * 1e3:.0f} ms, "
                      f"{bad} not 200; healthz {len(answered)}/{len(probes)} answered, max "
                      f"{max(answered) * 1e3 if answered else float('nan'):.0f} ms")
                if inviting:
                    target(max(lat) <= 1.0 and bad == 0, "no participant save waits more than 1 s during the invite")
                    target(len(answered) == len(probes) and max(answered) <= 1.0, "/healthz within 1 s during the invite")
            for w in workers:
                w["client"].close()
        finally:
            bench_study.stop(proc, log, timeout=30)


# --- fuzz -----------------------------------------------------------------------------------

NASTY = ["", "0", "-1", "1", "2", "99", "9" * 30, "9" * 5000, "1e999", "NaN", "²", "%00", "..", "a/b", "' OR 1=1",
         "<script>", "\u202e", "x" * 300]


def fuzz(n: int, seed: int = 0) -> tuple[int, dict[int, int], list[str]]:
    """``n`` random requests answered in-process (those the client refuses to send, e.g. a header that is not
    Latin-1, are drawn again); returns (count, status histogram, the first few 500s)."""
    warnings.simplefilter("ignore")
    from fastapi.testclient import TestClient

    from deskorg.core.catalogue import load_catalogue
    from deskorg.models.registry import make_model
    from deskorg.web import create_app

    rng = random.Random(seed)
    with tempfile.TemporaryDirectory() as tmp:
        # the wrong-token limit off (its 429s would hide the researcher routes; it has its own tests)
        app = create_app(Path(tmp) / "f.sqlite", TOKEN, organizer=lambda s: make_model("random", random_state=s.seed),
                         admin_attempts=(10**9, 60.0))
        c = TestClient(app, raise_server_exceptions=False)
        c.post("/admin/studies", headers=ADMIN, data={"name": "fuzz", "scenes": "2", "objects": "3",
                                                       "survey_scenes": "1"})
        toks = [p["token"] for p in c.post("/admin/studies/1/invite", headers=ADMIN,
                                           data={"count": "10"}).json()["participants"]]
        csrf = bench_study.CSRF.search(c.get(f"/p/{toks[0]}/").text).group(1)
        cat = load_catalogue()
        routes = [("GET", "/"), ("GET", "/healthz"), ("GET", "/static/{f}"), ("GET", "/p/{tok}/"),
                  ("GET", "/p/{tok}/consent"), ("POST", "/p/{tok}/consent"), ("GET", "/p/{tok}/ratings"),
                  ("POST", "/p/{tok}/ratings"), ("GET", "/p/{tok}/scene/{n}"), ("POST", "/p/{tok}/scene/{n}"),
                  ("GET", "/p/{tok}/survey/{n}"), ("GET", "/p/{tok}/survey/{n}/picture.png"),
                  ("POST", "/p/{tok}/survey/{n}"), ("GET", "/p/{tok}/done"), ("GET", "/admin/"),
                  ("GET", "/admin/login"), ("POST", "/admin/login"), ("POST", "/admin/logout"),
                  ("POST", "/admin/studies"), ("GET", "/admin/studies/{sid}"),
                  ("GET", "/admin/studies/{sid}/progress.json"), ("POST", "/admin/studies/{sid}/invite"),
                  ("POST", "/admin/studies/{sid}/participants/{n}/reopen"),
                  ("POST", "/admin/studies/{sid}/participants/{n}/expire"), ("POST", "/admin/studies/{sid}/survey"),
                  ("GET", "/admin/studies/{sid}/export.zip")]
        fields = ["csrf_token", "agree", "rating", "token", "name", "scenes", "objects", "survey_scenes", "seed",
                  "count", "labels"] + [f"{a}-{it.id}" for it in cat[:4] for a in ("utility", "weight", "size")]
        hist: dict[int, int] = {}
        fails: list[str] = []

        def pick(kind):
            r = rng.random()
            if kind == "tok":
                return rng.choice(toks) if r < 0.7 else rng.choice(NASTY[1:8] + ["A" * 32])
            if kind in ("n", "sid"):
                return str(rng.choice([1, 1, 2, 3])) if r < 0.7 else rng.choice(NASTY[1:10])
            return rng.choice(["style.css", "desk.js", "nope.js", "..%2f..%2fetc%2fpasswd"])

        def value():
            r = rng.random()
            if r < 0.3:
                return rng.choice(["yes", "1", "3", "5", "light", "heavy", "small", "large", csrf])
            if r < 0.6:
                return rng.choice(NASTY)
            return "".join(chr(rng.randrange(1, 0x3000)) for _ in range(rng.randrange(0, 12)))

        def body_json():
            ids = ["o1", "o2", "o3", "zz"]
            pos = {rng.choice(ids): {k: rng.choice([0.1, -0.2, 1e308, 10**20, "x", None, True, [], {}])
                                     for k in rng.sample(["x", "y", "in", "rot", "q"], rng.randrange(0, 5))}
                   for _ in range(rng.randrange(0, 5))}
            doc = rng.choice([{"positions": pos}, pos, [], "x", 1, None])
            text = json.dumps(doc)
            if rng.random() < 0.1:
                text = text.replace("0.1", "9" * rng.choice([400, 4400]))
            if rng.random() < 0.05:
                text = "[" * 5000
            return text

        while sum(hist.values()) < n:
            method, path = rng.choice(routes)
            url = path.replace("{tok}", pick("tok")).replace("{n}", pick("n"), 1).replace("{n}", pick("n")) \
                .replace("{sid}", pick("sid")).replace("{f}", pick("f"))
            headers = {}
            r = rng.random()
            if url.startswith("/admin") and r < 0.6:
                headers["Authorization"] = f"Bearer {TOKEN}" if rng.random() < 0.8 else "Bearer " + value()[:40]
            if rng.random() < 0.5:
                headers["X-CSRF-Token"] = csrf if rng.random() < 0.8 else value()[:40]
            kw: dict = {}
            if method == "POST":
                kind = rng.random()
                if kind < 0.5:
                    kw["data"] = {rng.choice(fields): value() for _ in range(rng.randrange(0, 6))}
                    if rng.random() < 0.5:
                        kw["data"]["csrf_token"] = csrf
                    if url == "/admin/studies" and rng.random() < 0.5:
                        cat_doc = {"objects": [{"id": value()[:8] or "a", "w": rng.choice([0.1, -1, 1e400, "x"]),
                                                "d": 0.1, "color": "red", "shape": "box"}]}
                        text = json.dumps(cat_doc).replace("Infinity", "9" * rng.choice([401, 5000]))
                        kw["files"] = {"catalogue": ("c.json", text.encode(), "application/json")}
                elif kind < 0.85:
                    kw["content"] = body_json().encode()
                    headers["Content-Type"] = "application/json"
                else:
                    kw["content"] = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 200)))
                    headers["Content-Type"] = rng.choice(["application/x-www-form-urlencoded", "multipart/form-data",
                                                          "application/json", "text/plain"])
            try:
                resp = c.request(method, url, headers=headers, follow_redirects=False, **kw)
                code = resp.status_code
            except Exception as e:  # the client refusing to send (e.g. a bad header) is not the server's answer
                if isinstance(e, (UnicodeEncodeError, httpx.InvalidURL, httpx.LocalProtocolError)):
                    continue
                raise
            hist[code] = hist.get(code, 0) + 1
            if code >= 500 and code != 503 and len(fails) < 5:
                fails.append(f"{method} {url[:80]} {headers} {str(kw)[:200]} -> {code}")
        return sum(hist.values()), hist, fails


def bench_fuzz(quick: bool) -> None:
    n = 1000 if quick else 10_000
    print(f"== fuzz: {n} requests across every route ({load()})")
    t = time.perf_counter()
    sent, hist, fails = fuzz(n)
    print(f"{sent} requests in {time.perf_counter() - t:.0f} s; answers: "
          f"{', '.join(f'{k}: {v}' for k, v in sorted(hist.items()))}")
    for f in fails:
        print("  500:", f)
    errors = sum(v for k, v in hist.items() if k >= 500 and k != 503)
    target(errors == 0 and sent >= n, f"0 answers 500 over {sent} fuzzed requests")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    quick_args(ap, "100 invited instead of 300, 1,000 fuzzed requests instead of 10,000")
    ap.add_argument("--only", choices=["half-open", "long-write", "fuzz"], action="append")
    ap.add_argument("--with-study", action="store_true",
                    help="also bench_study's 50-client latency and SIGKILL soak (python benchmarks/run.py study)")
    args = ap.parse_args()
    parts = {"half-open": bench_half_open, "long-write": bench_long_write, "fuzz": bench_fuzz}
    for name in args.only or parts:
        parts[name](args.quick)
    if args.with_study:
        print(f"== bench_study ({load()})")
        ns = argparse.Namespace(clients=10 if args.quick else 50, scenes=2 if args.quick else 6, pace=2.0)
        bench_study.latency(ns, TARGETS)
        TARGETS.check("soak: every acknowledged write stored once",
                      bench_study.soak(10 if args.quick else 50, 4 if args.quick else 30) == 0)
    return TARGETS.exit_code()


if __name__ == "__main__":
    sys.exit(main())
