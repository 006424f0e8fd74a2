"""Decoding: a model's probabilities to one consistent, realisable set of relations.

A model gives, independently, P(quadrant) per object and P(relation) per
ordered pair (:class:`~deskorg.core.domain.RelationProbs`); the argmax of those
may be contradictory (``dir(a, b) = N`` and ``dir(b, a) = N``, a direction
between objects in different quadrants, an east-west cycle, ...).
:func:`decode` turns them into a complete :class:`~deskorg.core.domain.Relations`
that :func:`deskorg.organize.layouts.layout` can place.  ``docs/decoding.md`` has the
details; in short:

*Consistent* means: converses agree (opposite directions, IN <-> NONE,
NONE <-> NONE); objects in different quadrants are NONE to each other and
objects in one quadrant have a direction or IN; an object is IN at most one
container, into a footprint that holds it (upright for writing tools), and
never IN something that is itself IN something or holds something (no chains).
*Realisable* means: there are centres inside each object's quadrant (with the
layout's margin) such that every direction lies in its compass sector
(narrowed by :data:`~deskorg.organize.layouts.ANGLE_MARGIN` degrees, at least
:data:`~deskorg.organize.constraints.SECTOR_CLEARANCE` from its edges), every IN object's footprint lies
inside its container, and the other pairs are :data:`~deskorg.organize.layouts.GAP`
apart along their sector's main axis.  That is one LP (each sector is a
cone), so it is decided exactly; it implies acyclic east-west and north-south
orders and is stronger, and it is exactly the layout's first LP, so a decoded
scene always lays out.

``method="study"``: the study's procedure (quadrant argmax; for pairs in one
quadrant the relation argmax, most confident first; a relation that conflicts
with those already accepted is dropped and replaced by that ordered pair's next
most probable relation that is consistent, else NONE).

``method="joint"`` (the default): the realisable scene with the highest
*expected score of the study's metric* under the model's probabilities
(minimum Bayes risk): ``sum_i P(quad_i) + sum_{a<b} P(a, b, r_ab)``, the
expected number of correct groundings, each quadrant and each pair (in id
order, as :mod:`deskorg.core.metrics` counts them) weighing one.  When the
independent argmax is realisable it is the answer, so decoding then costs
nothing in expectation.  ``method="joint-logprob"``: the mode of the
independence model, ``sum_i log P(quad_i) + sum_{a<b} [log P(a, b, r) +
log P(b, a, conv r)]`` (probabilities floored at :data:`PROB_FLOOR`), the
decoder before issue 12; one pair value the model thinks impossible costs
more than any quadrant, so it trades quadrants for relations.  Both are
maximised
over realisable scenes, found exactly: the unconstrained argmax when it is
realisable (one LP); otherwise a branch and bound over quadrant assignments
(bounded by the geometry-free optimum) whose leaves solve each quadrant's
pair options exactly, by an enumeration best first or a small MILP (HiGHS,
:func:`scipy.optimize.milp`), with geometry added lazily as cuts (a quadrant
too big for both is decided by a greedy and not proven optimal).  Why this
split rather than one MILP: HiGHS needs seconds on the quadrant part (objects pulled into and pushed out
of each other's quadrant), which the branch and bound settles in
milliseconds; the geometric MILPs left are small.  ``docs/decoding.md`` has
the details, the budget and what happens past it, and the exact shortcuts
(a two-object quadrant decided by a polygon clip, remembered core LPs) that
spare LPs without changing any result.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import Bounds, milp

from ..core.annotation import relations
from ..core.domain import (
    DIRECTIONS,
    QUADRANTS,
    REL_INDEX,
    RELATIONS,
    RelationProbs,
    Relations,
    Scene,
)
from ..core.packing import PlacementError, pack_rows, transpose
from ..errors import InputError
from .constraints import ANGLE_MARGIN, Geometry, Rows, can_contain, relation_problems
from .constraints import DIR_OPTIONS as _DIR_OPTIONS
from .constraints import OPT_IN_AB as _IN_AB
from .constraints import OPT_IN_BA as _IN_BA
from .constraints import OPT_NONE as _NONE

#: the decoders :func:`decode` accepts
DECODERS: tuple[str, ...] = ("joint", "study", "joint-logprob")
#: the joint decoder's objectives: ``"joint"`` maximises the expected score of the study's metric,
#: ``"joint-logprob"`` the summed log-probability
OBJECTIVES: Mapping[str, str] = {"joint": "expected", "joint-logprob": "logprob"}
#: the expected quadrant score per object the "joint" decoder may give away for relations (a budget on
#: sum_i [max_q P(quad_i = q) - P(quad_i = chosen)]).  0 keeps the argmax quadrants; unlimited is the
#: plain expected-score optimum, which on forests let relation probabilities (less well calibrated than
#: the quadrants') pull objects across quadrant lines: bundled study, forest HUV, quadrants 0.905 ->
#: 0.886.  0.02 moved a few objects for the better (0.910); docs/decoding.md has the table.
QUAD_SLACK = 0.02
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
_EASTWARD = {"E": 1, "NE": 1, "SE": 1, "W": -1, "NW": -1, "SW": -1}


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

def _check(probs: RelationProbs, scene: Scene, method: str) -> None:
    if method not in DECODERS:
        raise InputError(f"decode method {method!r} is not known; expected one of {', '.join(DECODERS)}")
    if tuple(probs.ids) != tuple(scene.ids):
        raise InputError(f"scene {scene.scene}: probabilities are for objects {', '.join(probs.ids)} but the scene "
                         f"has {', '.join(scene.ids)}; rows must follow scene.ids")
    for name, arr in (("quad", probs.quad), ("dir", probs.dir)):
        a = np.asarray(arr, dtype=float)
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise InputError(f"scene {scene.scene}: {name} probabilities must be finite and non-negative")


def _star_ok(inside: Mapping[str, str], holds: Mapping[str, int], inner: str, outer: str) -> bool:
    """Whether adding ``inner IN outer`` keeps IN a set of stars (one container each, no chains)."""
    return inner not in inside and inner not in holds and outer not in inside


def _to_relations(ids: Sequence[str], quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]]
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

class _Scores:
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


# --- the study's procedure, and the greedy it generalises ------------------------------

def _greedy(geo: Geometry, quad: Mapping[str, int],
            queue: Sequence[tuple[tuple[str, str], list[tuple[str, str]]]],
            members: Sequence[str] | None = None) -> tuple[dict[tuple[str, str], tuple[str, str]], int]:
    """Decide the pairs of ``queue`` in order, each to its first option consistent with those before.

    ``members`` (default: all objects, in id order) are the objects concerned;
    their pairs not in ``queue`` are NONE (different quadrants).  Consistency is
    exact: an option is accepted when the current witness placement already
    satisfies it, else when an LP finds a placement satisfying it together
    with everything accepted.  Returns the pair options and how many pairs got
    no consistent option (left NONE).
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
                if not (_star_ok(inside, holds, inner, outer)
                        and can_contain(geo.objects[inner], geo.objects[outer])):
                    continue
            if pos is not None and geo.holds(pos, a, b, opt, ids, inside):
                break
            trial = dict(pairs)
            trial[(a, b)] = opt
            w = geo.witness(quad, {p: o for p, o in trial.items() if o != _NONE}, ids)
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


