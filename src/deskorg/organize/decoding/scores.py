"""What the decoders share: their settings, the result type, the objective's terms (:class:`Scores`),
the checks and the consistency test.  The package docstring (:mod:`deskorg.organize.decoding`) says what
the decoders do."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ...core.domain import (
    QUADRANTS,
    REL_INDEX,
    RELATIONS,
    RelationProbs,
    Relations,
    Scene,
)
from ...errors import InputError
from ..constraints import DIR_OPTIONS as _DIR_OPTIONS
from ..constraints import OPT_IN_AB as _IN_AB
from ..constraints import OPT_IN_BA as _IN_BA
from ..constraints import OPT_NONE as _NONE
from ..constraints import Geometry, can_contain, relation_problems

#: the decoders :func:`decode` accepts
DECODERS: tuple[str, ...] = ("joint", "study", "joint-logprob")
#: the joint decoder's objectives: ``"joint"`` maximises the expected score of the study's metric,
#: ``"joint-logprob"`` the summed log-probability
OBJECTIVES: Mapping[str, str] = {"joint": "expected", "joint-logprob": "logprob"}
#: the expected quadrant score per object the "joint" decoder may give away for relations (a budget on
#: sum_i [max_q P(quad_i = q) - P(quad_i = chosen)]) when :func:`decode` is not told: 0, exactly the argmax
#: quadrants (ties included, :data:`TIE_COST`), the study decoder's own, so that the decoded quadrants are
#: never below the argmax's and the expected score never below the study decoder's (same quadrants, the
#: best relations for them).  A larger budget lets relation terms pull objects across quadrant lines:
#: right where the relation probabilities are well calibrated against the quadrant ones, wrong where they
#: are not (the fixed 0.02 of issue 12 lost 1.1-2.2 points of quadrants and up to 1.5 points of combined
#: accuracy against the study decoder in 9 of 28 `bench_guarantee --quick` conditions).  Models take it as
#: their ``quad_slack`` hyper-parameter; docs/decoding.md, "The quadrant budget", says how 0 was chosen.
QUAD_SLACK = 0.0
#: what a quadrant tied with the argmax costs against that budget: 0 budget keeps exactly the argmax
#: quadrants (ties to the first label, as the argmax breaks them), a positive one allows ties
TIE_COST = 1e-9
#: probabilities are floored here before taking logs (forests may give exact zeros)
PROB_FLOOR = 1e-6
#: weight of the converse direction P(b, a, r_ba) in the expected-score objective: only a tie-breaker
#: (the metric counts (a, b) alone), small enough to cost at most 0.001 expected groundings per pair
CONVERSE_TIE = 1e-3
#: work budget of one joint decode: geometry-MILP rounds of the cutting-plane loops, summed over the
#: quadrants.  A count, not a clock, so that the same input gives the same answer on any machine under
#: any load.  15 rather than 30 halved the study grid's time (64 -> 39 s) for at most 0.2 points of
#: accuracy: the rounds past 15 are spent on a few packing-hard quadrants that rarely improve.
MAX_CUT_ROUNDS = 15
#: branch-and-bound nodes HiGHS may spend on one geometry MILP: the rounds above count MILPs, this bounds
#: each one, so that the whole decode is bounded by counts (the expected-score objective's near-equal
#: option scores made single MILPs run into the wall-clock net below at K = 30 without it)
MILP_NODES = 500
#: wall-clock safety net (seconds) for pathological inputs; only past it do results depend on speed
JOINT_TIME_LIMIT = 20.0
#: node budget of the joint decoder's branch and bound over quadrant assignments
MAX_NODES = 200_000
#: the most option combinations the exact enumeration of one quadrant's pairs may hold at once; past it
#: the quadrant goes to the geometry MILP (a count, so the choice does not depend on the machine)
ENUM_MAX_COMBOS = 20_000
#: the enumeration's first score gap (expected groundings or nats below the pairs' best options); it
#: grows by half until a realisable combination is found or the combinations overflow
ENUM_START_GAP = 0.1
#: the largest geometry MILP (binaries = pair options of one quadrant, 9-10 per pair) the exact search
#: solves: five objects; a bigger quadrant the enumeration could not settle is decided by the greedy,
#: then the row packing, and is not proven optimal.  HiGHS spent 2-8 s per MILP on 10-12-object
#: quadrants, and up to 0.3 s on six objects, where the greedy's scenes scored the same in bench_decode
#: (K = 7: mean 36 vs 56 ms CPU, same mean expected score, before containment was scored by P(IN))
MILP_MAX_OPTIONS = 100
#: the rounds (of MAX_CUT_ROUNDS) such a greedy spends, so that the outer search still tries a few
#: other quadrant assignments (bench_decode, K = 30: mean expected score 161.97 with 3 rounds, worst
#: scene 1.46 s CPU; 5 rounds: 161.54, 0.86 s; stopping the search at the first greedy: 159.62)
CAP_ROUNDS = 5

#: +1 when a direction puts its subject east of the reference, -1 west, 0 neither
EASTWARD = {"E": 1, "NE": 1, "SE": 1, "W": -1, "NW": -1, "SW": -1}


@dataclass(frozen=True)
class DecodeResult:
    """A decoded scene: complete, consistent ``relations``; ``conflicts``: how many of the raw
    argmax predictions (object quadrants and unordered-pair relations) had to change;
    ``resolved``: how many of those now hold a consistent value (the rest were left NONE);
    ``score``: the decoded scene's summed log-probability; ``expected``: the expected number of
    the metric's groundings (quadrants, pairs in id order) it gets right under the model's
    probabilities; ``method``: the decoder used; ``optimal``: whether a joint decoder proved
    ``relations`` the best realisable scene for its objective (False when it ran out of its work
    budget or met a quadrant too big to search exactly, and always False for "study")."""

    relations: Relations
    conflicts: int
    resolved: int
    method: str
    score: float
    optimal: bool = False
    expected: float = float("nan")


# --- checks -----------------------------------------------------------------------------

def check_probs(probs: RelationProbs, scene: Scene, method: str) -> None:
    if method not in DECODERS:
        raise InputError(f"decode method {method!r} is not known; expected one of {', '.join(DECODERS)}")
    if tuple(probs.ids) != tuple(scene.ids):
        raise InputError(f"scene {scene.scene}: probabilities are for objects {', '.join(probs.ids)} but the scene "
                         f"has {', '.join(scene.ids)}; rows must follow scene.ids")
    for name, arr in (("quad", probs.quad), ("dir", probs.dir)):
        a = np.asarray(arr, dtype=float)
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise InputError(f"scene {scene.scene}: {name} probabilities must be finite and non-negative")


def star_ok(inside: Mapping[str, str], holds: Mapping[str, int], inner: str, *, outer: str) -> bool:
    """Whether adding ``inner IN outer`` keeps IN a set of stars (one container each, no chains)."""
    return inner not in inside and inner not in holds and outer not in inside


def to_relations(ids: Sequence[str], quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]]
                  ) -> Relations:
    rel: dict[tuple[str, str], str] = {}
    for (a, b), (rab, rba) in pairs.items():
        rel[(a, b)], rel[(b, a)] = rab, rba
    ordered = {(a, b): rel[(a, b)] for a in ids for b in ids if a != b}
    return Relations(quad={i: int(quad[i]) for i in ids}, dir=ordered)


def realisable(scene: Scene, relations: Relations) -> bool:
    """Whether ``relations`` is consistent and realisable for ``scene``'s objects (see the module doc)."""
    ids = scene.ids
    if relation_problems(ids, relations, {o.id: o for o in scene.objects}):
        return False
    pairs = {(a, b): (relations.dir[(a, b)], relations.dir[(b, a)])
             for n, a in enumerate(ids) for b in ids[n + 1:]}
    return Geometry(scene).witness(relations.quad, pairs) is not None


