"""Benchmark: the full tailored grid on the bundled data (`python benchmarks/run.py evaluate`).

Target: forest and random x 7 modality sets x 11 people x 5 folds (770 fits) in under 60 s on
a 2-core machine, with joblib on every core.  Baseline measured in the same run: the same grid
serially (n_jobs=1) for every fourth person (p01, p05, p09: people differ a lot in decoding
cost), scaled to the number of people -- the serial time the parallel grid replaces.  Also prints
the accuracies per modality set, and the MLN grid's time when "mln" is registered.

The forest runs with its default decoder; ``--decode joint|study`` picks one.

The grid's CPU (fit + predict, summed over the workers, ``run_experiment``'s ``cpu_seconds``) is printed beside
its wall time: divided by the cores, it is what the grid takes on an idle machine, less process start-up.

The MLN grid is timed on --mln-people people (default 1, to keep the run short) and scaled to 11.  The load average is printed: on a shared machine
the wall times are only as good as the share of the cores the run got.

Options: --people N (fewer people; the target scales to N/11 of 60 s), --jobs N, --decode joint|study,
--mln-people N, --no-mln, --quick (2 people, the serial baseline on one, no MLN grid).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from deskorg.core.domain import MODALITY_SETS
from deskorg.datasets.study import load_study
from deskorg.experiments.run import run_experiment
from deskorg.models.registry import MODELS, make_model

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402

TARGET_S = 60.0


def _grid(scenes, models, people, n_jobs, params=None):
    t0 = time.perf_counter()
    r = run_experiment(scenes, "tailored", models, modalities=MODALITY_SETS, folds=5, seed=0, n_jobs=n_jobs, people=people,
                       model_params=params)
    return time.perf_counter() - t0, r


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--people", type=int, default=11)
    ap.add_argument("--jobs", type=int, default=-1)
    ap.add_argument("--decode", choices=("study", "joint"), default=None)
    ap.add_argument("--mln-people", type=int, default=1)
    ap.add_argument("--no-mln", action="store_true")
    args = quick_args(ap, "2 people, serial baseline on one, no MLN grid").parse_args(argv)
    if args.quick:
        args.people, args.no_mln = 2, True
    targets = Targets()
    scenes = load_study()
    models = ["forest", "random"]

    params = {"forest": {"decode": args.decode}} if args.decode else None
    decode = args.decode or make_model("forest").decode
    print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    people = sorted({s.person for s in scenes})[:args.people]
    sample = people[:1] if args.quick else people[::4]
    serial_s, _ = _grid(scenes, models, sample, 1, params)
    wall, r = _grid(scenes, models, people, args.jobs, params)
    fits = r.run["fits"]
    est_serial = serial_s * len(people) / len(sample)
    print(f"tailored grid (forest decode={decode}): {len(models)} models x {len(MODALITY_SETS)} modality sets x "
          f"{args.people} people x "
          f"5 folds = {fits} fits ({len(r.skipped)} skipped)")
    print(f"  parallel (n_jobs={args.jobs}): {wall:.1f} s")
    print(f"  baseline serial (n_jobs=1), {', '.join(sample)} x {len(people)}/{len(sample)}: {est_serial:.1f} s  "
          f"-> speed-up x{est_serial / wall:.2f}")
    target = TARGET_S * len(people) / 11
    targets.check(f"tailored grid on {len(people)} people < {target:.0f} s ({TARGET_S:.0f} s for 11)", wall < target,
                  f"{wall:.1f} s")
    fit_s = r.run["fit_seconds"]
    pred_s = sum(t["predict_seconds"] for t in r.run["timings"])
    print(f"  inside the fits: fit {fit_s:.1f} s, predict {pred_s:.1f} s wall; {r.run['cpu_seconds']:.1f} s CPU "
          f"(fit + predict, summed over workers: /{os.cpu_count()} cores = {r.run['cpu_seconds'] / os.cpu_count():.1f} s "
          f"on an idle machine); load average now {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    print("  accuracy (mean over person x fold, 95% CI):")
    for model in models:
        cells = []
        for mods in MODALITY_SETS:
            a = r.aggregate("tailored", model, mods)
            cells.append(f"{mods} {100 * a['accuracy']:.1f}%" if a else f"{mods} -")
        print(f"    {model:7s} " + "  ".join(cells))
    if "mln" in MODELS and not args.no_mln:
        wall_m, rm = _grid(scenes, ["mln"], args.mln_people, args.jobs)
        est = wall_m * 11 / args.mln_people
        print(f"load average now: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
        print(f"mln tailored grid, {args.mln_people} people: {rm.run['fits']} fits ({len(rm.skipped)} skipped) in "
              f"{wall_m:.1f} s; scaled to 11 people ~{est:.0f} s (x{est / (wall * 11 / args.people):.1f} the "
              "forest+random grid)")
        cells = []
        for mods in MODALITY_SETS:
            a = rm.aggregate("tailored", "mln", mods)
            cells.append(f"{mods} {100 * a['accuracy']:.1f}%" if a else f"{mods} -")
        print("    mln     " + "  ".join(cells))
    else:
        print("mln: not registered (or --no-mln); no MLN grid time")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