def _option_for(rel: str, forward: bool) -> tuple[str, str]:
    """The pair option meaning ``rel`` (a direction or IN) for (a, b) (``forward``) or for (b, a)."""
    if rel in DIRECTIONS:
        opp = DIRECTIONS[(DIRECTIONS.index(rel) + 4) % 8]
        return (rel, opp) if forward else (opp, rel)
    return _IN_AB if forward else _IN_BA


def _decode_study(sc: _Scores, geo: Geometry) -> DecodeResult:
    ids = sc.ids
    idx = {i: n for n, i in enumerate(ids)}
    quad = dict(sc.raw_quad)
    # every ordered pair in one quadrant proposes its argmax; most confident first (ties: id order)
    cands = []
    for (a, b), r in sc.raw_rel.items():
        if quad[a] == quad[b]:
            cands.append((-float(sc.pd[idx[a], idx[b], REL_INDEX[r]]), idx[a], idx[b], a, b))
    cands.sort()
    queue = []
    seen = set()
    for _, _, _, a, b in cands:
        key = (a, b) if idx[a] < idx[b] else (b, a)
        if key in seen:
            continue  # the pair's converse was decided by a more confident proposal
        seen.add(key)
        forward = key == (a, b)
        order = np.argsort(-sc.pd[idx[a], idx[b]], kind="stable")
        # NONE is no relation two objects in one quadrant can have; read as "the other one is IN this
        # one" (its converse), it put objects into containers the model gave no probability of IN
        queue.append((key, [_option_for(RELATIONS[int(r)], forward) for r in order if RELATIONS[int(r)] != "NONE"]))
    # quadrants do not interact: one greedy (and smaller LPs) per quadrant
    pairs = {p: _NONE for p in sc.options}
    unresolved = 0
    for q in QUADRANTS:
        members = [i for i in ids if quad[i] == q]
        if len(members) >= 2:
            got, unres = _greedy(geo, quad, [(p, o) for p, o in queue if quad[p[0]] == q], members)
            pairs.update(got)
            unresolved += unres
    return _result(sc, quad, pairs, unresolved, False, "study")


