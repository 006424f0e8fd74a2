"""Issue 30's timing targets as the CLI runs (bench_tidybot.py's timing section; not a benchmark of its own).

Every figure is whole ``deskorg`` processes, started as a user starts them (the console script beside this
Python, the user's environment: no thread variables added), each measured by ``os.wait4`` through a small
launcher (a child forked from this large process would report its RSS): its wall time, its CPU time (user +
system: the work, which the machine's load changes much less) and its peak RSS.

- **cold start**: ``deskorg tidy`` on one scenario whose embeddings are cached (the median of the repeats);
  beside it, the same with an empty cache (it also encodes the rule learner's vocabulary, once per cache).
- **per scenario, uncached / cached**: the same command on a file of N scenarios and on its first scenario
  alone, both from an empty cache and both again with the cache they left; per scenario is the difference
  over N - 1, so the start-up (interpreter, imports, the vocabulary) is not counted in it.
- **peak RSS**: the largest of every process above.
- baselines measured in the same run: the floor of any numpy program (``python -c "import numpy"``), and the
  uncached scenario's arithmetic floor (its encoder tokens times the model's multiply-adds per token, at the
  single-thread float32 matrix-product rate measured here).
- instruction counts (independent of the load) where ``perf stat -e instructions`` works, or with
  ``--instructions`` under callgrind (about 30 s of CPU).
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Run:
    wall: float
    cpu: float
    rss_mb: float


def deskorg_command() -> list[str]:
    """``deskorg`` as a user runs it: the console script installed beside this Python, else its equivalent."""
    script = Path(sys.executable).parent / "deskorg"
    if script.is_file():
        return [sys.executable, str(script)]
    return [sys.executable, "-c", "import sys\nfrom deskorg.cli import main\nsys.argv[0] = 'deskorg'\nsys.exit(main())"]


def _env(user_env: dict, cache: Path | None) -> dict:
    env = dict(user_env)
    if cache is not None:
        env["DESKORG_CACHE_DIR"] = str(cache)
    return env


#: runs argv[1:] and prints its wall time, CPU time and peak RSS: a small process in between, because a child
#: forked from this (large) benchmark process starts with its RSS, which its ru_maxrss then reports
_LAUNCH = """import os, sys, time
t0 = time.perf_counter()
pid = os.posix_spawn(sys.argv[1], sys.argv[1:], os.environ,
                     file_actions=[(os.POSIX_SPAWN_OPEN, 1, os.devnull, os.O_WRONLY, 0)])