# --- scores -----------------------------------------------------------------------------

class Scores:
    """The objective's terms for quadrants and pair options, both scorings of a scene, and the raw argmax.

    ``quad_terms[i, q]`` and each pair option's score are the objective's additive terms: for
    ``"expected"`` the probabilities the metric's groundings are right (P(quad_i = q); for the pair
    (a, b) in id order P(a, b, r_ab), the ordered pair the metric counts, plus
    :data:`CONVERSE_TIE` x P(b, a, r_ba) to break ties); for ``"logprob"`` the floored
    log-probabilities of both directions.
    """

    def __init__(self, probs: RelationProbs, scene: Scene, objective: str = "expected"):
        self.ids = scene.ids
        k = len(self.ids)
        self.pq = np.asarray(probs.quad, dtype=float)
        self.pd = np.asarray(probs.dir, dtype=float)
        self.lq = np.log(np.maximum(self.pq, PROB_FLOOR))
        self.ld = np.log(np.maximum(self.pd, PROB_FLOOR))
        if objective == "expected":
            self.quad_terms = self.pq
            fwd, back = self.pd, CONVERSE_TIE * self.pd
        else:
            self.quad_terms = self.lq
            fwd = back = self.ld
        self.raw_quad = {self.ids[i]: QUADRANTS[int(np.argmax(self.pq[i]))] for i in range(k)}
        self.raw_rel = {(self.ids[i], self.ids[j]): RELATIONS[int(np.argmax(self.pd[i, j]))]
                        for i in range(k) for j in range(k) if i != j}
        objects = {o.id: o for o in scene.objects}
        by_in = objective == "expected"  # "b IN a" scored by P(b, a, IN) (below)
        self.options: dict[tuple[str, str], list[tuple[tuple[str, str], float]]] = {}
        for i in range(k):
            for j in range(i + 1, k):
                a, b = self.ids[i], self.ids[j]
                opts = list(_DIR_OPTIONS)
                if can_contain(objects[a], objects[b]):
                    opts.append(_IN_AB)
                if can_contain(objects[b], objects[a]):
                    opts.append(_IN_BA)
                opts.append(_NONE)
                # "b IN a" reads NONE for (a, b), the direction the metric counts, and P(a, b, NONE) is
                # mostly the chance that a and b are in different quadrants: scored that way, any pair
                # forced into one quadrant went into a container the model never predicted
                # (`bench_slack.py --data study`: 950 objects put IN something on 720 test desks holding
                # 24 IN relations).  So the expected score rates containment by the model's P(IN).
                self.options[(a, b)] = [(o, (1.0 + CONVERSE_TIE) * float(self.pd[j, i, REL_INDEX["IN"]])
                                         if o == _IN_BA and by_in else
                                         float(fwd[i, j, REL_INDEX[o[0]]] + back[j, i, REL_INDEX[o[1]]]))
                                        for o in opts]

    def log_prob(self, quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]]) -> float:
        """The summed (floored) log-probability of a scene, both directions of each pair."""
        idx = {i: n for n, i in enumerate(self.ids)}
        s = sum(float(self.lq[idx[i], quad[i] - 1]) for i in self.ids)
        for (a, b), (rab, rba) in pairs.items():
            s += float(self.ld[idx[a], idx[b], REL_INDEX[rab]] + self.ld[idx[b], idx[a], REL_INDEX[rba]])
        return s

    def expected(self, quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]]) -> float:
        """The expected number of the metric's groundings (quadrants, pairs in id order) a scene gets right."""
        idx = {i: n for n, i in enumerate(self.ids)}
        s = sum(float(self.pq[idx[i], quad[i] - 1]) for i in self.ids)
        return s + sum(float(self.pd[idx[a], idx[b], REL_INDEX[rab]]) for (a, b), (rab, _) in pairs.items())

    def changes(self, quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]]) -> int:
        """How many raw argmax groundings (quadrants, unordered pairs) the decoded scene differs from."""
        n = sum(quad[i] != self.raw_quad[i] for i in self.ids)
        return n + sum((self.raw_rel[(a, b)], self.raw_rel[(b, a)]) != o for (a, b), o in pairs.items())