# --- the joint decoder --------------------------------------------------------------------
#
# Exact, in two nested searches.  For a quadrant assignment Q the objective is
#     J(Q) = sum_i u(quad_i) + sum_{pairs across quadrants} s_NONE + sum_q G(members of q)
# (u and s the objective's terms: probabilities, or log-probabilities) where G(M) is the best
# realisable choice of options for the pairs of M.  G(M) is at most
# the sum of each pair's best non-NONE option, which gives the geometry-free bound R(Q) >= J(Q):
# a Potts-type function of Q.  The outer search is a depth-first branch and bound over Q with
# that bound; at a leaf it evaluates J(Q) exactly (cached per member set).  The inner problem
# G(M) is usually its unconstrained optimum (checked by one LP); otherwise a small MILP over
# pair options (HiGHS), with geometry added lazily as cuts.  Why not one MILP over everything:
# HiGHS takes seconds on the Potts part (objects attracted to and repelled from each other's
# quadrant), while the branch and bound settles it in milliseconds for the usual, mostly
# confident, quadrant probabilities.

def _triangle_table() -> np.ndarray:
    """``T[d_ab, d_bc, d_ac]``: whether three points can have these directions (narrowed sectors).

    p_a - p_c = (p_a - p_b) + (p_b - p_c): the sum of vectors from two sectors
    of half-width w covers the shortest arc holding both (the whole plane once
    that arc exceeds 180 degrees), so the third sector must overlap that arc.
    """
    w = 22.5 - ANGLE_MARGIN
    t = np.zeros((8, 8, 8), dtype=bool)
    for d1 in range(8):
        for d2 in range(8):
            diff = ((45.0 * (d2 - d1) + 180.0) % 360.0) - 180.0
            if abs(diff) + 2 * w > 180.0:
                t[d1, d2, :] = True
                continue
            mid, half = 45.0 * d1 + diff / 2, abs(diff) / 2 + w
            for d3 in range(8):
                dist = abs(((45.0 * d3 - mid + 180.0) % 360.0) - 180.0)
                t[d1, d2, d3] = dist < half + w - 1e-9
    return t


_TRIANGLES = _triangle_table()
_DIR_INDEX = {r: i for i, r in enumerate(DIRECTIONS)}


def _geometry_cuts(geo: Geometry, quad, local, members) -> list[list[tuple[tuple[str, str], tuple[str, str]]]]:
    """Sets of pair options (of one quadrant's ``members``) that no positions realise; empty if realisable.

    Three-object conflicts come from the triangle table; when the triangles
    are fine but the LP fails, its dual gives an unrealisable subset.
    """
    if len(members) == 2:  # one pair: decided without an LP when clear (the LP path gives the same cut)
        (pair, opt), = local.items()
        verdict = geo.pair_realisable(quad, pair[0], pair[1], opt)
        if verdict is not None:
            return [] if verdict else [[(pair, opt)]]
    cuts = []
    for a, b, c in itertools.combinations(members, 3):  # members are in id order
        oab, obc, oac = local[(a, b)], local[(b, c)], local[(a, c)]
        if oab[0] in _DIR_INDEX and obc[0] in _DIR_INDEX and oac[0] in _DIR_INDEX:
            if not _TRIANGLES[_DIR_INDEX[oab[0]], _DIR_INDEX[obc[0]], _DIR_INDEX[oac[0]]]:
                cuts.append([((a, b), oab), ((b, c), obc), ((a, c), oac)])
    if cuts:
        return cuts
    core = geo.conflict(quad, local, members)
    if core is None:
        return []
    if len(core) <= 12:  # shrink a small core to a minimal one: shorter cuts cut deeper
        needed = {p: local[p] for p in core}
        for p in core:
            trial = {pp: o for pp, o in needed.items() if pp != p}
            if not geo.feasible(quad, trial, members):
                needed = trial
        core = list(needed)
    return [[(p, local[p]) for p in core]]


def _table_triangle(cut: Sequence[tuple[tuple[str, str], tuple[str, str]]]) -> bool:
    """Whether ``cut`` is pairs (a, b), (b, c), (a, c) with directions the triangle table rules out."""
    if len(cut) != 3:
        return False
    ((a, b), oab), ((b2, c), obc), ((a2, c2), oac) = cut
    if (b2, a2, c2) != (b, a, c) or not all(o[0] in _DIR_INDEX for o in (oab, obc, oac)):
        return False
    return not _TRIANGLES[_DIR_INDEX[oab[0]], _DIR_INDEX[obc[0]], _DIR_INDEX[oac[0]]]


def _stars_ok(local: Mapping[tuple[str, str], tuple[str, str]]) -> bool:
    inside: dict[str, str] = {}
    for (a, b), o in local.items():
        if o in (_IN_AB, _IN_BA):
            inner, outer = (a, b) if o == _IN_AB else (b, a)
            if inner in inside:
                return False
            inside[inner] = outer
    return not any(outer in inside for outer in inside.values())


