"""How the joint decoder's quadrant budget was chosen: `python benchmarks/run.py slack`.

``QUAD_SLACK`` (:mod:`deskorg.organize.decoding`) bounds the expected quadrant
score per object the default decoder may give away for relations.  This sweep
trains forest and mln (modality sets V and HUV; tailored and generalized; 3
people, 3 folds, seed 0) on the bundled study and on the three populations of
``benchmarks/foreign_people.py``, and decodes the *same* probabilities with the
study's procedure and with the joint decoder at budgets 0, 0.02, 0.05, 0.1 and
unlimited.  Per condition it prints combined / quadrant accuracy; then, per
budget, how many conditions meet the guarantee of ``bench_guarantee.py``
(decoded >= the study decoder - 0.5 point and quadrants >= independent - 1 point),
the mean difference from the independent scoring and the worst, and how the
default compares with the study's procedure (the simple consistent reference), and
how many objects each decoder put IN a container against the truth, and which
pairs the default changed against the argmax (and who was right).  The exit
status is 1 if some budget meets the guarantee in more conditions than the
default (a ``MISSED:`` line).  ``--data study,seat`` limits the data sets.  About 10 minutes on two
busy cores; ``--quick``: the bundled study alone, the forest at HUV.

``--development``: the fresh development data the budget 0.01 was judged on (stop 37; docs/decoding.md, "The
default budget is 0"): people no benchmark or earlier choice used, from deskorg's simulator (populations
utility-first and vision-only; issue 20 used "study") and the three foreign populations, all at data seed
:data:`DEV_SEED`, 3 people each; the forest at every modality set; budgets 0, 0.01 and 0.02; each condition's
misses named.  About 8 minutes on two busy cores.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from foreign_people import POPULATIONS, foreign_people  # noqa: E402
from targets import Targets, quick_args  # noqa: E402

from deskorg import load_study  # noqa: E402
from deskorg.core.domain import MODALITY_SETS  # noqa: E402
from deskorg.core.metrics import score_scenes  # noqa: E402
from deskorg.datasets.simulate import simulate_study  # noqa: E402
from deskorg.models.registry import make_model  # noqa: E402
from deskorg.organize.decoding import QUAD_SLACK, argmax_relations, decode  # noqa: E402

SLACKS = (0.0, 0.02, 0.05, 0.1, math.inf)
#: --development: its budgets, and the seed of its data (used by no other benchmark or choice)
DEV_SLACKS, DEV_SEED = (0.0, 0.01, 0.02), 404
TOL_ACC, TOL_QUAD = 0.005, 0.01
FOLDS, PEOPLE = 3, 3


def groups(scenes, protocol):
    persons = sorted({s.person for s in scenes})[:PEOPLE]
    if protocol == "generalized":
        return [[s for s in scenes if s.person in persons]]
    return [[s for s in scenes if s.person == p] for p in persons]


def folds(n: int):
    """Contiguous folds of a seeded permutation (the same split for every decoder)."""
    order = np.random.default_rng(0).permutation(n)
    return [(np.setdiff1d(order, part), part) for part in np.array_split(order, FOLDS)]


def labels(slacks) -> list[str]:
    """The decoders compared, in print order."""
    return ["study"] + [f"joint {s:g}" for s in slacks]


def development_data() -> dict[str, list]:
    """--development's data sets: fresh people of five populations (3 x 30 scenes x 7 objects each)."""
    data = {f"sim-{p}": simulate_study(3, 30, 7, seed=DEV_SEED, population=p) for p in ("utility-first", "vision-only")}
    data.update({p: foreign_people(p, people=PEOPLE, seed=DEV_SEED) for p in POPULATIONS})
    return data


def condition(scenes, protocol, model, mods, slacks=SLACKS):
    """{decoder label: Tally} and the independent Tally, every decoder on the same probabilities."""
    preds = {lab: [] for lab in labels(slacks)}
    ind, truth = [], []
    for g in groups(scenes, protocol):
        for train, test in folds(len(g)):
            fitted = make_model(model, modalities=mods, random_state=0).fit([g[i] for i in train])
            blind = [g[i].unplaced() for i in test]
            probs = fitted.predict_proba(blind)
            truth += [g[i] for i in test]
            ind += [argmax_relations(p) for p in probs]
            preds["study"] += [decode(p, s, "study").relations for p, s in zip(probs, blind)]
            for slack in slacks:
                preds[f"joint {slack:g}"] += [decode(p, s, "joint", quad_slack=slack).relations
                                              for p, s in zip(probs, blind)]
    changed = _changes(truth, ind, preds[f"joint {QUAD_SLACK:g}"])
    ins = {lab: _count_in(p) for lab, p in preds.items()}
    ins["truth"] = _count_in([s.relations for s in truth])
    return {lab: score_scenes(truth, p) for lab, p in preds.items()}, score_scenes(truth, ind), ins, changed


def _changes(truth, independent, decoded) -> Counter:
    """The counted pairs whose decoded relation differs from the argmax's, by kind and by who was right.

    Kind "NONE in one quadrant": the argmax called the pair NONE but put both objects in one quadrant,
    which no desk can do, so the decoder had to give the pair a direction (or move an object).
    """
    out: Counter = Counter()
    for t, a, d in zip(truth, independent, decoded):
        ids = t.ids
        for n, x in enumerate(ids):
            for y in ids[n + 1:]:
                av, dv, tv = a.dir[(x, y)], d.dir[(x, y)], t.relations.dir[(x, y)]
                if av == dv:
                    continue
                kind = "NONE in one quadrant" if av == "NONE" and a.quad[x] == a.quad[y] else "other"
                who = "argmax right" if av == tv else "decoded right" if dv == tv else "both wrong"
                out[kind, who] += 1
    return out


