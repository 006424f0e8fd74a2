"""Scale of reading and annotating: 20,000 scenes of 7 objects, and one 200-object scene (issue 16).

Target: 20,000 scenes validated and annotated in under 30 s on 2 cores with a
peak memory under 1 GiB, growing linearly (the 5,000-scene run is the
yardstick).  Each size runs in a fresh process so that its peak memory is its
own; the baseline is a bare ``json.loads`` of the same lines in that process.

    python benchmarks/run.py scale

``--quick``: 2,000 scenes (500 as the yardstick) against the time target scaled
to a tenth (3 s) and the same memory bound; a miss prints ``MISSED:`` and exits 1.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402

CHILD = r"""
import json, resource, sys, time
from deskorg.core.annotation import annotate_all
from deskorg.core.scenefile import read_scenes, write_scenes
src, dst = sys.argv[1], sys.argv[2]
t0 = time.perf_counter()
with open(src, encoding="utf-8") as fh:
    n_json = sum(1 for line in fh if json.loads(line))
t1 = time.perf_counter()
scenes = read_scenes(src)
t2 = time.perf_counter()
n = write_scenes(annotate_all(scenes), dst)
t3 = time.perf_counter()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"n": n, "json_s": t1 - t0, "read_s": t2 - t1, "annotate_write_s": t3 - t2, "peak_mib": peak}))
"""


def _scenes(n_scenes: int, k: int, seed: int, desk=None) -> list[str]:
    from deskorg.core.scenefile import dumps_scene
    from deskorg.datasets.simulate import simulate_study

    per = max(1, n_scenes // 20)
    people = -(-n_scenes // per)
    kw = {} if desk is None else {"desk": desk}
    out = [dumps_scene(s) for s in simulate_study(people, per, k, seed=seed, **kw)]
    return out[:n_scenes]


def _run(lines: list[str], tmp: Path, name: str) -> dict:
    src, dst = tmp / f"{name}.jsonl", tmp / f"{name}-out.jsonl"
    src.write_text("".join(line + "\n" for line in lines), encoding="utf-8")
    out = subprocess.run([sys.executable, "-c", CHILD, str(src), str(dst)], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> int:
    args = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]),
                      "2,000 scenes against a tenth of the time target").parse_args(argv)
    n = 2_000 if args.quick else 20_000
    targets = Targets()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        big = _scenes(n, 7, seed=1)
        small = _run(big[:n // 4], tmp, "small")
        full = _run(big, tmp, "full")
        for label, r in ((f"{n // 4:,} x 7", small), (f"{n:,} x 7", full)):
            total = r["read_s"] + r["annotate_write_s"]
            print(f"{label:>12}: read+validate {r['read_s']:.1f} s, annotate+write {r['annotate_write_s']:.1f} s, "
                  f"total {total:.1f} s = {total / r['json_s']:.0f}x a bare json.loads ({r['json_s']:.2f} s); "
                  f"peak {r['peak_mib']:.0f} MiB")
        t_small = small["read_s"] + small["annotate_write_s"]
        t_full = full["read_s"] + full["annotate_write_s"]
        print(f"growth {n // 4:,} -> {n:,} scenes: time x{t_full / t_small:.2f}, memory x"
              f"{full['peak_mib'] / small['peak_mib']:.2f} (linear: x4.00 time)")
        limit = 30 * n / 20_000
        targets.check(f"{n:,} scenes read, validated and annotated < {limit:g} s", t_full < limit, f"{t_full:.1f} s")
        targets.check(f"{n:,} scenes: peak memory < 1024 MiB", full["peak_mib"] < 1024, f"{full['peak_mib']:.0f} MiB")
        from deskorg.core.domain import Desk

        wide = Desk(4.0, 3.0)  # 200 study objects do not fit the study's 1.6 x 0.9 desk
        k200 = _scenes(1, 200, seed=2, desk=wide)
        k50 = _scenes(1, 50, seed=2, desk=wide)
        r200, r50 = _run(k200, tmp, "k200"), _run(k50, tmp, "k50")
        t200 = r200["read_s"] + r200["annotate_write_s"]
        t50 = r50["read_s"] + r50["annotate_write_s"]
        print(f"one 200-object scene: {t200:.2f} s (one 50-object scene {t50:.2f} s: x{t200 / t50:.1f}; "
              f"pairs grow x16), peak {r200['peak_mib']:.0f} MiB")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