_, status, ru = os.wait4(pid, 0)
print(time.perf_counter() - t0, ru.ru_utime + ru.ru_stime, ru.ru_maxrss, os.waitstatus_to_exitcode(status))
"""


def run(cmd: list[str], env: dict) -> Run:
    """One process: wall, CPU (user + system) and peak RSS from ``os.wait4``; a failure raises with its stderr."""
    r = subprocess.run([sys.executable, "-c", _LAUNCH, *cmd], env=env, capture_output=True, text=True)
    try:
        wall, cpu, rss, rc = r.stdout.split()
    except ValueError:
        raise RuntimeError(f"{' '.join(cmd)}: the launcher failed: {r.stderr[-2000:]}") from None
    if int(rc) != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {rc}: {r.stderr[-2000:]}")
    return Run(float(wall), float(cpu), int(rss) / 1024)


def write_files(scenarios_yml: Path, folder: Path, n: int) -> tuple[Path, Path, int]:
    """``one.yml`` (the first scenario) and ``many.yml`` (the first ``n``), the objects to place given by name
    only (``unseen_objects``: the timing never reads an answer)."""
    import yaml

    data = yaml.safe_load(scenarios_yml.read_text(encoding="utf-8"))[:n]
    for s in data:
        pairs = s.pop("unseen_placements", None)
        if pairs is not None:
            s["unseen_objects"] = [o for o, _ in pairs]
        s.pop("annotator_notes", None)
    one, many = folder / "one.yml", folder / "many.yml"
    one.write_text(yaml.safe_dump(data[:1], sort_keys=False), encoding="utf-8")
    many.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return one, many, len(data)


def write_place_files(folder: Path) -> tuple[Path, Path]:
    """A person's two desks with named places (pen cup, drawer) and a new desk, for ``deskorg place``."""
    import json

    places = [{"name": "pen cup", "kind": "container", "footprint": {"x": 0.6, "y": 0.25, "w": 0.1, "d": 0.1}},
              {"name": "drawer", "kind": "off-desk"}]
    desk = {"width": 1.6, "depth": 0.8}
    cup = {"id": "cup", "name": "pen cup", "x": 0.6, "y": 0.25, "w": 0.09, "d": 0.09}

    def scene(name, inside, drawer):
        objs = [cup] + [{"id": f"o{i}", "name": n, "x": 0.6, "y": 0.25, "w": 0.01, "d": 0.14}
                        for i, n in enumerate(inside)]
        objs += [{"id": f"d{i}", "name": n, "place": "drawer"} for i, n in enumerate(drawer)]
        return {"scene": name, "person": "ana", "desk": desk, "places": places, "objects": objs}

    train, new = folder / "desks.jsonl", folder / "new.jsonl"
    train.write_text("\n".join(json.dumps(s) for s in (scene("mon", ["ballpoint pen", "pencil"], ["granola bar"]),
                                                       scene("tue", ["highlighter"], ["chocolate bar", "tea bags"])))
                     + "\n", encoding="utf-8")
    new.write_text(json.dumps({"scene": "thu", "person": "ana", "desk": desk, "places": places, "objects": [
        {"id": "cup", "name": "pen cup", "w": 0.09, "d": 0.09}, {"id": "n1", "name": "fountain pen", "w": 0.012,
                                                                  "d": 0.14}, {"id": "n2", "name": "crackers", "w": 0.1, "d": 0.15}]}) + "\n",
                   encoding="utf-8")
    return train, new


def _perf_works() -> bool:
    if shutil.which("perf") is None:
        return False
    r = subprocess.run(["perf", "stat", "-x,", "-e", "instructions:u", "true"], capture_output=True, text=True)
    return r.returncode == 0 and "<not" not in r.stderr


def instructions(cmd: list[str], env: dict, tool: str) -> int | None:
    """Instructions the process ran (``perf``: user space; ``callgrind``: all it executed), or None."""
    if tool == "perf":
        r = subprocess.run(["perf", "stat", "-x,", "-e", "instructions:u", "--", *cmd], env=env,
                           capture_output=True, text=True)
        for line in r.stderr.splitlines():
            parts = line.split(",")
            if len(parts) > 2 and parts[2].startswith("instructions") and parts[0].isdigit():
                return int(parts[0])
        return None
    r = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *cmd], env=env,
                       capture_output=True, text=True)
    for line in r.stderr.splitlines():
        if "Collected :" in line:
            return int(line.split(":")[-1].strip())
    return None


def sgemm_rate() -> float:
    """Float32 multiply-adds per second of one thread on a (512 x 384) @ (384 x 1536) product (the encoder's
    feed-forward shape), the best of several."""
    import numpy as np
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    a, b = rng.random((512, 384), dtype=np.float32), rng.random((384, 1536), dtype=np.float32)
    best = float("inf")
    with threadpool_limits(limits=1, user_api="blas"):
        for _ in range(3):
            a @ b
        for _ in range(5):
            t0 = time.process_time()
            for _ in range(10):
                a @ b
            best = min(best, (time.process_time() - t0) / 10)
    return 512 * 384 * 1536 / best


def macs_per_token(layers: int = 6, dim: int = 384, ff: int = 1536) -> int:
    """Multiply-adds per token of the encoder's dense layers (QKV, attention output, feed-forward)."""
    return layers * (dim * 3 * dim + dim * dim + 2 * dim * ff)


