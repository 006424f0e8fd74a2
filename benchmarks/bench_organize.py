"""Benchmark the organizers: training time, organise latency per scene, accuracy of forest vs forest-anyk.

Run: `python benchmarks/run.py organize` (or this file; `--quick` for a smoke run).
Every ratio compares against a baseline measured in this same run:

* training: our fit (encoding + two forests + compiling them) / a plain scikit-learn
  RandomForestClassifier fit on the same quadrant and relation rows;
* organise latency: predict + joint decoding + layout, per scene, for K = 7, 15, 30
  (targets: < 50 ms at K = 7, < 2 s at K = 30); ratio against the study decoder on the same
  predictions (predict + study decoding + layout);
* accuracy: 5-fold cross-validation per person (tailored, as in the study) on the bundled
  7-object scenes, combined accuracy (quadrants weighted K, pairs K(K-1)/2): undecoded
  (each classifier's argmax: how the study scored its forests), after study and after joint decoding.

Targets checked (a miss prints ``MISSED:`` and exits 1): joint latency median < 50 ms at K = 7 and
max < 2 s at K = 30, no joint layout failure.  ``--quick``: 2 people, fewer scenes, the same targets.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from sklearn.ensemble import RandomForestClassifier
from sklearn.model_selection import KFold

from deskorg.core.catalogue import instance, load_catalogue
from deskorg.core.domain import QUAD_INDEX, REL_INDEX, Scene
from deskorg.core.metrics import Tally, score_scenes
from deskorg.core.packing import STUDY_DESK
from deskorg.datasets.study import load_study
from deskorg.models import features as F
from deskorg.models.forest import (
    AnyKForestOrganizer,
    ForestOrganizer,
    argmax_relations,
)
from deskorg.organize.decoding import decode
from deskorg.organize.layouts import layout

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402


def timed(fn, repeat=1):
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def fixed_rows(scenes, mods):
    """The forest's fixed-K training rows and labels of annotated ``scenes``: (quad rows, quad labels, pair
    rows, pair labels), as :class:`deskorg.models.forest.ForestOrganizer` encodes them."""
    xq, yq, xr, yr = [], [], [], []
    for s in scenes:
        e = F.encode_objects(s, mods)
        xq.append(F.fixed_quad_rows(e))
        yq += [QUAD_INDEX[s.relations.quad[o]] for o in s.ids]
        xr.append(F.fixed_pair_rows(e))
        pi, pj = F.ordered_pairs(s.k)
        yr += [REL_INDEX[s.relations.dir[(s.ids[a], s.ids[b])]] for a, b in zip(pi, pj)]
    return np.vstack(xq), yq, np.vstack(xr), yr


def plain_fit(scenes, mods):
    """The baseline: two bare scikit-learn forests on pre-encoded rows (encoding not timed)."""
    xq, yq, xr, yr = fixed_rows(scenes, mods)

    def fit():
        RandomForestClassifier(20, random_state=0).fit(xq, yq)
        RandomForestClassifier(20, random_state=0).fit(xr, yr)
    return fit


def catalogue_scenes(k, n, seed):
    cat = load_catalogue()
    rng = np.random.default_rng(seed)
    return [Scene(f"k{k}-{m}", tuple(instance(cat[int(c)], f"o{i + 1}") for i, c in
                                     enumerate(rng.integers(0, len(cat), k))), STUDY_DESK) for m in range(n)]


def organise_times(model, scenes, method):
    times, failures, conflicts = [], 0, 0
    for s in scenes:
        t = time.perf_counter()
        (p,) = model.predict_proba([s])
        r = decode(p, s, method)
        conflicts += r.conflicts
        try:
            layout(s, r.relations)
        except ValueError:
            failures += 1
        times.append(time.perf_counter() - t)
    return times, failures, conflicts


def cv_accuracy(make, scenes_by_person, decoders=("study", "joint")):
    """Pooled combined accuracy of 5-fold CV inside each person's scenes: undecoded, then per decoder."""
    tallies = [Tally() for _ in range(1 + len(decoders))]
    for scenes in scenes_by_person:
        for train, test in KFold(5, shuffle=True, random_state=0).split(scenes):
            m = make().fit([scenes[i] for i in train])
            held = [scenes[i] for i in test]
            probs = m.predict_proba(held)
            preds = [[argmax_relations(p) for p in probs]]
            preds += [[decode(p, s, d).relations for p, s in zip(probs, held)] for d in decoders]
            tallies = [t + score_scenes(held, pr) for t, pr in zip(tallies, preds)]
    return [t.accuracy for t in tallies]


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modalities", default="HUV",
                    help="comma-separated modality sets for the accuracy table, e.g. V,HV,HUV (each adds ~40 s)")
    args = quick_args(ap, "2 people, fewer scenes, the same targets").parse_args(argv)
    targets = Targets()
    study = load_study()
    people = sorted({s.person for s in study})
    if args.quick:
        people = people[:2]
    by_person = [[s for s in study if s.person == p] for p in people]
    one = by_person[0]
    rows = []

    print("training (best of 2; ratio = ours / plain scikit-learn forests on pre-encoded rows)")
    for label, data in (("one person, 30 scenes", one), (f"everyone, {len(study)} scenes", study)):
        base, _ = timed(plain_fit(data, "HUV"), repeat=2)
        for cls in (ForestOrganizer, AnyKForestOrganizer):
            t, _ = timed(lambda: cls(modalities="HUV").fit(data), repeat=2)
            rows.append((f"train {cls._name}, {label}", f"{t * 1000:8.1f} ms", f"{t / base:5.2f}x"))
    print_table(rows)

    print("\norganise latency per scene: predict + decode + layout, forest-anyk (generalized, HUV)")
    print("(ratio = joint / study decoding on the same scenes; target < 50 ms at K=7, < 2 s at K=30)")
    model = AnyKForestOrganizer(modalities="HUV").fit(study)
    held = [s.unplaced() for s in by_person[-1][:10]]  # K=7 desks
    sets = {7: held[: (3 if args.quick else 10)],
            15: catalogue_scenes(15, 1 if args.quick else 2, seed=15),
            30: catalogue_scenes(30, 1, seed=30)}
    rows = []
    for k, scenes in sets.items():
        tj, fj, cj = organise_times(model, scenes, "joint")
        ts, fs, cs = organise_times(model, scenes, "study")
        tp, _ = timed(lambda: model.predict_proba(scenes))
        n = f"{len(scenes)} scene{'s' if len(scenes) > 1 else ''}"
        rows.append((f"K={k:2d} ({n})",
                     f"joint median {statistics.median(tj) * 1000:8.1f} ms max {max(tj) * 1000:8.1f} ms",
                     f"study median {statistics.median(ts) * 1000:7.1f} ms",
                     f"ratio {statistics.median(tj) / statistics.median(ts):6.1f}x",
                     f"predict only {tp / len(scenes) * 1000:5.1f} ms",
                     f"layout failures joint {fj}/{len(scenes)} study {fs}/{len(scenes)}",
                     f"conflicts joint {cj} study {cs}"))
        if k == 7:
            targets.check("K=7 joint organise median < 50 ms", statistics.median(tj) < 0.05,
                          f"{statistics.median(tj) * 1000:.1f} ms")
        if k == 30:
            targets.check("K=30 joint organise max < 2 s", max(tj) < 2.0, f"{max(tj):.2f} s")
        targets.check(f"K={k}: no joint layout failure", fj == 0, f"{fj} of {len(scenes)}")
    print_table(rows)

    print(f"\naccuracy: tailored 5-fold CV on 7-object scenes, {len(people)} people pooled; combined accuracy "
          "undecoded (each classifier's argmax: the study's measure) / study decoding / joint decoding")
    rows = []
    for mods in args.modalities.split(","):
        f = cv_accuracy(lambda: ForestOrganizer(modalities=mods), by_person)
        a = cv_accuracy(lambda: AnyKForestOrganizer(modalities=mods), by_person)
        rows.append((f"{mods:>3}", "forest " + " / ".join(f"{v:6.1%}" for v in f),
                     "forest-anyk " + " / ".join(f"{v:6.1%}" for v in a),
                     f"anyk - forest {100 * (a[0] - f[0]):+5.1f} / {100 * (a[1] - f[1]):+5.1f} / "
                     f"{100 * (a[2] - f[2]):+5.1f} pts"))
    print_table(rows)
    return targets.exit_code()


def print_table(rows):
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)))
    sys.stdout.flush()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
