"""Benchmark deskorg's default forest against the simple references, at equal settings.

Run: `python benchmarks/run.py references` (or this file; `--quick` for a smoke run, `--no-mln` to leave the
slow MLN out).  Every model sees the same features (the fixed-K one-hot rows of
:mod:`deskorg.models.features`), the same folds and the same per-fit seeds: all run through
:func:`deskorg.experiments.run_experiment`, which draws both from ``--seed``.

Models:

* ``forest``: deskorg's default (``make_model("forest")``: ``n_estimators="auto"``, 100 trees here; smoothing;
  joint decoding);
* ``sk-rf100``: a plain scikit-learn ``RandomForestClassifier()`` per task (quadrant, relation), scikit-learn's
  own defaults (100 trees), decoded by the same joint decoder;
* ``sk-rf20``: the same with the study's 20 trees (deskorg's default before 0.3);
* ``knn``: ``KNeighborsClassifier()`` (5 neighbours, Euclidean) on the same rows: the nearest-neighbour baseline;
* ``mln``: deskorg's desk MLN (the model the simulated populations' rules resemble).

Each is scored twice, as ``run_experiment`` does: *decoded* (the consistent scene a user gets) and *argmax*
(each classifier's argmax alone, as the study scored its forests; not a desk: its relations may contradict
each other and its quadrants).  Data: the bundled study data (the demo's, tailored 5-fold CV per person)
and the study's synthetic data (``simulate_synthetic``, 7 objects so the fixed-K forest applies,
generalized 5-fold CV) at two noise levels.

Targets (a miss prints ``MISSED:`` and exits 1), per data set and modality set: the default forest's decoded
accuracy is not below that of the plain scikit-learn forests or of the nearest-neighbour baseline by more
than half a point.  ``--choose-trees`` instead runs the nested cross-validation that chose the default's
tree count (:func:`nested_trees`; docs/model-format.md).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from deskorg.core.domain import QUADRANTS, RELATIONS, RelationProbs
from deskorg.datasets.simulate import simulate_synthetic
from deskorg.datasets.study import load_study
from deskorg.experiments.run import run_experiment
from deskorg.models import features as F
from deskorg.models.base import DecodingOrganizer, as_scenes, truth_scenes
from deskorg.models.registry import make_model
from deskorg.organize.decoding import QUAD_SLACK

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_organize import fixed_rows  # noqa: E402
from targets import Targets, load, quick_args  # noqa: E402

#: how far (accuracy, absolute) the default may fall below a reference before the target is missed: the
#: spread of one seed's forest is larger than this, so it catches a real gap, not noise
TOLERANCE = 0.005


class SklearnReference(DecodingOrganizer):
    """A plain scikit-learn classifier per task on the forest's fixed-K rows, decoded as the forest is."""

    _name = "reference"

    def __init__(self, modalities: str = "HUV", kind: str = "rf20", random_state: int | None = 0,
                 decode: str = "joint", quad_slack: float = QUAD_SLACK):
        self.modalities = modalities
        self.kind = kind
        self.random_state = random_state
        self.decode = decode
        self.quad_slack = quad_slack

    def _classifier(self):
        from sklearn.ensemble import RandomForestClassifier
        from sklearn.neighbors import KNeighborsClassifier

        if self.kind == "rf20":
            return RandomForestClassifier(n_estimators=20, random_state=self.random_state)
        if self.kind == "rf100":
            return RandomForestClassifier(random_state=self.random_state)
        if self.kind == "knn":
            return KNeighborsClassifier()
        raise ValueError(f"kind {self.kind!r}")

    def fit(self, scenes, y=None):
        mods = self.checked_modalities()
        data = truth_scenes(as_scenes(scenes, "reference.fit"), "reference.fit")
        xq, yq, xr, yr = fixed_rows(data, mods)
        self.modalities_ = mods
        self.quad_ = self._classifier().fit(xq, yq)
        self.rel_ = self._classifier().fit(xr, yr)
        self.n_scenes_ = len(data)
        return self

    @staticmethod
    def _full(clf, x, n):
        p = np.zeros((x.shape[0], n))
        p[:, clf.classes_] = clf.predict_proba(x)
        return p

    def predict_proba(self, scenes):
        self.check_is_fitted()
        out = []
        for s in as_scenes(scenes, "reference.predict_proba"):
            e = F.encode_objects(s, self.modalities_)
            q = self._full(self.quad_, F.fixed_quad_rows(e), len(QUADRANTS))
            d = np.zeros((s.k, s.k, len(RELATIONS)))
            pi, pj = F.ordered_pairs(s.k)
            d[pi, pj] = self._full(self.rel_, F.fixed_pair_rows(e), len(RELATIONS))
            out.append(RelationProbs(s.ids, q, d))
        return out