def consistent(geo: Geometry, quad, pairs) -> bool:
    rel = to_relations(geo.ids, quad, pairs)
    if relation_problems(geo.ids, rel, geo.objects):
        return False
    return geo.witness(quad, {p: o for p, o in pairs.items() if o != _NONE}) is not None


def make_result(sc: Scores, quad, pairs, *, unresolved: int, exact: bool, method: str) -> DecodeResult:
    conflicts = sc.changes(quad, pairs)
    return DecodeResult(to_relations(sc.ids, quad, pairs), conflicts, conflicts - unresolved, method,
                        sc.log_prob(quad, pairs), exact, sc.expected(quad, pairs))


def quad_cost(probs: RelationProbs, relations: Relations) -> float:
    """What ``relations``' quadrants give away against the argmax's, as the quadrant budget counts it:
    sum_i [max_q P(quad_i = q) - P(quad_i = chosen)], plus :data:`TIE_COST` per object put in a quadrant
    tied with (but not) its argmax."""
    pq = np.asarray(probs.quad, dtype=float)
    total = 0.0
    for i, oid in enumerate(probs.ids):
        q = QUADRANTS.index(relations.quad[oid])
        gap = float(pq[i].max() - pq[i, q])
        total += gap if gap > 0.0 or q == int(np.argmax(pq[i])) else TIE_COST
    return total


def argmax_relations(probs: RelationProbs) -> Relations:
    """Each classifier's argmax on its own (the study's Eq. 3 scoring): quadrant per object, relation
    per ordered pair, ties to the first label; may be inconsistent, and is what the decoders start from."""
    ids = probs.ids
    k = len(ids)
    q = np.asarray(probs.quad, dtype=float)
    d = np.asarray(probs.dir, dtype=float)
    return Relations(quad={ids[i]: QUADRANTS[int(np.argmax(q[i]))] for i in range(k)},
                     dir={(ids[i], ids[j]): RELATIONS[int(np.argmax(d[i, j]))]
                          for i in range(k) for j in range(k) if i != j})

