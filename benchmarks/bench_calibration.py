"""Calibration of each model's probabilities: `python benchmarks/run.py calibration`.

Per person, each model is trained on the first 25 scenes and predicts the
last 5 (tailored, HUV); on the held-out objects and ordered pairs it prints,
for the quadrant and the relation probabilities: the multi-class Brier score
(mean over items of sum_c (p_c - y_c)^2; lower is better), the expected
calibration error (ECE: 10 equal-width bins of the top probability, the
weighted mean gap between its mean and the bins' accuracy), the share of
true labels given probability exactly 0, and the argmax accuracy.  The
forests run with ``smoothing`` 0 (the study's raw leaf frequencies, the
baseline), the default and 0.1.  Data: the bundled study (6 people) and the
``weight`` population of ``benchmarks/foreign_people.py``.  It has no targets
(it exits 0 unless it fails).  ``--quick``: 2 people of each data set, the
forests only.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from foreign_people import foreign_people  # noqa: E402
from targets import Targets, quick_args  # noqa: E402

from deskorg import load_study  # noqa: E402
from deskorg.core.domain import QUAD_INDEX, REL_INDEX  # noqa: E402
from deskorg.models.forest import SMOOTHING  # noqa: E402
from deskorg.models.registry import make_model  # noqa: E402

MODELS = [("forest", {"smoothing": 0.0}), ("forest", {}), ("forest", {"smoothing": 0.1}),
          ("forest-anyk", {"smoothing": 0.0}), ("forest-anyk", {}), ("mln", {})]


def scores(p: np.ndarray, y: np.ndarray) -> tuple[float, float, float, float]:
    onehot = np.eye(p.shape[1])[y]
    brier = float(((p - onehot) ** 2).sum(axis=1).mean())
    top, pred = p.max(axis=1), p.argmax(axis=1)
    right = pred == y
    bins = np.minimum((top * 10).astype(int), 9)
    ece = sum(abs(top[bins == b].mean() - right[bins == b].mean()) * (bins == b).mean()
              for b in range(10) if (bins == b).any())
    zero = float((p[np.arange(len(y)), y] == 0).mean())
    return brier, float(ece), zero, float(right.mean())


def collect(scenes, name, params):
    by = defaultdict(list)
    for s in scenes:
        by[s.person].append(s)
    pq, yq, pr, yr = [], [], [], []
    for person in sorted(by):
        train, test = by[person][:25], by[person][25:]
        m = make_model(name, modalities="HUV", random_state=0, **params).fit(train)
        for probs, s in zip(m.predict_proba([t.unplaced() for t in test]), test):
            pq.append(probs.quad)
            yq += [QUAD_INDEX[s.relations.quad[o]] for o in s.ids]
            for i, a in enumerate(s.ids):
                for j, b in enumerate(s.ids):
                    if i != j:
                        pr.append(probs.dir[i, j])
                        yr.append(REL_INDEX[s.relations.dir[(a, b)]])
    return np.vstack(pq), np.array(yq), np.vstack(pr), np.array(yr)


def main(argv: list[str]) -> int:
    args = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]),
                      "2 people per data set, the forests only").parse_args(argv)
    n = 2 if args.quick else 6
    models = [m for m in MODELS if m[0].startswith("forest")] if args.quick else MODELS
    study = load_study()
    keep = sorted({s.person for s in study})[:n]
    data = {"study": [s for s in study if s.person in keep], "weight": foreign_people("weight", people=n)}
    targets = Targets()
    print(f"tailored HUV, first 25 scenes -> last 5 per person; forest default smoothing = {SMOOTHING:g}")
    print(f"{'data':>7} {'model':>26} | {'quad Brier':>10} {'ECE':>6} {'p=0':>6} {'acc':>6} | "
          f"{'rel Brier':>10} {'ECE':>6} {'p=0':>6} {'acc':>6}")
    for dname, scenes in data.items():
        base = None
        for name, params in models:
            pq, yq, pr, yr = collect(scenes, name, params)
            q, r = scores(pq, yq), scores(pr, yr)
            label = name + (f" smoothing={params['smoothing']:g}" if "smoothing" in params else
                            (" (default)" if name.startswith("forest") else ""))
            print(f"{dname:>7} {label:>26} | {q[0]:10.4f} {q[1]:6.3f} {q[2]:6.3f} {q[3]:6.3f} | "
                  f"{r[0]:10.4f} {r[1]:6.3f} {r[2]:6.3f} {r[3]:6.3f}", flush=True)
            if name == "forest" and params.get("smoothing") == 0.0:
                base = (q[0], r[0])
            elif name == "forest" and not params:
                print(f"{'':>7} {'default / raw Brier':>26} | {q[0] / base[0]:10.3f} {'':>20} | {r[0] / base[1]:10.3f}")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