def models(with_mln: bool) -> dict:
    out = {"forest": make_model("forest"), "sk-rf100": SklearnReference(kind="rf100"),
           "sk-rf20": SklearnReference(kind="rf20"), "knn": SklearnReference(kind="knn")}
    if with_mln:
        out["mln"] = make_model("mln")
    return out


def run_all(grid: dict, scenes, protocol: str, args, **kw) -> dict:
    """{(label, modalities): pooled aggregate}: each model in its own run under one name, so that every
    model gets the same folds *and* the same per-fit seeds (run_experiment draws seeds from the name)."""
    rows = {}
    for label, est in grid.items():
        res = run_experiment(scenes, protocol, {"forest": est}, modalities=args.modalities, seed=args.seed,
                             n_jobs=args.jobs, **kw)
        rows.update({(label, a["modalities"]): a for a in res.aggregates if a["person"] is None})
    return rows


def table(rows: dict, title: str, targets: Targets) -> None:
    names = list(dict.fromkeys(m for m, _ in rows))
    mods = list(dict.fromkeys(s for _, s in rows))
    print(f"\n{title}: mean over folds, decoded / argmax (the study's scoring)")
    print("  " + "mods".ljust(6) + "".join(n.rjust(18) for n in names))
    for s in mods:
        cells = [f"{rows[(n, s)]['accuracy']:7.1%} / {rows[(n, s)]['independent_accuracy']:6.1%}" for n in names]
        print("  " + s.ljust(6) + "".join(c.rjust(18) for c in cells))
    sys.stdout.flush()
    for s in mods:
        ours = rows[("forest", s)]["accuracy"]
        for ref, what in (("sk-rf100", "a plain scikit-learn forest (its defaults)"),
                          ("sk-rf20", "a plain scikit-learn forest of the study's 20 trees"),
                          ("knn", "the nearest-neighbour baseline")):
            theirs = rows[(ref, s)]["accuracy"]
            targets.check(f"{title} {s}: default forest not below {what}", ours >= theirs - TOLERANCE,
                          f"{ours:.1%} vs {theirs:.1%}")


#: the tree counts the nested cross-validation chooses among, and its rule: the fewest trees whose inner
#: score is within RULE_MARGIN of the best candidate's (more trees cost training time and model size)
TREE_CANDIDATES = (20, 50, 100)
RULE_MARGIN = 0.005


def nested_trees(groups: dict, protocol: str, args) -> None:
    """Choose ``n_estimators`` by nested CV: on each outer fold's *training* scenes alone, an inner 3-fold CV
    scores every candidate (decoded accuracy, pooled counts) and the rule picks one; the outer test fold only
    scores the pick.  Prints how often each count was picked and the outer accuracy of the picks against
    the fixed candidates on the same outer folds."""
    from deskorg.core.metrics import Tally, score_scenes
    from deskorg.experiments.run import derive_seed, kfold_indices

    def fit_score(n, mods, train, test, rs):
        m = make_model("forest", n_estimators=n, modalities=mods, random_state=rs).fit(train)
        return score_scenes(test, m.predict([s.unplaced() for s in test]))

    for mods in args.modalities.split(","):
        picks = {n: 0 for n in TREE_CANDIDATES}
        outer = {n: Tally() for n in (*TREE_CANDIDATES, "chosen")}
        for key, scenes in groups.items():
            for f, test in enumerate(kfold_indices(len(scenes), 5, args.seed, protocol, key)):
                train = [scenes[i] for i in np.setdiff1d(np.arange(len(scenes)), test)]
                inner = {n: Tally() for n in TREE_CANDIDATES}
                for g, itest in enumerate(kfold_indices(len(train), 3, args.seed, "inner", key, f)):
                    itrain = [train[i] for i in np.setdiff1d(np.arange(len(train)), itest)]
                    for n in TREE_CANDIDATES:
                        inner[n] += fit_score(n, mods, itrain, [train[i] for i in itest],
                                              derive_seed(args.seed, "inner", key, f, g))
                best = max(t.accuracy for t in inner.values())
                pick = min(n for n in TREE_CANDIDATES if inner[n].accuracy >= best - RULE_MARGIN)
                picks[pick] += 1
                held = [scenes[i] for i in test]
                rs = derive_seed(args.seed, "outer", key, f)
                scored = {n: fit_score(n, mods, train, held, rs) for n in TREE_CANDIDATES}
                for n, t in scored.items():
                    outer[n] += t
                outer["chosen"] += scored[pick]
        print(f"  {mods:>4}: picked " + ", ".join(f"{n} trees {c}x" for n, c in picks.items())
              + "; outer pooled accuracy " + ", ".join(f"{n}: {t.accuracy:.1%}" for n, t in outer.items()),
              flush=True)


