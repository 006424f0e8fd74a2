"""Perception accuracy and speed on synthetic photos: `python benchmarks/bench_perceive.py [--photos N]`.

For each of N photos (10 objects each, seeds 0..N-1) it runs the pipeline
with the true corners and with corners found automatically, matches perceived
objects to the truth by nearest centre, and prints colour / shape / size
accuracy, objects found, the largest and mean position error, wrong
quadrants and the footprint area's relative error, and a calibration table: per attribute and
confidence bin, how many answers and the share right.  Speed: seconds per photo, against the baseline of drawing the
photo itself (measured in the same run), as a ratio.  No targets (it exits 0
unless it fails); ``--quick``: 5 photos.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from deskorg.core.geometry import quadrant
from deskorg.perceive import perceive
from deskorg.perceive.synth import synth_photo

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402

#: confidence bins of the calibration table
BINS = ((0.0, 0.75), (0.75, 0.9), (0.9, 1.01))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--photos", type=int, default=30)
    ap.add_argument("--objects", type=int, default=10)
    n = quick_args(ap, "5 photos").parse_args()
    if n.quick:
        n.photos = 5
    photos, t_synth = [], 0.0
    for seed in range(n.photos):
        t = time.perf_counter()
        photos.append(synth_photo(n.objects, seed=seed))
        t_synth += time.perf_counter() - t
    for label, auto in (("given corners", False), ("found corners", True)):
        ok = {"color": 0, "shape": 0, "size": 0}
        calib: dict[str, list[tuple[float, bool]]] = {a: [] for a in ok}
        total = found = extra = wrong_quad = 0
        errs: list[float] = []
        area_err: list[float] = []
        t = time.perf_counter()
        scenes = [perceive(p.image, p.scene.desk, None if auto else p.corners) for p in photos]
        t_run = time.perf_counter() - t
        for p, s in zip(photos, scenes):
            extra += max(0, s.k - p.scene.k)
            for tr in p.scene.objects:
                total += 1
                d = [math.hypot(o.x - tr.x, o.y - tr.y) for o in s.objects]
                j = int(np.argmin(d))
                if d[j] > 0.03:
                    continue
                o = s.objects[j]
                found += 1
                errs.append(d[j])
                area_err.append(o.extra["features"]["area"] / tr.extra["area"] - 1)
                wrong_quad += quadrant(o.x, o.y) != quadrant(tr.x, tr.y)
                for a in ok:
                    ok[a] += getattr(o, a) == getattr(tr, a)
                    calib[a].append((o.extra["confidence"][a], getattr(o, a) == getattr(tr, a)))
        acc = "  ".join(f"{a} {ok[a] / max(found, 1):.1%}" for a in ok)
        print(f"{label}: {acc}  found {found}/{total} (+{extra} extra)  position error max "
              f"{max(errs) * 100:.2f} cm mean {np.mean(errs) * 100:.2f} cm  wrong quadrants {wrong_quad}  "
              f"area error median {np.median(area_err):+.1%} range {min(area_err):+.1%}..{max(area_err):+.1%}")
        print(f"  {t_run / len(photos):.3f} s per photo; drawing the photo (baseline) "
              f"{t_synth / len(photos):.3f} s; ratio {t_run / t_synth:.2f}")
        print("  confidence calibration (answers; share right) per bin " + ", ".join(
            f"{lo:.2f}-{min(hi, 1.0):.2f}" for lo, hi in BINS))
        for a, pairs in calib.items():
            cells = []
            for lo, hi in BINS:
                sel = [right for c, right in pairs if lo <= c < hi]
                cells.append(f"{len(sel)}; {np.mean(sel):.0%}" if sel else "0; -")
            print(f"    {a:<6} " + " | ".join(cells))
    return Targets().exit_code()


if __name__ == "__main__":
    sys.exit(main())
