"""The study's decoder (quadrant argmax, then each pair's most confident consistent relation) and the
greedy it generalises, which the joint search uses past its limits."""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ...core.domain import (
    DIRECTIONS,
    QUADRANTS,
    REL_INDEX,
    RELATIONS,
)
from ..constraints import OPT_IN_AB as _IN_AB
from ..constraints import OPT_IN_BA as _IN_BA
from ..constraints import OPT_NONE as _NONE
from ..constraints import Geometry, can_contain
from .scores import (
    DecodeResult,
    Scores,
    make_result,
    star_ok,
)

# --- the study's procedure, and the greedy it generalises ------------------------------

def greedy(geo: Geometry, quad: Mapping[str, int],
            queue: Sequence[tuple[tuple[str, str], list[tuple[str, str]]]],
            *, members: Sequence[str] | None = None, prefilter: bool = True
            ) -> tuple[dict[tuple[str, str], tuple[str, str]], int]:
    """Decide the pairs of ``queue`` in order, each to its first option consistent with those before.

    ``members`` (default: all objects, in id order) are the objects concerned;
    their pairs not in ``queue`` are NONE (different quadrants).  Consistency is
    exact: an option is accepted when the current witness placement already
    satisfies it, else when an LP finds a placement satisfying it together
    with everything accepted.  Returns the pair options and how many pairs got
    no consistent option (left NONE).  ``prefilter`` first rejects an option whose implied difference
    constraints have a negative cycle (:meth:`Geometry.surely_infeasible`, a proof the LP is infeasible),
    which changes no verdict, only how many LPs are solved; ``False`` asks the LP every time.
    """
    ids = tuple(geo.ids if members is None else members)
    pairs: dict[tuple[str, str], tuple[str, str]] = {}
    inside: dict[str, str] = {}
    holds: dict[str, int] = {}
    queued = {p for p, _ in queue}
    for n, a in enumerate(ids):
        for b in ids[n + 1:]:
            if (a, b) not in queued:
                pairs[(a, b)] = _NONE
    pos = None
    unresolved = 0
    for (a, b), options in queue:
        for opt in options:
            if opt == _NONE:
                continue
            if opt in (_IN_AB, _IN_BA):
                inner, outer = (a, b) if opt == _IN_AB else (b, a)
                if not (star_ok(inside, holds, inner, outer=outer)
                        and can_contain(geo.objects[inner], geo.objects[outer])):
                    continue
            if pos is not None and geo.holds(pos, a, b, opt, ids, inside):
                break
            trial = dict(pairs)
            trial[(a, b)] = opt
            trial = {p: o for p, o in trial.items() if o != _NONE}
            if prefilter and geo.surely_infeasible(quad, trial, ids):
                continue
            w = geo.witness(quad, trial, ids)
            if w is not None:
                pos = w
                break
        else:
            opt = _NONE
            unresolved += 1
        pairs[(a, b)] = opt
        if opt in (_IN_AB, _IN_BA):
            inner, outer = (a, b) if opt == _IN_AB else (b, a)
            inside[inner] = outer
            holds[outer] = holds.get(outer, 0) + 1
    return pairs, unresolved


def option_for(rel: str, forward: bool) -> tuple[str, str]:
    """The pair option meaning ``rel`` (a direction or IN) for (a, b) (``forward``) or for (b, a)."""
    if rel in DIRECTIONS:
        opp = DIRECTIONS[(DIRECTIONS.index(rel) + 4) % 8]
        return (rel, opp) if forward else (opp, rel)
    return _IN_AB if forward else _IN_BA


#: confidences closer than this (relative to the larger) count as tied in the study decoder's order.  A learned
#: model's probabilities are only as exact as its fit: an MLN fit to a gradient of 1e-6 gives a pair (a, b) and
#: its converse (b, a), equally confident in theory, confidences a few 1e-7 apart whose sign changed with the
#: platform and scipy release, and with it the order the greedy decided pairs in (issue 29's power flake)
TIE_RTOL = 1e-4


def tie_order(cands: Sequence[tuple]) -> list[tuple]:
    """``cands`` (confidence, then sort keys ...) most confident first, confidences within :data:`TIE_RTOL`
    of the one before counted as tied and ordered by the rest of the tuple (exact ties as a plain sort)."""
    ranked = sorted(cands, key=lambda c: -c[0])
    out, run = [], []
    for c in ranked:
        if run and run[-1][0] - c[0] > TIE_RTOL * run[-1][0]:
            out += sorted(run, key=lambda c: c[1:])
            run = []
        run.append(c)
    return out + sorted(run, key=lambda c: c[1:])


def decode_study(sc: Scores, geo: Geometry) -> DecodeResult:
    ids = sc.ids
    idx = {i: n for n, i in enumerate(ids)}
    quad = dict(sc.raw_quad)
    # every ordered pair in one quadrant proposes its argmax; most confident first (ties: id order)
    cands = []
    for (a, b), r in sc.raw_rel.items():
        if quad[a] == quad[b]:
            cands.append((float(sc.pd[idx[a], idx[b], REL_INDEX[r]]), idx[a], idx[b], a, b))
    queue = []
    seen = set()
    for _, _, _, a, b in tie_order(cands):
        key = (a, b) if idx[a] < idx[b] else (b, a)
        if key in seen:
            continue  # the pair's converse was decided by a more confident proposal
        seen.add(key)
        forward = key == (a, b)
        order = np.argsort(-sc.pd[idx[a], idx[b]], kind="stable")
        # NONE is no relation two objects in one quadrant can have; read as "the other one is IN this
        # one" (its converse), it put objects into containers the model gave no probability of IN
        queue.append((key, [option_for(RELATIONS[int(r)], forward) for r in order if RELATIONS[int(r)] != "NONE"]))
    # quadrants do not interact: one greedy (and smaller LPs) per quadrant
    pairs = {p: _NONE for p in sc.options}
    unresolved = 0
    for q in QUADRANTS:
        members = [i for i in ids if quad[i] == q]
        if len(members) >= 2:
            got, unres = greedy(geo, quad, [(p, o) for p, o in queue if quad[p[0]] == q], members=members)
            pairs.update(got)
            unresolved += unres
    return make_result(sc, quad, pairs, unresolved=unresolved, exact=False, method="study")