class _Inner:
    """G(M): the best realisable options for the pairs of one quadrant's members (cached).

    Three ways to G(M), cheapest first: the pairs' best options when they are
    realisable (one LP); else an exact enumeration of the option combinations
    within a growing score gap of the best (:meth:`_enumerate`); else, when the
    enumeration would hold more than :data:`ENUM_MAX_COMBOS` combinations, the
    geometry MILP (:meth:`_milp`), for quadrants of at most
    :data:`MILP_MAX_OPTIONS` options.  Both exact searches learn the same
    geometry cuts and spend the same rounds.  A quadrant past both limits
    (which spends :data:`CAP_ROUNDS`), or one whose search ran out of budget,
    is decided by the greedy (then the row packing) and is not proven optimal.
    """

    def __init__(self, sc: "_Scores", geo: Geometry, deadline: float):
        self.sc, self.geo, self.deadline = sc, geo, deadline
        self.rounds = 0  # geometry rounds spent, against MAX_CUT_ROUNDS
        self.cache: dict[tuple[str, ...], tuple[float, dict, bool]] = {}
        self.pool: list = []  # every geometry cut learned in this decode
        # each pair's options within a quadrant (NONE excluded), best first
        self.opts = {p: sorted(((o, s) for o, s in opts if o != _NONE), key=lambda t: -t[1])
                     for p, opts in sc.options.items()}

    @property
    def exhausted(self) -> bool:
        """Whether the decode's geometry rounds (or its safety-net deadline) are spent."""
        return self.rounds >= MAX_CUT_ROUNDS or time.monotonic() > self.deadline

    def best(self, members: tuple[str, ...]) -> tuple[float, dict, bool]:
        """(G, options, proven optimal) for ``members`` (in id order) sharing a quadrant."""
        hit = self.cache.get(members)
        if hit is None:
            hit = self.cache[members] = self._solve(members)
        return hit

    @staticmethod
    def _triangle_rows(rows: Rows, z, tri: Sequence[tuple[str, str]]) -> None:
        """Forbid every unrealisable direction triple of one triangle (pairs ab, bc, ac) at once:
        for each choice of ab and bc, at most one of "ab", "bc", "an ac that cannot go with them"."""
        ab, bc, ac = tri
        for o1, v1 in z[ab].items():
            if o1[0] not in _DIR_INDEX:
                continue
            for o2, v2 in z[bc].items():
                if o2[0] not in _DIR_INDEX:
                    continue
                bad = [v3 for o3, v3 in z[ac].items() if o3[0] in _DIR_INDEX
                       and not _TRIANGLES[_DIR_INDEX[o1[0]], _DIR_INDEX[o2[0]], _DIR_INDEX[o3[0]]]]
                if bad:
                    rows.add({v1: 1.0, v2: 1.0, **{v3: 1.0 for v3 in bad}}, ub=2.0)

    def _solve(self, members: tuple[str, ...]) -> tuple[float, dict, bool]:
        pairs = list(itertools.combinations(members, 2))
        local = {p: self.opts[p][0][0] for p in pairs}
        quad = {m: 1 for m in members}  # quadrants are equal boxes: any one will do
        # geometry cuts (sets of pair options no positions realise) hold in every quadrant and for every
        # superset of their objects, so those learned for other member sets are reused
        have = set(pairs)
        cuts = [c for c in self.pool if all(p in have for p, _ in c)]
        if _stars_ok(local):
            found = self._cuts(quad, local, members, cuts)
            if not found:
                return sum(self.opts[p][0][1] for p in pairs), local, True
        if not self.exhausted:
            got = self._enumerate(members, pairs, quad, cuts)
            if got is not None:
                return got
        if sum(len(self.opts[p]) for p in pairs) > MILP_MAX_OPTIONS:
            self.rounds += CAP_ROUNDS
        elif not self.exhausted:
            got = self._milp(members, pairs, quad, cuts)
            if got is not None:
                return got
        return self._fallback(members, pairs, quad)

    def _cuts(self, quad, local, members, cuts) -> list:
        """The geometry cuts of the candidate ``local`` (empty if it is realisable), appended to ``cuts``
        and to the decode's pool."""
        found = _geometry_cuts(self.geo, quad, local, members)
        cuts.extend(found)
        self.pool.extend(found)
        return found

    def _enumerate(self, members, pairs, quad, cuts) -> tuple[float, dict, bool] | None:
        """G(M) exactly by enumeration: every combination of options whose score is within ``t`` of the
        pairs' best (``t`` growing by half each time), best first, checked against the geometry; the first
        realisable one is optimal, since every combination scoring more was held and found
        unrealisable.  ``None`` when more than :data:`ENUM_MAX_COMBOS` combinations would be held or
        the rounds ran out (``cuts`` then holds what was learned)."""
        opts = [self.opts[p] for p in pairs]
        gaps = [np.array([o[0][1] - s for _, s in o]) for o in opts]
        widest = sum(float(g[-1]) for g in gaps)
        cols = {p: j for j, p in enumerate(pairs)}
        t = ENUM_START_GAP
        while True:
            combos, total = _combinations(gaps, t, _rules(opts, pairs, members, cuts))
            if combos is None:
                return None
            alive = np.ones(len(combos), dtype=bool)
            order = np.argsort(total, kind="stable")
            start = 0
            while True:
                nxt = np.flatnonzero(alive[order[start:]])
                if not len(nxt):
                    break
                start += int(nxt[0])
                c = order[start]
                local = {p: opts[j][combos[c, j]][0] for j, p in enumerate(pairs)}
                found = self._cuts(quad, local, members, cuts)
                if not found:
                    return float(sum(opts[j][combos[c, j]][1] for j in range(len(pairs)))), local, True
                self.rounds += 1
                for cut in found:
                    alive &= _cut_rule(opts, cols, cut)(combos)
                if self.exhausted:
                    return None
            if t > widest:  # every combination was held: none is realisable (the fallback says so too)
                return self._fallback(members, pairs, quad)
            t *= 1.5

    def _milp(self, members, pairs, quad, cuts) -> tuple[float, dict, bool] | None:
        """G(M) by a MILP over the options (one binary each, IN as stars, geometry as lazy cuts, starting
        from ``cuts``); ``None`` when the rounds or HiGHS ran out."""
        rows = Rows()
        cost: list[float] = []
        z: dict[tuple[str, str], dict[tuple[str, str], int]] = {}
        for p in pairs:
            z[p] = {}
            for o, sc in self.opts[p]:
                z[p][o] = len(cost)
                cost.append(-sc)
            rows.add({v: 1.0 for v in z[p].values()}, 1.0, 1.0)
        ins: dict[str, list[int]] = {}
        links = []
        for (a, b), zs in z.items():
            for o, inner, outer in ((_IN_AB, a, b), (_IN_BA, b, a)):
                if o in zs:
                    ins.setdefault(inner, []).append(zs[o])
                    links.append((outer, zs[o]))
        for zl in ins.values():
            if len(zl) > 1:
                rows.add({v: 1.0 for v in zl}, ub=1.0)  # one container at most
        for outer, v in links:
            if outer in ins:  # no chains: whatever holds something is not itself in something
                rows.add({v: 1.0, **{v2: 1.0 for v2 in ins[outer]}}, ub=1.0)
        for cut in cuts:
            rows.add({z[p][o]: 1.0 for p, o in cut}, ub=len(cut) - 1.0)
        n = len(cost)
        while not self.exhausted:
            self.rounds += 1
            left = self.deadline - time.monotonic()
            res = milp(np.array(cost), constraints=[rows.constraint(n)], integrality=np.ones(n),
                       bounds=Bounds(np.zeros(n), np.ones(n)),
                       options={"time_limit": max(left, 0.05), "mip_rel_gap": 1e-9, "node_limit": MILP_NODES})
            if res.x is None:  # out of time (or nothing realisable): fall back to the greedy
                return None
            local = {p: max(zs.items(), key=lambda t: res.x[t[1]])[0] for p, zs in z.items()}
            found = self._cuts(quad, local, members, [])
            if not found:
                return -float(res.fun), local, res.status == 0
            for cut in found:
                # only a cut from the triangle table may be widened to the whole triangle: a three-pair
                # core from the LP (a chain too long for the quadrant, say) may be a triple the table
                # allows, which those rows would not forbid, and the loop would meet it again and again
                if _table_triangle(cut):
                    self._triangle_rows(rows, z, [p for p, _ in cut])
                else:
                    rows.add({z[p][o]: 1.0 for p, o in cut}, ub=len(cut) - 1.0)
        return None

    def _fallback(self, members, pairs, quad) -> tuple[float, dict, bool]:
        """The greedy over the pairs, most confident first (then the row packing): realisable, not proven."""
        ranked = sorted(pairs, key=lambda p: -self.opts[p][0][1])
        queue = [(p, [o for o, _ in self.opts[p]]) for p in ranked]
        got, unresolved = _greedy(self.geo, quad, queue, members)
        if unresolved:
            packed = _packed_options(self.geo, self.sc, members)
            if packed is not None and _stars_ok(packed) and not _geometry_cuts(self.geo, quad, packed, members):
                got, unresolved = packed, 0
        score = sum(dict(self.sc.options[p])[o] for p, o in got.items()) if not unresolved else -math.inf
        return score, got, False


