"""Benchmark: the simulated data beside the paper (`python benchmarks/run.py simulate`).

Prints, next to the paper's figures:

1. the noise protocol on synthetic data (``--rules study``, the default; and the earlier
   ``lexicographic`` rules for contrast): MLN, forest-anyk and random at HUV, 5-fold, per
   stochasticity p.  Paper: MLN 99% at p = 0, dropping sharply with p (its figure has no numbers).
2. the tailored grid on the bundled data set (``--population study``, 11 x 30 x 7): forest at
   U, V, HV, HUV and the MLN at U, HU, with Welch's t-tests V -> HV, HV -> HUV (forest) and
   U -> HU (MLN).  Paper: forest V 83%, HV 92%, HUV 95-98%, U 55%; t = 16.9, 27.4; MLN t = 11.9.
3. the README's ``deskorg power`` example, timed against its 5-minute target (``--no-power``
   skips it).  Baseline in the same run: one simulated study evaluated serially, scaled to the
   example's number of studies and divided by the worker count -- the time a perfect split of
   the work would take.

Simulated data shows what the population assumes (docs/simulate.md): these figures check the
generators, they are no evidence for the paper.  Options: --no-power, --jobs N, --quick (the noise
protocol on the study rules alone, the tailored forest V and HV on 3 people, and a power run of 2
simulations at 3 participants against the 5-minute target scaled by its share of the example's
fits).  A missed target prints ``MISSED:`` and exits 1.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from deskorg.datasets.simulate import simulate_synthetic
from deskorg.datasets.study import load_study
from deskorg.experiments.power import power_analysis
from deskorg.experiments.run import NOISE_LEVELS, run_experiment

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402

POWER_TARGET_S = 300.0
#: the README example: deskorg power --population study --participants 3,6,11,20 --scenes 30 --objects 7
#: --model forest --compare V:HV,HV:HUV --simulations 10 --alpha 0.05 --seed 0
POWER_EXAMPLE = dict(population="study", participants=[3, 6, 11, 20], scenes=30, objects=7, model="forest",
                     comparisons="V:HV,HV:HUV", simulations=10, alpha=0.05, seed=0)
PAPER_NOISE = {0.0: "99%"}
PAPER_TAILORED = {("forest", "U"): "55%", ("forest", "V"): "83%", ("forest", "HV"): "92%",
                  ("forest", "HUV"): "95-98%"}
PAPER_T = {"forest V -> forest HV": "t = 16.9", "forest HV -> forest HUV": "t = 27.4",
           "mln U -> mln HU": "t = 11.9"}


def _noise(jobs: int, quick: bool) -> None:
    models = ("mln", "random") if quick else ("mln", "forest-anyk", "random")
    study = run_experiment(None, "noise", models, modalities="HUV", folds=5, seed=0, n_jobs=jobs)
    # the lexicographic rules, corrupted by the protocol itself at each level
    lex = None if quick else run_experiment(simulate_synthetic(30, seed=0, rules="lexicographic"), "noise", models,
                                            modalities="HUV", folds=5, seed=0, n_jobs=jobs)
    print("noise protocol, HUV, 5-fold, 30 synthetic scenes per level")
    print(f"  {'p':>5}  {'paper MLN':>9}  " + "  ".join(f"{m + ' (study)':>19}" for m in models)
          + f"  {'mln (lexicographic)':>19}")
    for p in NOISE_LEVELS:
        row = [study.aggregate("noise", m, "HUV", noise=float(p))["accuracy"] for m in models]
        lx = f"{lex.aggregate('noise', 'mln', 'HUV', noise=float(p))['accuracy']:>19.1%}" if lex else f"{'-':>19}"
        print(f"  {p:>5g}  {PAPER_NOISE.get(float(p), 'drops'):>9}  " + "  ".join(f"{a:>19.1%}" for a in row)
              + f"  {lx}")


def _tailored(jobs: int, quick: bool) -> None:
    scenes = load_study()
    comps = [("forest:V", "forest:HV"), ("forest:HV", "forest:HUV"), ("forest:U", "forest:HUV"),
             ("mln:U", "mln:HU")]
    fmods = ("V", "HV") if quick else ("U", "V", "HV", "HUV")
    people = 3 if quick else None
    r = run_experiment(scenes, "tailored", ("forest",), modalities=fmods, folds=5, seed=0, n_jobs=jobs,
                       comparisons=comps[:1] if quick else comps[:3], people=people)
    runs = [(r, "forest", fmods)]
    if not quick:
        m = run_experiment(scenes, "tailored", ("mln",), modalities=("U", "HU"), folds=5, seed=0, n_jobs=jobs,
                           comparisons=comps[3:])
        runs.append((m, "mln", ("U", "HU")))
    print(f"tailored, bundled data (population study, {people or 11} x 30 x 7), 5-fold")
    for res, model, mods in runs:
        for mod in mods:
            a = res.aggregate("tailored", model, mod)
            print(f"  {model:<6} {mod:<4} {a['accuracy']:6.1%}   paper {PAPER_TAILORED.get((model, mod), '-')}")
    for t in [t for res, _, _ in runs for t in res.tests]:
        print(f"  {t['label']:<26} gain {t['mean_b'] - t['mean_a']:+6.1%}  t = {t['t']:5.2f}  p = {t['p']:.2g}"
              f"   paper {PAPER_T.get(t['label'], '-')}")


def _power(jobs: int, quick: bool, targets: Targets) -> None:
    example = dict(POWER_EXAMPLE, simulations=2, participants=[3]) if quick else POWER_EXAMPLE
    # the example's share of the README example's fits (simulations x the largest participant count; the
    # smaller counts are drawn from the largest's folds): the target scales by it
    share = (example["simulations"] * max(example["participants"])
             / (POWER_EXAMPLE["simulations"] * max(POWER_EXAMPLE["participants"])))
    baseline = dict(example, simulations=1)
    t0 = time.perf_counter()
    power_analysis(**baseline, n_jobs=1)
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = power_analysis(**example, n_jobs=jobs)
    wall = time.perf_counter() - t0
    workers = os.cpu_count() if jobs == -1 else jobs
    ideal = one * example["simulations"] / workers
    limit = POWER_TARGET_S * share
    print(f"deskorg power {'(quick: a share of the README example) ' if quick else 'README example '}"
          f"({example['simulations']} simulations, {res['run']['fits']} fits, "
          f"3-fold): {wall:.1f} s on {workers} workers; {limit / wall:.2f}x headroom; "
          f"baseline (1 study serially x {example['simulations']} / {workers} workers) {ideal:.1f} s, "
          f"ratio {wall / ideal:.2f}")
    targets.check(f"power run < {limit:.0f} s ({100 * share:.1f}% of the README example's {POWER_TARGET_S:.0f} s)",
                  wall < limit, f"{wall:.1f} s")
    for row in res["rows"]:
        ci = row["gain_ci95"]
        print(f"  {row['participants']:>3} participants  {row['comparison']:<7} power {row['power']:.2f}  "
              f"mean gain {row['mean_gain']:+.1%} [{ci[0]:+.1%}, {ci[1]:+.1%}]")


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=-1)
    ap.add_argument("--no-power", action="store_true")
    args = quick_args(ap, "fewer models, people and simulations").parse_args(argv)
    targets = Targets()
    print(f"load average before: {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    print("simulated data shows what the population assumes; these figures are no evidence for the paper")
    _noise(args.jobs, args.quick)
    _tailored(args.jobs, args.quick)
    if not args.no_power:
        _power(args.jobs, args.quick, targets)
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
