"""Run deskorg's benchmarks: `python benchmarks/run.py [--quick] [NAME ...] [--FLAG ...]`.

Each `bench_<name>.py` here is a script that measures its targets and a
baseline in the same run and prints ratios; with no NAME every benchmark runs.
Every benchmark follows one convention (``benchmarks/targets.py``): a missed
target prints a line starting ``MISSED:`` and the script exits 1.  ``--quick``
passes ``--quick`` to each script (and any other ``--FLAG`` as it is): smaller sizes, the same targets where they
scale (each script's docstring says how), so that a whole pass takes under
five minutes on two cores.  At the end it prints each benchmark's wall time,
its exit status, the load average before and after, and the total.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _load() -> str:
    return " ".join(f"{x:.1f}" for x in os.getloadavg())


def main(argv: list[str]) -> int:
    quick = "--quick" in argv
    # any other --flag goes to each script (`run.py tidybot --timing-only`)
    extra = [a for a in argv if a.startswith("--") and a != "--quick"]
    argv = [a for a in argv if not a.startswith("--")]
    scripts = sorted(HERE.glob("bench_*.py"))
    if argv:
        wanted = {a.removeprefix("bench_").removesuffix(".py").replace("-", "_") for a in argv}  # perceive-real too
        unknown = wanted - {s.stem.removeprefix("bench_") for s in scripts}
        if unknown:
            print(f"unknown benchmark(s): {', '.join(sorted(unknown))}; have: "
                  f"{', '.join(s.stem.removeprefix('bench_') for s in scripts)}", file=sys.stderr)
            return 2
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in wanted]
    print(f"load average before: {_load()} on {os.cpu_count()} cores", flush=True)
    t_all = time.perf_counter()
    rows = []
    for s in scripts:
        print(f"== {s.stem}{' --quick' if quick else ''} ==", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, str(s), *(["--quick"] if quick else []), *extra])
        rows.append((s.stem, rc, time.perf_counter() - t0))
    total = time.perf_counter() - t_all
    print(f"\n== summary{' (--quick)' if quick else ''} ==")
    for name, rc, wall in rows:
        print(f"  {name:<18} {wall:7.1f} s  {'ok' if rc == 0 else f'MISSED (exit {rc})'}")
    print(f"  {'total':<18} {total:7.1f} s; load average after: {_load()}")
    failed = [name for name, rc, _ in rows if rc != 0]
    if failed:
        print(f"MISSED: {len(failed)} of {len(rows)} benchmarks missed a target or failed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