def _combinations(gaps: Sequence[np.ndarray], t: float, rules: Sequence[Sequence]
                  ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Every choice of one option per pair whose gaps (each ascending, the best 0) sum below ``t`` and
    that every rule allows: rows of option indices in lexicographic order, and their sums;
    ``(None, None)`` past :data:`ENUM_MAX_COMBOS`.  ``rules[j]`` are functions of the first j + 1
    columns giving which rows are allowed, applied as soon as column j is chosen, so that forbidden
    prefixes are never extended."""
    idx = np.zeros((1, 0), dtype=np.int64)
    total = np.zeros(1)
    for g, checks in zip(gaps, rules):
        g = g[g < t]
        grown = total[:, None] + g[None, :]
        rows, cols = np.nonzero(grown < t)
        idx = np.hstack([idx[rows], cols[:, None]])
        total = grown[rows, cols]
        for check in checks:
            keep = check(idx)
            idx, total = idx[keep], total[keep]
        if len(idx) > ENUM_MAX_COMBOS:
            return None, None
    return idx, total


def _rules(opts, pairs, members, cuts) -> list[list]:
    """The enumeration's rules per column (see :func:`_combinations`): every direction triangle the
    table allows, IN a set of stars, and no learned geometry cut, each checked at its last pair."""
    col = {p: j for j, p in enumerate(pairs)}
    pos = {m: i for i, m in enumerate(members)}
    rules: list[list] = [[] for _ in pairs]
    dirs = [np.array([_DIR_INDEX.get(o[0], -1) for o, _ in op]) for op in opts]
    for a, b, c in itertools.combinations(members, 3):
        js = (col[(a, b)], col[(b, c)], col[(a, c)])

        def triangle(idx, js=js):
            d1, d2, d3 = (dirs[j][idx[:, j]] for j in js)
            return (d1 < 0) | (d2 < 0) | (d3 < 0) | _TRIANGLES[np.maximum(d1, 0), np.maximum(d2, 0),
                                                              np.maximum(d3, 0)]
        rules[max(js)].append(triangle)
    inner = [np.array([pos[a] if o == _IN_AB else pos[b] if o == _IN_BA else -1 for o, _ in op])
             for (a, b), op in zip(pairs, opts)]
    outer = [np.array([pos[b] if o == _IN_AB else pos[a] if o == _IN_BA else -1 for o, _ in op])
             for (a, b), op in zip(pairs, opts)]
    if any((v >= 0).any() for v in inner):
        def stars(idx):
            ins = np.stack([inner[j][idx[:, j]] for j in range(len(pairs))], axis=1)
            outs = np.stack([outer[j][idx[:, j]] for j in range(len(pairs))], axis=1)
            ok = np.ones(len(idx), dtype=bool)
            for m in range(len(members)):
                held = (ins == m).sum(axis=1)
                ok &= (held <= 1) & ~((held >= 1) & (outs == m).any(axis=1))
            return ok
        rules[-1].append(stars)
    for cut in cuts:
        rules[max(col[p] for p, _ in cut)].append(_cut_rule(opts, col, cut))
    return rules


def _cut_rule(opts, col, cut):
    """A rule (see :func:`_rules`) forbidding the rows that choose every pair option of ``cut``."""
    where = [(col[p], [o for o, _ in opts[col[p]]].index(o)) for p, o in cut]

    def rule(idx):
        hit = np.ones(len(idx), dtype=bool)
        for j, k in where:
            hit &= idx[:, j] == k
        return ~hit
    return rule


def _packed_options(geo: Geometry, sc: "_Scores", members: tuple[str, ...]):
    """A realisable set of pair options for a crowded quadrant, or ``None`` if its objects cannot fit.

    The last resort when the budget ran out and the greedy left pairs unresolved:
    the members are packed in rows (west to east in the order the predictions
    rank them, most often-east last), and the relations of that packing are
    taken.  A packing exists whenever the footprints fit, so a crowded quadrant
    still gets a scene the layout can build, at some cost in probability.
    """
    east = {m: 0.0 for m in members}
    for (a, b) in itertools.combinations(members, 2):
        best = max((t for t in sc.options[(a, b)] if t[0][0] in _DIR_INDEX), key=lambda t: t[1], default=None)
        if best is not None:
            dx = _EASTWARD.get(best[0][0], 0)
            east[a] += dx
            east[b] -= dx
    objs = [geo.objects[m] for m in sorted(members, key=lambda m: (east[m], m))]
    if any(o.w is None or o.d is None for o in objs):
        return None
    x0, y0, x1, y1 = geo.regions[1]
    # first the predicted west-to-east order; if the rows overflow, shelves of similar depth (or width,
    # packing columns on the transposed quadrant) waste less room
    attempts = ((objs, False), (sorted(objs, key=lambda o: -o.d), False), (sorted(objs, key=lambda o: -o.w), True))
    for order, columns in attempts:
        try:
            if columns:
                flipped = pack_rows([transpose(o) for o in order], (y0, x0, y1, x1))
                placed = [transpose(o) for o in flipped]
            else:
                placed = pack_rows(order, (x0, y0, x1, y1))
            break
        except PlacementError:
            continue
    else:
        return None
    rel = relations(Scene(scene=geo.scene.scene, objects=tuple(placed), desk=geo.scene.desk)).dir
    options = {(a, b): (rel[(a, b)], rel[(b, a)]) for a, b in itertools.combinations(members, 2)}
    return None if _NONE in options.values() else options


class _JointSearch:
    """The outer branch and bound over quadrant assignments (the inner problems are :class:`_Inner`'s).

    State of one search: the incumbent (``best_val``, ``best_pairs``, ``best_assign``, ``proven``),
    the node count and whether a budget cut the search short.
    """

    def __init__(self, sc: _Scores, geo: Geometry, quad_slack: float):
        self.sc, self.geo = sc, geo
        self.ids = sc.ids
        k = self.k = len(sc.ids)
        self.inner = _Inner(sc, geo, time.monotonic() + JOINT_TIME_LIMIT)
        self.idx = {oid: n for n, oid in enumerate(self.ids)}
        none = np.zeros((k, k))
        same = np.zeros((k, k))
        for (a, b), opts in sc.options.items():
            d = dict(opts)
            ia, ib = self.idx[a], self.idx[b]
            none[ia, ib] = none[ib, ia] = d[_NONE]
            same[ia, ib] = same[ib, ia] = max(s for o, s in opts if o != _NONE)
        self.same = same
        self.W = same - none  # the bonus of sharing a quadrant, before geometry
        self.const = float(np.triu(none, 1).sum())
        self.best_sum: dict[tuple[str, ...], float] = {}
        uq = sc.quad_terms
        # most confident objects first; the first leaf is then the argmax quadrants
        self.order = sorted(range(k), key=lambda i: -(np.sort(uq[i])[-1] - np.sort(uq[i])[-2]))
        pos_w = np.maximum(self.W, 0.0)
        # the free objects at each depth are fixed (``order[depth:]``), so their pairs' bonus is too:
        # computed once here rather than at every node (the same numbers, in the same order)
        self.free_bonus = [np.triu(pos_w[np.ix_(self.order[d:], self.order[d:])], 1).sum() for d in range(k)]
        self.assign = [-1] * k
        self.gain = uq.copy()  # gain[i, q]: u(i, q) + bonuses from assigned objects sharing q
        # what each quadrant choice costs in expected quadrant score, against the budget
        self.qcost = sc.pq.max(axis=1, keepdims=True) - sc.pq
        self.qbudget = quad_slack * k + 1e-12
        self.best_val, self.best_pairs, self.best_assign, self.proven = -math.inf, None, None, False
        self.nodes = 0
        self.budget_hit = False

    def groups(self, assign: Sequence[int]) -> list[tuple[str, ...]]:
        """Each quadrant's assigned members, in id order."""
        out: list[list[str]] = [[] for _ in QUADRANTS]
        for i in range(self.k):
            if assign[i] >= 0:
                out[assign[i]].append(self.ids[i])
        return [tuple(g) for g in out]

    def loss(self, members: tuple[str, ...], solve: bool) -> float | None:
        """What geometry costs the members of one quadrant against their pairs' best options.

        A superset of members loses at least as much (restricting a realisable
        scene to fewer objects keeps it realisable), so cached losses of the
        objects assigned so far bound every completion.  ``None`` when not cached and not ``solve``.
        """
        if len(members) < 2:
            return 0.0
        if not solve and members not in self.inner.cache:
            return None
        g = self.inner.best(members)[0]
        top = self.best_sum.get(members)
        if top is None:  # the members' pairs' best options, summed once per member set
            rows = [self.idx[m] for m in members]
            top = self.best_sum[members] = float(np.triu(self.same[np.ix_(rows, rows)], 1).sum())
        return top - g

    def cached_losses(self, assign: Sequence[int]) -> float:
        return sum(v for m in self.groups(assign) if len(m) >= 2 and (v := self.loss(m, False)) is not None)

    def leaf(self, r_value: float) -> None:
        """Evaluate J(Q) = R(Q) - sum of losses, solving uncached quadrants only while Q can still win."""
        members = [m for m in self.groups(self.assign) if len(m) >= 2]
        known = {m: self.loss(m, False) for m in members}
        bound = r_value - sum(v for v in known.values() if v is not None)
        if bound <= self.best_val + 1e-9:
            return
        late = self.best_pairs is not None and self.inner.exhausted
        for m in members:
            if known[m] is None:
                if late:  # out of budget: only leaves already evaluated cheaply compete
                    return
                known[m] = self.loss(m, True)
                bound -= known[m]
                if bound <= self.best_val + 1e-9:
                    return
        pairs: dict[tuple[str, str], tuple[str, str]] = {p: _NONE for p in self.sc.options}
        ok = True
        for m in members:
            _, local, good = self.inner.best(m)
            pairs.update(local)
            ok &= good
        self.best_val, self.best_pairs, self.best_assign, self.proven = bound, pairs, list(self.assign), ok

    def rest_bound(self, depth: int) -> float:
        un = self.order[depth:]
        if not un:
            return 0.0
        return float(self.gain[un].max(axis=1).sum() + self.free_bonus[depth])

    def search(self, depth: int = 0, fixed: float = 0.0, qspent: float = 0.0) -> None:
        self.nodes += 1
        if depth == self.k:
            self.leaf(self.const + fixed)
            return
        if self.nodes > MAX_NODES or self.inner.exhausted:
            self.budget_hit = True
            return
        i = self.order[depth]
        gain, assign = self.gain, self.assign
        for q in np.argsort(-gain[i], kind="stable"):
            q = int(q)
            if qspent + self.qcost[i, q] > self.qbudget:
                continue  # would give away more expected quadrant score than allowed
            assign[i] = q
            col = self.W[:, i]
            step = gain[i, q]
            gain[:, q] += col
            bound = self.const + fixed + step + self.rest_bound(depth + 1)
            if bound > self.best_val + 1e-9 and (depth + 1 == self.k
                                                 or bound - self.cached_losses(assign) > self.best_val + 1e-9):
                self.search(depth + 1, fixed + step, qspent + self.qcost[i, q])
            gain[:, q] -= col
            assign[i] = -1

    def fallback(self, method: str) -> DecodeResult:
        """Nothing realisable within the budget: keep the argmax quadrants and let each quadrant's own
        fallbacks (greedy, then a row packing) decide its pairs; only if one of them fails, the study's
        procedure as it is."""
        sc = self.sc
        pairs = {p: _NONE for p in sc.options}
        quad0 = dict(sc.raw_quad)
        argmax = [QUADRANTS.index(quad0[oid]) for oid in self.ids]
        for m in self.groups(argmax):
            if len(m) < 2:
                continue
            score, local, _ = self.inner.best(m)
            if score == -math.inf:
                break
            pairs.update(local)
        else:
            return _result(sc, quad0, pairs, 0, False, method)
        study = _decode_study(sc, self.geo)
        return DecodeResult(study.relations, study.conflicts, study.resolved, method, study.score, False,
                            study.expected)


def _decode_joint(sc: _Scores, geo: Geometry, method: str, quad_slack: float) -> DecodeResult:
    quad0 = dict(sc.raw_quad)
    best_opts = {p: max(opts, key=lambda t: t[1])[0] for p, opts in sc.options.items()}
    # the unconstrained optimum: if it is realisable it is the answer
    if _consistent(geo, quad0, best_opts):
        return _result(sc, quad0, best_opts, 0, True, method)
    js = _JointSearch(sc, geo, quad_slack)
    js.search()
    if js.best_pairs is None:
        return js.fallback(method)
    quad = {sc.ids[i]: QUADRANTS[js.best_assign[i]] for i in range(js.k)}
    # every quadrant value the search met bounded or pruned some assignment: one that is not proven
    # (a greedy's, past a cap or the rounds) may have pruned a better one
    exact = js.proven and not js.budget_hit and all(proven for _, _, proven in js.inner.cache.values())
    return _result(sc, quad, js.best_pairs, 0, exact, method)


def _consistent(geo: Geometry, quad, pairs) -> bool:
    rel = _to_relations(geo.ids, quad, pairs)
    if relation_problems(geo.ids, rel, geo.objects):
        return False
    return geo.witness(quad, {p: o for p, o in pairs.items() if o != _NONE}) is not None


def _result(sc: _Scores, quad, pairs, unresolved: int, exact: bool, method: str) -> DecodeResult:
    conflicts = sc.changes(quad, pairs)
    return DecodeResult(_to_relations(sc.ids, quad, pairs), conflicts, conflicts - unresolved, method,
                        sc.log_prob(quad, pairs), exact, sc.expected(quad, pairs))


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


# --- entry point ------------------------------------------------------------------------

def decode(probs: RelationProbs, scene: Scene, method: str = "joint", quad_slack: float | None = None
           ) -> DecodeResult:
    """Turn ``probs`` (rows following ``scene.ids``) into complete, consistent, realisable relations.

    ``method``: ``"joint"`` (the realisable scene with the highest expected score of the study's
    metric), ``"joint-logprob"`` (the most probable realisable scene under independent
    probabilities) or ``"study"`` (the study's greedy procedure).  ``quad_slack``: how much
    expected quadrant score per object a joint decoder may give away for relations (default
    :data:`QUAD_SLACK` for "joint", unlimited for "joint-logprob").  Raises ``ValueError`` for an
    unknown method, probabilities for other objects, or invalid probabilities.
    """
    _check(probs, scene, method)
    sc = _Scores(probs, scene, OBJECTIVES.get(method, "logprob"))
    geo = Geometry(scene)
    if scene.k < 2:
        return _result(sc, dict(sc.raw_quad), {}, 0, method != "study", method)
    if method == "study":
        return _decode_study(sc, geo)
    if quad_slack is None:
        quad_slack = QUAD_SLACK if method == "joint" else math.inf
    return _decode_joint(sc, geo, method, float(quad_slack))
