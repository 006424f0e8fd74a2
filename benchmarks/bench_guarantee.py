"""The decoding guarantee: `python benchmarks/run.py guarantee`.

For every data set deskorg ships or generates (the bundled study, the study's
synthetic data at every noise level, and the populations of
``benchmarks/foreign_people.py`` whose habits differ from deskorg's
simulator), for forest, forest-anyk and mln, tailored and generalized, every
modality set, it runs :func:`deskorg.experiments.run.run_experiment` twice on
the same folds and seeds (so the same fitted models): once with the default
decoder, once with the study's own consistent procedure (``decode="study"``).
Per condition (means over folds) it prints the independent figure (each
classifier's argmax on its own, the study's scoring), the study decoder's and
the default's.  The guarantee (issue 20, "Decided"; docs/decoding.md, "A bound
no consistent desk can beat", says why it is not "decoded >= independent"):

* decoded accuracy >= the study decoder's - 0.5 point, and
* decoded quadrant accuracy >= the independent argmax's - 1 point,

in every condition.  Conditions that miss it are flagged ``MISS`` and counted;
a ``MISSED:`` line and exit status 1 if any did, exit status 0 only when every
condition holds.  The old comparison with the independent figure is printed
beside it (``vs ind``), not checked.

Options: ``--quick`` (modality sets V and HUV; 3 folds; 3 people; the bundled study
unless ``--data`` says otherwise), ``--data
NAME[,NAME]`` (study, synthetic, seat, weight, priority), ``--jobs N``
(default 2), ``--decode NAME`` (a decoder other than the default, for
comparison).  Full run: a few minutes per data set on two cores (twice the fits of one experiment).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from foreign_people import POPULATIONS, foreign_people  # noqa: E402
from targets import Targets, load, quick_args  # noqa: E402

from deskorg import load_study  # noqa: E402
from deskorg.core.domain import MODALITY_SETS  # noqa: E402
from deskorg.experiments.run import NOISE_LEVELS, run_experiment  # noqa: E402

MODELS = ("forest", "forest-anyk", "mln")
TOL_ACC, TOL_QUAD = 0.005, 0.01
DATA = ("study", "synthetic") + POPULATIONS


def conditions(name: str, quick: bool):
    """(label, scenes or None, protocols) for one data set."""
    if name == "study":
        return load_study(), ("tailored", "generalized")
    if name == "synthetic":
        return None, ("noise",)
    return foreign_people(name, people=3 if quick else 6), ("tailored", "generalized")


def _pooled(results) -> dict[tuple, dict]:
    return {(a["protocol"], a["noise"], a["model"], a["modalities"]): a for a in results.aggregates
            if a["person"] is None}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None, help=f"data sets, comma-separated (default {','.join(DATA)})")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--decode", default=None)
    args = quick_args(ap, "V and HUV; 3 folds; 3 people of the bundled study").parse_args()
    args.data = args.data or ("study" if args.quick else ",".join(DATA))
    targets = Targets()
    mods = ("V", "HUV") if args.quick else MODALITY_SETS
    folds = 3 if args.quick else 5
    params = {m: {"decode": args.decode} for m in MODELS} if args.decode else None
    study_params = {m: {"decode": "study"} for m in MODELS}
    print(f"guarantee: decoded >= study decoder - {100 * TOL_ACC:g} pt, decoded quadrants >= independent - "
          f"{100 * TOL_QUAD:g} pt; decoder {args.decode or 'default (joint)'}; {folds} folds; means over folds; "
          f"{load()}")
    print(f"{'data':>9} {'protocol':>11} {'p':>4} {'model':>11} {'mods':>4} | {'indep':>6} {'study':>6} "
          f"{'decoded':>7} {'vs st':>6} {'vs ind':>6} | {'q ind':>6} {'q dec':>6} {'diff':>6} |")
    misses = total = 0
    tailored_forest_huv = []
    for name in args.data.split(","):
        scenes, protocols = conditions(name, args.quick)
        t0 = time.perf_counter()
        people = 3 if args.quick and name == "study" else None
        runs = [run_experiment(scenes, protocols, MODELS, modalities=mods, folds=folds, seed=0, n_jobs=args.jobs,
                               noise_levels=NOISE_LEVELS, noise_scenes=30, people=people, model_params=p)
                for p in (params, study_params)]
        default, study = (_pooled(r) for r in runs)
        for key, a in default.items():
            s = study[key]
            d_st = a["accuracy"] - s["accuracy"]
            d_ind = a["accuracy"] - a["independent_accuracy"]
            d_q = a["quad_accuracy"] - a["independent_quad_accuracy"]
            ok = d_st >= -TOL_ACC - 1e-12 and d_q >= -TOL_QUAD - 1e-12
            total += 1
            misses += not ok
            if (a["protocol"], a["model"], a["modalities"]) == ("tailored", "forest", "HUV"):
                tailored_forest_huv.append((name, a["independent_accuracy"], s["accuracy"], a["accuracy"]))
            noise = "" if a["noise"] is None else f"{a['noise']:g}"
            print(f"{name:>9} {a['protocol']:>11} {noise:>4} {a['model']:>11} {a['modalities']:>4} | "
                  f"{a['independent_accuracy']:6.3f} {s['accuracy']:6.3f} {a['accuracy']:7.3f} {100 * d_st:+6.1f} "
                  f"{100 * d_ind:+6.1f} | {a['independent_quad_accuracy']:6.3f} {a['quad_accuracy']:6.3f} "
                  f"{100 * d_q:+6.1f} |{'' if ok else ' MISS'}", flush=True)
        skipped = {(s["model"], s["protocol"]) for s in runs[0].skipped}
        if skipped:
            print(f"  ({name}: skipped {', '.join(f'{m} {p}' for m, p in sorted(skipped))}: "
                  f"{runs[0].skipped[0]['error'][:90]})")
        print(f"  ({name}: {time.perf_counter() - t0:.0f} s)", flush=True)
    for name, ind, st, dec in tailored_forest_huv:
        print(f"tailored forest HUV on {name}: independent {ind:.3f}, study decoder {st:.3f}, decoded {dec:.3f}")
    targets.check("every condition meets the guarantee (decoded >= study decoder - 0.5 pt, decoded quadrants >= "
                  "independent - 1 pt)", misses == 0, f"{total - misses} of {total} meet it, {misses} miss it")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main())