def _count_in(relations) -> int:
    """How many objects these scenes put IN a container."""
    return sum(r == "IN" for rel in relations for r in rel.dir.values())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None,
                    help="data sets, comma-separated: study, " + ", ".join(POPULATIONS) + " (default all)")
    ap.add_argument("--development", action="store_true",
                    help=f"the fresh development data (seed {DEV_SEED}), the forest at every modality set, budgets "
                         + ", ".join(f"{s:g}" for s in DEV_SLACKS))
    args = quick_args(ap, "the bundled study alone, the forest at HUV").parse_args()
    if args.development and (args.data or args.quick):
        ap.error("--development runs its own data sets: without --data or --quick")
    names = (args.data or ("study" if args.quick else ",".join(("study",) + POPULATIONS))).split(",")
    models, modsets = (("forest",), ("HUV",)) if args.quick else (("forest", "mln"), ("V", "HUV"))
    unknown = set(names) - {"study", *POPULATIONS}
    if unknown:
        ap.error(f"unknown data set(s) {', '.join(sorted(unknown))}; expected study, {', '.join(POPULATIONS)}")
    slacks = SLACKS
    if args.development:
        data, models, modsets, slacks = development_data(), ("forest",), MODALITY_SETS, DEV_SLACKS
    else:
        data = {n: load_study() if n == "study" else foreign_people(n, people=PEOPLE) for n in names}
    labs = labels(slacks)
    default = f"joint {QUAD_SLACK:g}"
    print(f"combined/quadrant accuracy; {FOLDS} folds, {PEOPLE} people; the default budget is {QUAD_SLACK:g}")
    print(f"{'data':>17} {'protocol':>11} {'model':>6} {'mods':>4} | {'independent':>11} | "
          + " | ".join(f"{lab:>11}" for lab in labs))
    rows = []
    contained: dict[str, int] = {}  # objects put IN a container, per decoder and in the truth
    changes: Counter = Counter()  # what the default changed against the argmax
    t0, c0 = time.perf_counter(), time.process_time()
    for name, scenes in data.items():
        for protocol in ("tailored", "generalized"):
            for model in models:
                for mods in modsets:
                    got, ind, ins, changed = condition(scenes, protocol, model, mods, slacks)
                    changes.update(changed)
                    rows.append((got, ind, f"{name} {protocol} {model} {mods}"))
                    for lab, n in ins.items():
                        contained[lab] = contained.get(lab, 0) + n
                    print(f"{name:>17} {protocol:>11} {model:>6} {mods:>4} | {ind.accuracy:.3f}/{ind.quad_accuracy:.3f} | "
                          + " | ".join(f"{got[lab].accuracy:.3f}/{got[lab].quad_accuracy:.3f}" for lab in labs),
                          flush=True)
    print(f"\n({time.perf_counter() - t0:.0f} s wall, {time.process_time() - c0:.0f} s CPU)")
    print(f"{'decoder':>11} | {'meet':>9} | {'mean diff':>9} {'quad diff':>9} {'worst':>6}  (points vs independent)")
    meets = {}
    misses = {}
    for lab in labs:
        d = [100 * (g[lab].accuracy - i.accuracy) for g, i, _ in rows]
        dq = [100 * (g[lab].quad_accuracy - i.quad_accuracy) for g, i, _ in rows]
        d_st = [100 * (g[lab].accuracy - g["study"].accuracy) for g, _, _ in rows]
        # the guarantee as decided (issue 20; bench_guarantee.py): against the study decoder, quadrants
        # against the argmax
        ok = [a >= -100 * TOL_ACC - 1e-9 and q >= -100 * TOL_QUAD - 1e-9 for a, q in zip(d_st, dq)]
        meets[lab] = sum(ok)
        misses[lab] = [f"{row[2]} ({a:+.1f} vs study, {q:+.1f} quadrants)"
                       for row, a, q, good in zip(rows, d_st, dq, ok) if not good]
        print(f"{lab:>11} | {meets[lab]:>3} of {len(rows):<2} | {sum(d) / len(d):+9.2f} {sum(dq) / len(dq):+9.2f} "
              f"{min(d):+6.1f}{'  <- default' if lab == default else ''}")
    for lab in labs[1:]:
        print(f"{lab} misses the guarantee in: {'; '.join(misses[lab]) or 'none'}")
    # the simple *consistent* reference: the study's own procedure, which also returns a desk
    vs_study = [100 * (g[default].accuracy - g["study"].accuracy) for g, _, _ in rows]
    print(f"default vs the study's procedure: >= study - {100 * TOL_ACC:g} point in "
          f"{sum(v >= -100 * TOL_ACC - 1e-9 for v in vs_study)} of {len(rows)} conditions "
          f"(mean {sum(vs_study) / len(vs_study):+.2f}, worst {min(vs_study):+.1f} points)")
    print("objects put IN a container, all test desks: "
          + ", ".join(f"{lab} {n}" for lab, n in contained.items()))
    for kind in ("NONE in one quadrant", "other"):
        n = sum(v for (k, _), v in changes.items() if k == kind)
        print(f"pairs the default changed against the argmax, {kind}: {n} (argmax right "
              f"{changes[kind, 'argmax right']}, decoded right {changes[kind, 'decoded right']}, "
              f"both wrong {changes[kind, 'both wrong']})")
    best = max(meets[lab] for lab in labs[1:])  # the budgets; the study decoder meets it by definition
    print(f"default {default}: meets the guarantee in {meets.get(default, 0)} conditions; the best budget here: {best}")
    targets = Targets()
    targets.check(f"no budget meets the guarantee in more conditions than the default {default}",
                  meets.get(default, 0) >= best, f"default {meets.get(default, 0)}, best {best}")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main())
