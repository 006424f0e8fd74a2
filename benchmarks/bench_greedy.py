"""The decoders' greedy on big desks (issue 24): `python benchmarks/run.py greedy`.

An mln model (trained on 90 simulated study scenes of 7 objects) gives probabilities for one
simulated 100-object desk on a wide (8 x 6) desk, as in bench_train_scale; the default decoder
("joint") decodes it twice in this run: with the greedy's difference-constraint prefilter
(:meth:`deskorg.organize.constraints.Geometry.surely_infeasible`, the new path) and with every
consistency check an LP (``prefilter=False``, the old greedy; its LPs are today's, whose rows are
built once per pair option, so the code before both changes was slower still: 35.6 s CPU on this
desk against 9.8 s, docs/decoding.md).  Prints both decode times (wall and
CPU), the LPs each solved, and the ratio.  Targets: the same decoded relations, and the new path at
least 2x faster.  ``--quick``: a 60-object desk (the same targets).
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from targets import Targets, load, quick_args  # noqa: E402


def main(argv: list[str]) -> int:
    args = quick_args(argparse.ArgumentParser(description=__doc__.splitlines()[0]), "a 60-object desk").parse_args(argv)
    from deskorg import decode
    from deskorg.core.domain import Desk
    from deskorg.datasets.simulate import simulate_study
    from deskorg.models.mln import MLNOrganizer
    from deskorg.organize import constraints
    from deskorg.organize.decoding import pairs, study

    k = 60 if args.quick else 100
    targets = Targets()
    print(load(), flush=True)
    model = MLNOrganizer().fit(simulate_study(3, 30, 7, seed=2))
    scene = simulate_study(1, 1, k, seed=4, desk=Desk(8.0, 6.0))[0].unplaced()
    probs = model.predict_proba([scene])[0]
    lps = [0]
    real_witness = constraints.Geometry.witness

    def counted(self, *a, **kw):
        lps[0] += 1
        return real_witness(self, *a, **kw)

    constraints.Geometry.witness = counted
    runs = {}
    for name, fn in (("new", study.greedy), ("old", partial(study.greedy, prefilter=False))):
        pairs.greedy = fn  # the joint decoder's fallback
        lps[0] = 0
        t0, c0 = time.perf_counter(), time.process_time()
        res = decode(probs, scene)
        runs[name] = (time.perf_counter() - t0, time.process_time() - c0, lps[0], res)
    pairs.greedy = study.greedy
    constraints.Geometry.witness = real_witness
    (tn, cn, ln, rn), (to, co, lo, ro) = runs["new"], runs["old"]
    print(f"decode one {k}-object mln desk: old (LP only) {to:.1f} s wall / {co:.1f} s CPU, {lo:,} LPs; "
          f"new (prefilter) {tn:.1f} s wall / {cn:.1f} s CPU, {ln:,} LPs; x{co / cn:.1f} CPU", flush=True)
    targets.check("the same decoded relations", rn.relations == ro.relations)
    targets.check("new decode at least 2x faster (CPU)", co >= 2 * cn, f"x{co / cn:.1f}")
    print(load(), flush=True)
    return targets.exit_code()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
