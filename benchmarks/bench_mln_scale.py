"""Scale of mln training (issue 24): `deskorg train --model mln` on 20,010 simulated study scenes.

Targets: ``deskorg train --model mln`` on 20,010 scenes of 7 objects (667 people x 30 scenes) writes a
model with a peak memory under 2 GiB (main 499c264 was killed at 300 s and 4.7 GB), its CPU time growing
at most 12x for the 10x scenes of the yardstick (2,010 scenes, in the same run); and on the yardstick the
collapsed learning (identical observed blocks kept once with a count, ``deskorg.mln.learn.Stacker``)
fits as well as the uncollapsed path (every block of every scene stacked, as before issue 24's second
pass; run here in its own process): log-likelihoods within 1e-6 (relative), in less memory.  The
objective and gradient are the same sums in another order (tests/mln/test_engine.py checks them to
1e-12 and the weights to 1e-7 at a tight tolerance); at the default tolerance L-BFGS stops at another
point, and the largest weight difference is printed (1.7e-3 at 2,010 scenes, 3.1e-5 at 210).  Each run is a fresh process,
so its peak memory is its own; times are CPU seconds (user + system) beside the wall time, since the
machine is shared.

    python benchmarks/run.py mln_scale

``--quick``: 2,010 scenes against a 210-scene yardstick; the same targets.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, load, quick_args  # noqa: E402

DESKORG = [sys.executable, "-m", "deskorg"]
# the path before the collapse: every network kept, every observed block stacked
UNCOLLAPSED = r"""
import json, sys, time
import numpy as np
from deskorg.core.scenefile import read_scenes
from deskorg.mln.ground import Compiled, ground
from deskorg.mln.learn import fit_stacked, stack
from deskorg.models.base import truth_scenes
from deskorg.models.mln import QUERY, desk_mln, scene_database
t0 = time.perf_counter()
scenes = truth_scenes(read_scenes(sys.argv[1]), "bench")
mln = desk_mln("HUV")
dbs = [scene_database(s, mln, "HUV") for s in scenes]
compiled = Compiled(mln, QUERY, dbs)
res = fit_stacked(compiled, stack([ground(compiled, db) for db in dbs], collapse=False), 1.0)
np.save(sys.argv[2], res.weights)
print(json.dumps({"wall_s": time.perf_counter() - t0, "n_iter": res.n_iter, "log_likelihood": res.log_likelihood}))
"""


def _write(path: Path, participants: int) -> int:
    from deskorg.core.scenefile import write_scenes
    from deskorg.datasets.simulate import simulate_study

    return write_scenes(simulate_study(participants, 30, 7, seed=1), path)


def _child(cmd: list[str]) -> tuple[int, str, str, float, float, float]:
    """Run ``cmd``: its exit status, stdout, stderr, wall seconds, CPU seconds and its own peak RSS in MiB
    (``os.wait4`` gives one child's resource use, where RUSAGE_CHILDREN gives the largest so far)."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=out, stderr=err, text=True)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        return p.returncode, out.read(), err.read(), wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024


def main(argv: list[str]) -> int:
    args = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]),
                      "2,010 scenes against a 210-scene yardstick").parse_args(argv)
    import numpy as np

    from deskorg.models.persistence import load_model

    people = 67 if args.quick else 667
    targets = Targets()
    print(load(), flush=True)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        small, big = tmp / "small.jsonl", tmp / "big.jsonl"
        n_small, n_big = _write(small, round(people / 10)), _write(big, people)
        # the uncollapsed baseline first: its peak is then the children's largest so far
        rc0, out0, err0, w0, c0, p0 = _child([sys.executable, "-c", UNCOLLAPSED, str(small), str(tmp / "w0.npy")])
        if rc0:
            print(err0[-800:])
            targets.check("the uncollapsed baseline runs", False, f"exit {rc0}")
            return targets.exit_code()
        base = json.loads(out0.strip().splitlines()[-1])
        print(f"uncollapsed, {n_small:,} scenes: {w0:.1f} s wall, {c0:.1f} s CPU, peak {p0:,.0f} MiB, "
              f"{base['n_iter']} iterations", flush=True)
        rows = {}
        for label, path, n in (("small", small, n_small), ("big", big, n_big)):
            model = tmp / f"{label}.model"
            rc, _, err, wall, cpu, peak = _child(DESKORG + ["train", str(path), "--model", "mln", "-o", str(model)])
            m = load_model(model) if rc == 0 else None
            rows[label] = (rc, wall, cpu, peak, m)
            print(f"train mln, {n:,} scenes: exit {rc}, {wall:.1f} s wall, {cpu:.1f} s CPU, peak {peak:,.0f} MiB"
                  + (f", {m.n_iter_} iterations, converged {m.converged_}" if m else f": {err.strip()[-400:]}"),
                  flush=True)
        rc_s, _, cpu_s, peak_s, m_s = rows["small"]
        rc_b, wall_b, cpu_b, peak_b, m_b = rows["big"]
        targets.check(f"train mln on {n_big:,} scenes writes a model", rc_b == 0, f"exit {rc_b}, {wall_b:.1f} s")
        targets.check(f"{n_big:,}-scene mln training peak memory < 2048 MiB", rc_b == 0 and peak_b < 2048,
                      f"{peak_b:,.0f} MiB")
        targets.check(f"CPU time grows at most 12x from {n_small:,} to {n_big:,} scenes",
                      rc_s == 0 and rc_b == 0 and cpu_b < 12 * cpu_s, f"x{cpu_b / max(cpu_s, 1e-9):.1f}")
        if m_s is not None:
            # the same objective summed in another order: L-BFGS stops at another point within its tolerance,
            # so the weights differ along directions the data hardly constrains; the fit does not
            diff = float(np.abs(m_s.weights_ - np.load(tmp / "w0.npy")).max())
            rel = abs(m_s.log_likelihood_ - base["log_likelihood"]) / abs(base["log_likelihood"])
            print(f"collapsed against uncollapsed, {n_small:,} scenes: log-likelihood {m_s.log_likelihood_:.6f} "
                  f"against {base['log_likelihood']:.6f}; weights differ by at most {diff:.1e}")
            targets.check(f"collapsed learning fits as well as the uncollapsed path on {n_small:,} scenes "
                          "(log-likelihoods within 1e-6, relative)", rel < 1e-6, f"{rel:.1e}")
            targets.check(f"collapsed learning takes less memory than uncollapsed on {n_small:,} scenes",
                          peak_s < p0, f"{peak_s:,.0f} against {p0:,.0f} MiB")
        print(json.dumps({"scenes": n_big, "train_wall_s": round(wall_b, 1), "train_cpu_s": round(cpu_b, 1),
                          "peak_mib": round(peak_b), "yardstick_cpu_s": round(cpu_s, 1),
                          "uncollapsed_cpu_s": round(c0, 1), "uncollapsed_peak_mib": round(p0)}))
        print(load())
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