def cli_timings(scenarios_yml: Path, folder: Path, targets, *, user_env: dict, quick: bool, instr: bool,
                target_cold: float, target_uncached: float, target_cached: float, target_rss: float, load) -> None:
    """Measure and check the four timing targets as the CLI runs (see the module); prints every figure.

    ``user_env``: the environment the processes run in (the user's, without the thread variables the benchmark
    sets for itself: the CLI limits its threads on its own).
    """
    user_env = dict(user_env)
    pyc_note = ""
    if user_env.pop("PYTHONDONTWRITEBYTECODE", None):
        # an installed deskorg has its bytecode compiled; here it would be compiled again by every process
        user_env["PYTHONPYCACHEPREFIX"] = str(folder / "pyc")
        pyc_note = ("; PYTHONDONTWRITEBYTECODE is set here, so the processes keep their bytecode under a temporary "
                    "PYTHONPYCACHEPREFIX instead, as an installed deskorg has it")
    env_of = lambda cache: _env(user_env, cache)
    n = 12 if quick else 96
    reps = 3 if quick else 5
    one, many, n = write_files(scenarios_yml, folder, n)
    train, new = write_place_files(folder)
    cli = deskorg_command()
    tidy = lambda f: [*cli, "tidy", str(f), "-o", str(folder / "out.json")]
    place = [*cli, "place", str(train), str(new), "-o", str(folder / "out.jsonl")]
    print(f"\nTiming as the CLI runs ({' '.join(cli)}; {load()}): each figure the median of {reps} processes "
          f"unless said, wall and CPU (user + system){pyc_note}")
    rss = []

    # a first process, not counted: compiles the bytecode (where it is not kept) and reads the weights from disk
    rss.append(run(tidy(one), env_of(folder / "c-warm")).rss_mb)
    # uncached: from empty caches (one process each: the many-scenario one encodes every name of the file)
    t_one = run(tidy(one), env_of(folder / "c-one"))
    t_many = run(tidy(many), env_of(folder / "c-many"))
    rss += [t_one.rss_mb, t_many.rss_mb]
    unc_wall, unc_cpu = (t_many.wall - t_one.wall) / (n - 1), (t_many.cpu - t_one.cpu) / (n - 1)
    # cached: the same files, with the caches they left; and the floor of any numpy program
    floor, cold, many_c, plc = [], [], [], []
    run(place, env_of(folder / "c-many"))  # place's own names into the cache
    for _ in range(reps):
        floor.append(run([sys.executable, "-c", "import numpy"], env_of(None)))
        cold.append(run(tidy(one), env_of(folder / "c-many")))
        many_c.append(run(tidy(many), env_of(folder / "c-many")))
        plc.append(run(place, env_of(folder / "c-many")))
    rss += [r.rss_mb for r in cold + many_c + plc]
    med = lambda runs, k: statistics.median(getattr(r, k) for r in runs)
    cached_wall = statistics.median((m.wall - c.wall) / (n - 1) for m, c in zip(many_c, cold))
    cached_cpu = statistics.median((m.cpu - c.cpu) / (n - 1) for m, c in zip(many_c, cold))
    cold_wall, cold_cpu = med(cold, "wall"), med(cold, "cpu")
    floor_wall, floor_cpu = med(floor, "wall"), med(floor, "cpu")

    print(f"  baseline, any numpy program (python -c 'import numpy'): {floor_wall * 1000:.0f} ms wall, "
          f"{floor_cpu * 1000:.0f} ms CPU")
    print(f"  cold start, deskorg tidy on one scenario, cached: {cold_wall * 1000:.0f} ms wall, {cold_cpu * 1000:.0f} "
          f"ms CPU ({cold_cpu / floor_cpu:.1f}x the numpy floor's CPU); with an empty cache (one process, it also "
          f"encodes the vocabulary): {t_one.wall:.2f} s wall, {t_one.cpu:.2f} s CPU")
    print(f"  cold start, deskorg place (2 desks -> 1), cached: {med(plc, 'wall') * 1000:.0f} ms wall, "
          f"{med(plc, 'cpu') * 1000:.0f} ms CPU")
    print(f"  per scenario uncached ({n} scenarios from an empty cache, one process, less the first alone): "
          f"{unc_wall * 1000:.0f} ms wall, {unc_cpu * 1000:.0f} ms CPU")
    print(f"  per scenario cached (the same {n}, less the first alone, per repeat): {cached_wall * 1000:.1f} ms "
          f"wall, {cached_cpu * 1000:.1f} ms CPU")
    _floor_of_encoding(scenarios_yml, n, unc_cpu, user_env.get("DESKORG_ENCODER"))
    print(f"  peak RSS of these processes: {max(rss):.0f} MB (tidy from an empty cache {t_one.rss_mb:.0f} MB for one "
          f"scenario, {t_many.rss_mb:.0f} MB for {n}; cached {max(r.rss_mb for r in cold + many_c):.0f} MB; place "
          f"cached {max(r.rss_mb for r in plc):.0f} MB); {load()}")

    tool = "perf" if _perf_works() else ("callgrind" if instr and shutil.which("valgrind") else None)
    if tool is not None:
        env = env_of(folder / "c-many")
        small = folder / "few.yml"
        import yaml

        k = min(n, 12)
        small.write_text(yaml.safe_dump(yaml.safe_load(many.read_text(encoding="utf-8"))[:k], sort_keys=False),
                         encoding="utf-8")
        i_one, i_few = instructions(tidy(one), env, tool), instructions(tidy(small), env, tool)
        if i_one and i_few:
            print(f"  instructions ({tool}), cached: cold start {i_one / 1e6:.0f} M, per scenario "
                  f"{(i_few - i_one) / (k - 1) / 1e6:.1f} M ({k} scenarios less the first)")
    else:
        print("  instructions: perf stat -e instructions is not supported here; --instructions counts them under "
              "callgrind (about 30 s of CPU)" if shutil.which("valgrind") else "  instructions: no perf, no valgrind")

    targets.check(f"cold start of deskorg tidy on one scenario (cached) <= {target_cold} s", cold_wall <= target_cold,
                  f"{cold_wall:.2f} s wall, {cold_cpu:.2f} s CPU")
    targets.check(f"uncached scenario (default method, CLI) <= {target_uncached * 1000:.0f} ms",
                  unc_wall <= target_uncached, f"{unc_wall * 1000:.0f} ms wall, {unc_cpu * 1000:.0f} ms CPU")
    targets.check(f"cached scenario (default method, CLI) <= {target_cached * 1000:.0f} ms",
                  cached_wall <= target_cached, f"{cached_wall * 1000:.1f} ms wall, {cached_cpu * 1000:.1f} ms CPU")
    targets.check(f"peak RSS <= {target_rss} MB", max(rss) <= target_rss, f"{max(rss):.0f} MB")