def consistency_price(groups: dict, protocol: str, args) -> None:
    """Why the default cannot reach the independent argmax where the quadrant classifiers are weak: per modality set,
    on the default forest's test-fold probabilities (the same folds and seeds as :func:`run_all`), the share of the
    metric's groundings right for

    * ``argmax``: each classifier's argmax (the study's scoring; not a desk), realised and *expected* under the
      model's own probabilities (sum of the top probabilities);
    * ``best desk``: the consistent, realisable desk of the highest expected score (``decode(..., quad_slack=inf)``,
      proven optimal in the share shown): no decoder of these probabilities expects more, since every desk's
      expected score is at most this one's;
    * ``default``: the default decoder (realised, expected);
    * ``0.02`` / ``0.05``: the joint decoder with those quadrant budgets (realised);
    * ``oracle dirs``: the default's desk with every forced pair (one the argmax calls NONE in one argmax quadrant)
      given the truth's direction where the truth has one: an upper bound on any better choice of directions.

    ``price`` = argmax expected - best desk expected, what consistency costs *in the model's own expectation*.  Uses
    test answers only to score and for the oracle bound, never to choose anything."""
    import math

    from deskorg.core.metrics import score_scenes
    from deskorg.experiments.run import derive_seed, kfold_indices
    from deskorg.organize.decoding import argmax_relations, decode

    print("  mods | argmax real / exp | best desk real / exp (optimal) | default real / exp | 0.02 / 0.05 | "
          "oracle dirs | price")
    for mods in args.modalities.split(","):
        truth, probs = [], []
        for key, scenes in groups.items():
            for f, test in enumerate(kfold_indices(len(scenes), 5, args.seed, protocol, key)):
                train = [scenes[i] for i in np.setdiff1d(np.arange(len(scenes)), test)]
                held = [scenes[i] for i in test]
                rs = derive_seed(args.seed, "model", protocol, f"person:{key}" if protocol == "tailored" else "all",
                                 f, "forest")
                m = make_model("forest", modalities=mods, random_state=rs).fit(train)
                truth += held
                probs += m.predict_proba([s.unplaced() for s in held])
        n = sum(s.k + s.k * (s.k - 1) // 2 for s in truth)
        exp_arg = sum(float(p.quad.max(axis=1).sum()) + sum(float(p.dir[i, j].max()) for i in range(s.k)
                                                           for j in range(i + 1, s.k)) for p, s in zip(probs, truth))
        arg = [argmax_relations(p) for p in probs]
        best = [decode(p, s.unplaced(), "joint", quad_slack=math.inf) for p, s in zip(probs, truth)]
        dflt = [decode(p, s.unplaced(), "joint") for p, s in zip(probs, truth)]
        budgets = [score_scenes(truth, [decode(p, s.unplaced(), "joint", quad_slack=b).relations
                                        for p, s in zip(probs, truth)]).accuracy for b in (0.02, 0.05)]
        oracle = []
        for s, a, d in zip(truth, arg, dflt):
            rel = dict(d.relations.dir)
            for (x, y), r in d.relations.dir.items():
                if a.dir[(x, y)] == "NONE" and r != "NONE" and s.relations.dir[(x, y)] != "NONE":
                    rel[(x, y)] = s.relations.dir[(x, y)]
            oracle.append(type(d.relations)(quad=d.relations.quad, dir=rel))
        acc = {name: score_scenes(truth, r).accuracy for name, r in
               (("arg", arg), ("best", [b.relations for b in best]), ("dflt", [d.relations for d in dflt]),
                ("oracle", oracle))}
        e_best, e_dflt = sum(b.expected for b in best) / n, sum(d.expected for d in dflt) / n
        print(f"  {mods:>4} | {acc['arg']:6.1%} / {exp_arg / n:6.1%} | {acc['best']:6.1%} / {e_best:6.1%} "
              f"({sum(b.optimal for b in best)}/{len(best)}) | {acc['dflt']:6.1%} / {e_dflt:6.1%} | "
              f"{budgets[0]:6.1%} / {budgets[1]:6.1%} | "
              f"{acc['oracle']:6.1%} | {100 * (exp_arg / n - e_best):4.1f} pt", flush=True)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modalities", default="V,HV,HUV", help="comma-separated modality sets (default V,HV,HUV)")
    ap.add_argument("--seed", type=int, default=0, help="folds and per-fit seeds (default 0)")
    ap.add_argument("--no-mln", action="store_true", help="leave the desk MLN out (most of the time)")
    ap.add_argument("--jobs", type=int, default=1, help="processes for the grid (default 1)")
    ap.add_argument("--choose-trees", action="store_true",
                    help="only the nested cross-validation that chooses the forest's n_estimators (slow)")
    ap.add_argument("--price", default=None, metavar="DATA",
                    help="only the consistency price of the default forest (consistency_price) on DATA: study, "
                         "or a population of foreign_people.py (seat, weight, priority); tailored")
    args = quick_args(ap, "3 people, one synthetic noise level, no MLN").parse_args(argv)
    print(f"references at equal settings ({load()})")
    targets = Targets()
    t0, c0 = time.perf_counter(), time.process_time()
    study = load_study()
    people = 3 if args.quick else None
    if args.price:
        if args.price == "study":
            data = study
        else:
            from foreign_people import foreign_people

            data = foreign_people(args.price, people=3 if args.quick else 6)
        keep = sorted({s.person for s in data})[:people]
        print(f"consistency price, default forest, tailored 5-fold CV, {args.price}, {len(keep)} people")
        consistency_price({p: [s for s in data if s.person == p] for p in keep}, "tailored", args)
        print(f"{time.perf_counter() - t0:.0f} s wall, {time.process_time() - c0:.0f} s CPU ({load()})")
        return 0
    if args.choose_trees:
        keep = sorted({s.person for s in study})[:people or 6]  # six people: the nested grid is slow
        print(f"nested CV for n_estimators among {TREE_CANDIDATES} (rule: fewest within {RULE_MARGIN:.1%} of the "
              "best inner score); bundled study data, tailored, {len(keep)} people")
        nested_trees({p: [s for s in study if s.person == p] for p in keep}, "tailored", args)
        syn = simulate_synthetic(60 if args.quick else 150, noise=0.1, seed=args.seed, min_objects=7, max_objects=7)
        print("synthetic (study rules, 7 objects, noise 0.1), generalized")
        nested_trees({"all": syn}, "generalized", args)
        print(f"{time.perf_counter() - t0:.0f} s wall, {time.process_time() - c0:.0f} s CPU ({load()})")
        return 0
    grid = models(with_mln=not (args.no_mln or args.quick))
    rows = run_all(grid, study, "tailored", args, people=people, source="bundled study data")
    table(rows, f"bundled study data, tailored ({'3' if people else 'all'} people)", targets)
    for noise in ((0.05,) if args.quick else (0.0, 0.1)):
        syn = simulate_synthetic(60 if args.quick else 150, noise=noise, seed=args.seed, min_objects=7,
                                 max_objects=7)
        rows = run_all(grid, syn, "generalized", args, source="synthetic")
        table(rows, f"synthetic (study rules, 7 objects, {len(syn)} scenes, noise {noise:g}), generalized", targets)
    ch = os.times()
    print(f"\n{time.perf_counter() - t0:.0f} s wall, {time.process_time() - c0 + ch.children_user:.0f} s CPU "
          f"({load()})")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
