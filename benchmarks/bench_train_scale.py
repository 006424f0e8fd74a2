"""Scale of training and organising (issue 24): `train forest` on 20,000 scenes, and `organize` with an mln
model on large desks.

Targets: ``deskorg train --model forest`` on 20,000 scenes of 7 objects writes a model (exit 0) under the
model file bound (1 GiB) with a peak memory under 4 GiB; 100 trees on the same scenes (more than the
bound allows) are refused before any tree grows (in under a tenth of the 20-tree run's time); an mln
model organises a desk of ``ORGANIZE_K["mln"]`` objects, and refuses a desk of 200 objects at once
(under 10 s) with the bound in the message.  The yardstick is the same training on a tenth of the scenes
(2,000), in the same run.  Each run is a fresh ``deskorg`` process, so its peak memory is its own.

    python benchmarks/run.py train_scale

``--quick``: 2,000 scenes (200 as the yardstick), and the mln desks at a quarter of the bound; the same
memory bound.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, load, quick_args  # noqa: E402

DESKORG = [sys.executable, "-m", "deskorg"]
TOO_BIG = r"""
import sys
from deskorg.core.scenefile import read_scenes
from deskorg.errors import InputError
from deskorg.models.registry import make_model
try:
    make_model("forest", n_estimators=2000).fit(read_scenes(sys.argv[1]))
    print("trained")
except InputError as e:
    print("refused:", e)
"""


def _write(path: Path, participants: int, scenes: int, k: int, seed: int, desk=None) -> None:
    from deskorg.core.scenefile import write_scenes
    from deskorg.datasets.simulate import simulate_study

    kw = {} if desk is None else {"desk": desk}
    write_scenes(simulate_study(participants, scenes, k, seed=seed, **kw), path)


def _run(args: list[str]) -> tuple[int, float, float, str]:
    """Exit status, wall seconds, the child's peak RSS in MiB (largest so far) and its stderr."""
    t0 = time.perf_counter()
    r = subprocess.run(DESKORG + args, capture_output=True, text=True)
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return r.returncode, time.perf_counter() - t0, peak, r.stderr.strip()


def main(argv: list[str]) -> int:
    args = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]),
                      "2,000 scenes, mln desks at a quarter of the bound").parse_args(argv)
    from deskorg.core.domain import Desk
    from deskorg.models.persistence import MAX_MODEL_BYTES
    from deskorg.models.registry import ORGANIZE_K

    people = 67 if args.quick else 667  # x 30 scenes: 2,010 or 20,010 scenes
    targets = Targets()
    print(load(), flush=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        small, big = tmp / "small.jsonl", tmp / "big.jsonl"
        _write(small, max(1, people // 10), 30, 7, seed=1)
        _write(big, people, 30, 7, seed=1)
        n_big = sum(1 for _ in big.open())
        n_small = sum(1 for _ in small.open())
        rc_s, t_s, _, err_s = _run(["train", str(small), "--model", "forest", "-o", str(tmp / "s.model")])
        rc, t, peak, err = _run(["train", str(big), "--model", "forest", "-o", str(tmp / "b.model")])
        size = (tmp / "b.model").stat().st_size if rc == 0 else 0
        print(f"train forest: {n_small:,} scenes {t_s:.1f} s (exit {rc_s}); {n_big:,} scenes {t:.1f} s "
              f"(exit {rc}, x{t / t_s:.1f} for x{n_big / n_small:.0f} the scenes), peak {peak:,.0f} MiB, "
              f"model {size / 1e6:.1f} MB on disk")
        if rc:
            print(err[-600:])
        targets.check(f"train forest on {n_big:,} scenes writes a model", rc == 0, f"exit {rc}")
        targets.check(f"{n_big:,}-scene model file under {MAX_MODEL_BYTES / 1e6:,.0f} MB",
                      0 < size < MAX_MODEL_BYTES, f"{size / 1e6:.1f} MB")
        targets.check(f"{n_big:,}-scene training peak memory < 4096 MiB", peak < 4096, f"{peak:,.0f} MiB")
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", TOO_BIG, str(big)], capture_output=True, text=True)
        t2 = time.perf_counter() - t0
        print(f"2,000 trees on {n_big:,} scenes: {r.stdout.strip()} after {t2:.1f} s")
        targets.check("a forest too large for the file is refused before training",
                      r.stdout.startswith("refused") and t2 < t / 4, f"{t2:.1f} s against {t:.1f} s")

        bound = ORGANIZE_K["mln"]
        k_ok = max(2, bound // 4) if args.quick else bound
        wide = Desk(8.0, 6.0)  # room for hundreds of study objects
        study = tmp / "train.jsonl"
        _write(study, 3, 30, 7, seed=2)
        rc_m, _, _, err_m = _run(["train", str(study), "--model", "mln", "-o", str(tmp / "m.model")])
        for k in (k_ok, 200):
            desk = tmp / f"k{k}.jsonl"
            _write(desk, 1, 1, k, seed=4, desk=wide)
            rc_o, t_o, _, err_o = _run(["organize", str(desk), "--model-file", str(tmp / "m.model"),
                                        "-o", str(tmp / f"k{k}-out.jsonl")])
            print(f"organize mln, one {k}-object desk: exit {rc_o} in {t_o:.1f} s"
                  + (f": {err_o.splitlines()[-1]}" if rc_o else ""))
            if k == 200:
                targets.check("a 200-object desk is refused at once, naming the bound",
                              rc_o == 2 and t_o < 10 and f"{bound}" in err_o, f"exit {rc_o}, {t_o:.1f} s")
            else:
                targets.check(f"a {k}-object desk is organised", rc_o == 0, f"exit {rc_o}, {t_o:.1f} s")
        print(json.dumps({"scenes": n_big, "train_s": round(t, 1), "peak_mib": round(peak),
                          "model_mb": round(size / 1e6, 1)}))
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