def _floor_of_encoding(scenarios_yml: Path, n: int, unc_cpu: float, encoder: str | None = None) -> None:
    """The uncached scenarios' arithmetic floor: the tokens of the texts the CLI encoded for them (every
    template of every distinct name and place, less the first scenario's) times the multiply-adds per token,
    at the matrix-product rate measured here."""
    from deskorg.semantic.encoder import encoder_name, make_encoder
    from deskorg.semantic.places import TEMPLATES
    from deskorg.semantic.tidybot import parse_scenarios

    scen = parse_scenarios(scenarios_yml.read_text(encoding="utf-8"), "scenarios.yml")[:n]
    names = lambda s: [o for o, _ in s.seen] + list(s.unseen_objects) + list(s.receptacles)
    first = {t.format(x) for t in TEMPLATES for x in names(scen[0])}
    texts = {t.format(x) for s in scen[1:] for t in TEMPLATES for x in names(s)} - first
    tok = make_encoder(encoder, cache=None).tokenizer
    tokens = sum(len(tok.encode(t)) for t in texts)
    rate = sgemm_rate()
    # all-mpnet-base-v2: 12 layers 768 wide, feed-forward 3072 (8x MiniLM's arithmetic per token)
    macs = macs_per_token(12, 768, 3072) if encoder_name(encoder) == "all-mpnet-base-v2" else macs_per_token()
    floor = tokens * macs / rate / (n - 1)
    print(f"  the uncached scenarios' arithmetic: {len(texts) / (n - 1):.0f} texts, {tokens / (n - 1):.0f} tokens per "
          f"scenario x {macs / 1e6:.1f} M multiply-adds per token at {rate / 1e9:.1f} G/s (one thread, "
          f"measured now) = {floor * 1000:.0f} ms CPU per scenario at the least; measured {unc_cpu * 1000:.0f} ms "
          f"({unc_cpu / floor:.2f}x that floor)")
