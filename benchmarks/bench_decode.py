"""Decode + layout latency and conflict handling: `python benchmarks/run.py decode`.

For K = 7, 15, 30 it simulates study-shaped scenes, blurs their true relations
into noisy probabilities (one-hot truth mixed with Dirichlet noise, so that
argmaxes flip and conflict), decodes them with "study", "joint" (the default,
expected score) and "joint-logprob", lays the
result out, and prints per method: decode and layout latency (mean / max),
conflicts met / resolved, layout failures, and relation accuracy against the
truth, and the mean expected score of the metric under the probabilities
(``DecodeResult.expected``, what the default maximises); then joint/study
latency ratios measured in the same run.  ``cpu ms`` is this process's CPU
time for decode + layout: on a machine shared with other work the wall-clock
figures grow with the load, the CPU figures much less.
A last block does the same on real model output: the study's forest trained on
ten bundled participants, decoding the eleventh's desks (accuracy there is the
model's, not the decoder's).  Targets (docs/decoding.md), for the default
"joint": no layout failure, decode + layout under 50 ms per scene on average for K = 7, under 2 s
on *every* K = 30 scene (the worst is checked, not the mean); the other
decoders' layout failures are printed, not targets.  Runs in about a minute; ``--quick`` (5, 2 and 1 scenes of
K = 7, 15, 30; 5 forest desks) checks the same targets in a few seconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from deskorg import decode, layout, simulate_study
from deskorg.core.domain import RELATIONS, Desk, RelationProbs
from deskorg.errors import LayoutError

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, quick_args  # noqa: E402

NOISE = 0.65
CASES = ((7, 20, Desk(1.6, 0.9)), (15, 6, Desk(1.6, 0.9)), (30, 4, Desk(2.0, 1.2)))
QUICK_CASES = ((7, 5, Desk(1.6, 0.9)), (15, 2, Desk(1.6, 0.9)), (30, 1, Desk(2.0, 1.2)))
TARGET_MS = {7: 50.0, 30: 2000.0}
WORST = {30}  # sizes whose target holds for the slowest scene, not the mean
METHODS = ("study", "joint", "joint-logprob")


def noisy_probs(scene, rng) -> RelationProbs:
    ids = scene.ids
    k = len(ids)
    one_hot = RelationProbs.from_relations(ids, scene.relations)
    q, d = one_hot.quad, one_hot.dir
    q = (1 - NOISE) * q + NOISE * rng.dirichlet(np.full(4, 0.3), size=k)
    d = (1 - NOISE) * d + NOISE * rng.dirichlet(np.full(len(RELATIONS), 0.3), size=(k, k))
    return RelationProbs(ids, q, d)


def forest_case(n: int = 20):
    """Real model output: the study's forest trained on ten bundled participants, on the eleventh's desks."""
    from deskorg import load_study
    from deskorg.models import ForestOrganizer
    study = load_study()
    held = sorted({s.person for s in study})[-1]
    model = ForestOrganizer(random_state=0).fit([s for s in study if s.person != held])
    scenes = [s for s in study if s.person == held][:n]
    return scenes, model.predict_proba(scenes)


def main(argv: list[str]) -> int:
    args = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]),
                      "5 / 2 / 1 scenes of K = 7 / 15 / 30, 5 forest desks").parse_args(argv)
    targets = Targets()
    print(f"noise {NOISE}; times are wall-clock on this machine; latency = decode + layout per scene")
    print(f"{'K':>3} {'method':>13} {'scenes':>6} {'decode ms':>16} {'layout ms':>14} {'total ms':>9} "
          f"{'cpu ms':>7} {'conflicts':>9} {'resolved':>8} {'optimal':>7} {'lay.fail':>8} {'rel.acc':>7} "
          f"{'expected':>8}")
    for k, n, desk in (QUICK_CASES if args.quick else CASES) + ((7, "forest", None),):
        if n == "forest":
            print("  K=7 forest: probabilities from the study's forest on a held-out bundled participant")
            scenes, probs = forest_case(5 if args.quick else 20)
            n = len(scenes)
        else:
            scenes = simulate_study(participants=1, scenes=n, objects=k, seed=100 + k, desk=desk)
            rng = np.random.default_rng(k)
            probs = [noisy_probs(s, rng) for s in scenes]
        inputs = [s.unplaced() for s in scenes]
        decode(probs[0], inputs[0], "joint")  # warm-up (imports, HiGHS)
        totals = {}
        worst = {}
        for method in METHODS:
            dec, lay, conf, res, fails, acc, opt, exp, cpu = [], [], 0, 0, 0, [], 0, [], []
            for s, p, x in zip(scenes, probs, inputs):
                c0 = time.process_time()
                t0 = time.perf_counter()
                out = decode(p, x, method)
                t1 = time.perf_counter()
                try:
                    layout(x, out.relations)
                except LayoutError:
                    fails += 1
                t2 = time.perf_counter()
                cpu.append(time.process_time() - c0)
                exp.append(out.expected)
                dec.append(t1 - t0)
                lay.append(t2 - t1)
                conf += out.conflicts
                res += out.resolved
                opt += out.optimal
                acc.append(np.mean([out.relations.dir[kk] == v for kk, v in s.relations.dir.items()]))
            total = 1000 * (np.mean(dec) + np.mean(lay))
            totals[method] = total
            worst[method] = 1000 * max(d + la for d, la in zip(dec, lay))
            print(f"{k:>3} {method:>13} {n:>6} {1000 * np.mean(dec):>8.1f} / {1000 * max(dec):>5.0f} "
                  f"{1000 * np.mean(lay):>6.1f} / {1000 * max(lay):>5.0f} {total:>9.1f} {1000 * np.mean(cpu):>7.1f} "
                  f"{conf:>9} {res:>8} {opt:>7} {fails:>8} {np.mean(acc):>7.3f} {np.mean(exp):>8.3f}")
            if method == "joint":
                failed = fails
        target = TARGET_MS.get(k)
        got = worst["joint"] if k in WORST else totals["joint"]
        print(f"    K={k}: joint/study latency ratio {totals['joint'] / totals['study']:.2f}, "
              f"joint-logprob/study {totals['joint-logprob'] / totals['study']:.2f}; worst joint scene "
              f"{worst['joint']:.0f} ms")
        targets.check(f"K={k} joint (the default): no layout failure", failed == 0, f"{failed} of {n} failed")
        if target is not None:
            targets.check(f"K={k} joint decode + layout < {target:g} ms ({'worst scene' if k in WORST else 'mean'})",
                          got < target, f"{got:.0f} ms")
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
