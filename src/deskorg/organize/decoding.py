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
:data:`SECTOR_CLEARANCE` from its edges), every IN object's footprint lies
inside its container, and the other pairs are :data:`~deskorg.organize.layouts.GAP`
apart along their sector's main axis.  That is one LP (each sector is a
cone), so it is decided exactly; it implies acyclic east-west and north-south
orders and is stronger, and it is exactly the layout's first LP, so a decoded
scene always lays out.

``method="study"``: the study's procedure (quadrant argmax; for pairs in one
quadrant the relation argmax, most confident first; a relation that conflicts
with those already accepted is dropped and replaced by that ordered pair's next
most probable relation that is consistent, else NONE).

``method="joint"``: the maximum of the summed log-probabilities
``sum_i log P(quad_i) + sum_{a<b} [log P(a, b, r) + log P(b, a, conv r)]``
over realisable scenes, found exactly: the unconstrained argmax when it is
realisable (one LP); otherwise a branch and bound over quadrant assignments
(bounded by the geometry-free optimum) whose leaves solve each quadrant's
pair options exactly, by a small MILP (HiGHS, :func:`scipy.optimize.milp`)
with geometry added lazily as cuts.  Why this split rather than one MILP:
HiGHS needs seconds on the quadrant part (objects pulled into and pushed out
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
from scipy.optimize import Bounds, linprog, milp

from ..core.annotation import relations
from ..core.domain import (
    DIRECTIONS,
    QUADRANTS,
    REL_INDEX,
    RELATIONS,
    DeskObject,
    RelationProbs,
    Relations,
    Scene,
)
from ..core.packing import PlacementError, pack_rows, quadrant_region, transpose
from .constraints import (
    ANGLE_MARGIN,
    GAP,
    IN_CLEARANCE,
    MAX_SLACK,
    SIDES,
    Rows,
    can_contain,
    in_footprint,
    preferred_side,
    relation_problems,
    sector_halfplanes,
)

#: the decoders :func:`decode` accepts
DECODERS: tuple[str, ...] = ("joint", "study")
#: probabilities are floored here before taking logs (forests give exact zeros)
PROB_FLOOR = 1e-6
#: a direction's offset must keep this far (desk units) inside its narrowed sector
SECTOR_CLEARANCE = 1e-3
#: the quadrant margin realisability assumes (the layout's default)
DECODE_MARGIN = 0.02
#: how clearly (desk units) a two-object verdict must hold before it is trusted without the LP
_FAST_EPS = 1e-6
#: work budget of one joint decode: geometry-MILP rounds of the cutting-plane loops, summed over the
#: quadrants.  A count, not a clock, so that the same input gives the same answer on any machine under
#: any load.  15 rather than 30 halved the study grid's time (64 -> 39 s) for at most 0.2 points of
#: accuracy: the rounds past 15 are spent on a few packing-hard quadrants that rarely improve.
MAX_CUT_ROUNDS = 15
#: wall-clock safety net (seconds) for pathological inputs; only past it do results depend on speed
JOINT_TIME_LIMIT = 20.0
#: node budget of the joint decoder's branch and bound over quadrant assignments
MAX_NODES = 200_000

# A pair option is (relation of a to b, relation of b to a).
_DIR_OPTIONS = tuple((r, DIRECTIONS[(i + 4) % 8]) for i, r in enumerate(DIRECTIONS))
_IN_AB = ("IN", "NONE")
_IN_BA = ("NONE", "IN")
_NONE = ("NONE", "NONE")
#: +1 when a direction puts its subject east of the reference, -1 west, 0 neither
_EASTWARD = {"E": 1, "NE": 1, "SE": 1, "W": -1, "NW": -1, "SW": -1}


@dataclass(frozen=True)
class DecodeResult:
    """A decoded scene: complete, consistent ``relations``; ``conflicts``: how many of the raw
    argmax predictions (object quadrants and unordered-pair relations) had to change;
    ``resolved``: how many of those now hold a consistent value (the rest were left NONE);
    ``score``: the decoded scene's summed log-probability; ``method``: the decoder used;
    ``optimal``: whether the joint decoder proved ``relations`` the most probable realisable scene
    (False only when it ran out of its time or node budget, and always False for "study")."""

    relations: Relations
    conflicts: int
    resolved: int
    method: str
    score: float
    optimal: bool = False


# --- checks -----------------------------------------------------------------------------

def _check(probs: RelationProbs, scene: Scene, method: str) -> None:
    if method not in DECODERS:
        raise ValueError(f"decode method {method!r} is not known; expected one of {', '.join(DECODERS)}")
    if tuple(probs.ids) != tuple(scene.ids):
        raise ValueError(f"scene {scene.scene}: probabilities are for objects {', '.join(probs.ids)} but the scene "
                         f"has {', '.join(scene.ids)}; rows must follow scene.ids")
    for name, arr in (("quad", probs.quad), ("dir", probs.dir)):
        a = np.asarray(arr, dtype=float)
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            raise ValueError(f"scene {scene.scene}: {name} probabilities must be finite and non-negative")


def _footprint(o: DeskObject, contained: bool) -> tuple[float, float]:
    if contained:
        f = in_footprint(o)
        if f is not None:
            return f
    return (float(o.w), float(o.d)) if o.w is not None and o.d is not None else (0.0, 0.0)


class _Geometry:
    """The fixed geometry of one scene: regions per quadrant and object footprints."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.ids = scene.ids
        self.objects = {o.id: o for o in scene.objects}
        self.regions = {q: quadrant_region(scene.desk, q, DECODE_MARGIN) for q in QUADRANTS}
        self.cones = {r: sector_halfplanes(r) for r in DIRECTIONS}
        self._feasible: dict[tuple, bool] = {}

    def separation(self, a: str, b: str, rel: str, inside: Mapping[str, str]) -> tuple[np.ndarray, float] | None:
        """The layout's preferred clearance for ``dir(a, b) = rel`` as (n, s): n . (p_a - p_b) >= s.

        ``None`` when the pair needs none of its own: exactly one of them stands
        in a container (it clears outsiders through the container).
        """
        ca, cb = inside.get(a), inside.get(b)
        if (ca is not None or cb is not None) and ca != cb:
            return None
        (wa, da), (wb, db) = _footprint(self.objects[a], a in inside), _footprint(self.objects[b], b in inside)
        sx, sy = (wa + wb) / 2 + GAP, (da + db) / 2 + GAP
        r = self.regions[1]
        side = preferred_side(rel, sx, sy, r[2] - r[0], r[3] - r[1])
        n = np.array(SIDES[side])
        return n, (sx if n[0] else sy)

    def _centre_box(self, quad, i: str, inside: Mapping[str, str]) -> tuple[tuple[float, float], tuple[float, float]]:
        """The x and y ranges ``i``'s centre may take in its quadrant (footprint inside it)."""
        x0, y0, x1, y1 = self.regions[quad[i]]
        w, d = _footprint(self.objects[i], i in inside)
        # an object too big for a quadrant is treated as fitting here; the layout will name it
        w, d = min(w, x1 - x0), min(d, y1 - y0)
        return (x0 + w / 2, x1 - w / 2), (y0 + d / 2, y1 - d / 2)

    def pair_realisable(self, quad, a: str, b: str, option: tuple[str, str]) -> bool | None:
        """Whether two objects alone can take ``option`` (the LP's verdict), or ``None`` when too close to call.

        With two objects only the offset p_a - p_b matters, and it ranges over
        a box (the difference of their centre boxes), so realisability is
        whether that box meets the option's half-planes: a convex polygon clip,
        no LP.  The verdict is only given when it holds with every constraint
        moved :data:`_FAST_EPS` either way, far beyond HiGHS's tolerances, so
        it is the verdict the LP gives; otherwise ``None`` (ask the LP).
        """
        if option == _NONE:
            return True  # no constraints
        inside = _inside({(a, b): option})
        (ax, ay), (bx, by) = self._centre_box(quad, a, inside), self._centre_box(quad, b, inside)
        box = ((ax[0] - bx[1], ax[1] - bx[0]), (ay[0] - by[1], ay[1] - by[0]))  # range of p_a - p_b
        if option in (_IN_AB, _IN_BA):
            inner, outer = (a, b) if option == _IN_AB else (b, a)
            hx, hy = self._in_box(inner, outer)
            sign = 1.0 if option == _IN_AB else -1.0  # rows bound p_inner - p_outer = sign (p_a - p_b)
            verdicts = []
            for (lo, hi), h in zip(box, (hx, hy)):
                lo, hi = (lo, hi) if sign > 0 else (-hi, -lo)
                # how far [lo, hi] and [-h, h] overlap (negative: their gap); h may be 0 (same footprint)
                room = min(hi + h, h - lo)
                verdicts.append(None if abs(room) <= _FAST_EPS else room > 0)
            if False in verdicts:
                return False
            return None if None in verdicts else True
        planes = [(nrm, SECTOR_CLEARANCE) for nrm in self.cones[option[0]]]
        sep = self.separation(a, b, option[0], inside)
        if sep is not None:
            planes.append(sep)
        (x0, x1), (y0, y1) = box
        poly = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        if _clip(poly, planes, _FAST_EPS):
            return True
        if not _clip(poly, planes, -_FAST_EPS):
            return False
        return None

    def _lp(self, quad, pairs, members, free_t: bool):
        """The realisability LP: maximise the common clearance t (added to every sector clearance and
        separation); returns (linprog result or None without constraints, row owners, members)."""
        ids = tuple(members)
        k = len(ids)
        col = {i: n for n, i in enumerate(ids)}
        inside = _inside(pairs)
        xb, yb = [], []
        for i in ids:
            bx, by = self._centre_box(quad, i, inside)
            xb.append(bx)
            yb.append(by)
        T = 2 * k
        a_ub: list[np.ndarray] = []
        b_ub: list[float] = []
        owner: list[tuple[str, str]] = []

        def row(coefs: Mapping[int, float], bound: float, pair) -> None:
            r = np.zeros(2 * k + 1)
            for c, v in coefs.items():
                r[c] += v
            a_ub.append(r)
            b_ub.append(bound)
            owner.append(pair)

        for (a, b), o in pairs.items():
            ia, ib = col[a], col[b]
            if o in (_IN_AB, _IN_BA):
                inner, outer = (a, b) if o == _IN_AB else (b, a)
                hx, hy = self._in_box(inner, outer)
                ci, co = col[inner], col[outer]
                for sgn in (1.0, -1.0):
                    row({ci: sgn, co: -sgn}, hx, (a, b))
                    row({k + ci: sgn, k + co: -sgn}, hy, (a, b))
            elif o != _NONE:
                for nrm in self.cones[o[0]]:  # n . (pa - pb) - t >= clearance
                    row({ia: -nrm[0], ib: nrm[0], k + ia: -nrm[1], k + ib: nrm[1], T: 1.0}, -SECTOR_CLEARANCE, (a, b))
                sep = self.separation(a, b, o[0], inside)
                if sep is not None:
                    n, gap = sep
                    row({ia: -n[0], ib: n[0], k + ia: -n[1], k + ib: n[1], T: 1.0}, -gap, (a, b))
        if not a_ub:
            return None, owner, ids
        c = np.zeros(2 * k + 1)
        c[T] = -1.0
        bnds = xb + yb + [(None if free_t else 0.0, MAX_SLACK)]
        res = linprog(c, A_ub=np.array(a_ub), b_ub=np.array(b_ub), bounds=bnds, method="highs")
        return res, owner, ids

    def witness(self, quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]],
                members: Sequence[str] | None = None) -> np.ndarray | None:
        """Centres (one row per member) realising ``pairs`` with ``quad``, or ``None``.

        ``pairs`` (pair -> option) must only name ``members`` (default: every
        object).  The LP maximises a common extra clearance inside the sectors,
        so the witness is interior and tends to satisfy further relations too.
        """
        members = self.ids if members is None else tuple(members)
        res, _, ids = self._lp(quad, pairs, members, False)
        if res is None:  # no constraints: any point of each region
            return np.array([[(self.regions[quad[i]][0] + self.regions[quad[i]][2]) / 2,
                              (self.regions[quad[i]][1] + self.regions[quad[i]][3]) / 2] for i in ids])
        if res.status != 0:
            return None
        k = len(ids)
        return np.c_[res.x[:k], res.x[k:2 * k]]

    def feasible(self, quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]],
                 members: Sequence[str]) -> bool:
        """``witness(quad, pairs, members) is not None``, remembered for this scene: shrinking the
        cores of successive cuts asks about the same subsets again.  Keyed on the exact LP (members,
        their quadrants, pairs in order), so a hit returns what the LP would."""
        key = (tuple(members), tuple(quad[m] for m in members), tuple(pairs.items()))
        hit = self._feasible.get(key)
        if hit is None:
            hit = self._feasible[key] = self.witness(quad, pairs, members) is not None
        return hit

    def conflict(self, quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]],
                 members: Sequence[str]) -> list[tuple[str, str]] | None:
        """The pairs of an unrealisable subset of ``pairs`` (a Farkas certificate), or ``None`` if realisable.

        The LP of :meth:`witness` with the common clearance t free: t < 0 at the
        optimum means the constraints cannot all be met, and the rows with
        non-zero duals alone already force that, so their pairs form an
        unrealisable set.
        """
        res, owner, ids = self._lp(quad, pairs, members, True)
        if res is None:
            return None
        if res.status != 0:  # not expected (t free keeps it feasible): blame every pair
            return sorted(pairs)
        if res.x[-1] >= -1e-9:
            return None
        marg = np.abs(res.ineqlin.marginals)
        return sorted({owner[n] for n in np.flatnonzero(marg > 1e-9)})

    def _in_box(self, inner: str, outer: str) -> tuple[float, float]:
        """Half-extents of the box the inner centre may take around the outer centre."""
        wi, di = _footprint(self.objects[inner], True)
        o = self.objects[outer]
        if o.w is None or o.d is None or (wi, di) == (0.0, 0.0):
            r = self.regions[1]
            return r[2] - r[0], r[3] - r[1]
        return max((o.w - wi) / 2 - IN_CLEARANCE, 0.0), max((o.d - di) / 2 - IN_CLEARANCE, 0.0)

    def holds(self, pos: np.ndarray, a: str, b: str, option: tuple[str, str], ids: Sequence[str],
              inside: Mapping[str, str]) -> bool:
        """Whether the witness ``pos`` (rows following ``ids``) already satisfies ``option`` for (a, b).

        Never for IN: a new content must also clear its container's other contents, so that takes an LP.
        """
        ia, ib = ids.index(a), ids.index(b)
        delta = pos[ia] - pos[ib]
        if option in (_IN_AB, _IN_BA):
            return False
        if option == _NONE:
            return False  # NONE within a quadrant is never realisable
        if not np.all(self.cones[option[0]] @ delta >= SECTOR_CLEARANCE + 1e-9):
            return False
        sep = self.separation(a, b, option[0], inside)
        return sep is None or float(sep[0] @ delta) >= sep[1] + 1e-9


def _inside(pairs: Mapping[tuple[str, str], tuple[str, str]]) -> dict[str, str]:
    """inner -> container for the IN options of ``pairs``."""
    return {a if o == _IN_AB else b: (b if o == _IN_AB else a) for (a, b), o in pairs.items()
            if o in (_IN_AB, _IN_BA)}


def _clip(poly: list[tuple[float, float]], planes, eps: float) -> list[tuple[float, float]]:
    """The convex polygon ``poly`` cut to ``n . p >= c + eps`` for every (n, c) of ``planes`` (maybe empty)."""
    for n, c in planes:
        nx, ny, c = float(n[0]), float(n[1]), float(c) + eps
        out = []
        for i, p in enumerate(poly):
            q = poly[i - 1]
            fp, fq = nx * p[0] + ny * p[1] - c, nx * q[0] + ny * q[1] - c
            if (fp >= 0) != (fq >= 0):  # the edge q -> p crosses the line
                s = fq / (fq - fp)
                out.append((q[0] + s * (p[0] - q[0]), q[1] + s * (p[1] - q[1])))
            if fp >= 0:
                out.append(p)
        poly = out
        if not poly:
            break
    return poly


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
    return _Geometry(scene).witness(relations.quad, pairs) is not None


# --- scores -----------------------------------------------------------------------------

class _Scores:
    """Log-probabilities of quadrants and of pair options, with the raw argmax."""

    def __init__(self, probs: RelationProbs, scene: Scene):
        self.ids = scene.ids
        k = len(self.ids)
        self.pq = np.asarray(probs.quad, dtype=float)
        self.pd = np.asarray(probs.dir, dtype=float)
        self.lq = np.log(np.maximum(self.pq, PROB_FLOOR))
        self.ld = np.log(np.maximum(self.pd, PROB_FLOOR))
        self.raw_quad = {self.ids[i]: QUADRANTS[int(np.argmax(self.pq[i]))] for i in range(k)}
        self.raw_rel = {(self.ids[i], self.ids[j]): RELATIONS[int(np.argmax(self.pd[i, j]))]
                        for i in range(k) for j in range(k) if i != j}
        objects = {o.id: o for o in scene.objects}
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
                self.options[(a, b)] = [(o, float(self.ld[i, j, REL_INDEX[o[0]]] + self.ld[j, i, REL_INDEX[o[1]]]))
                                        for o in opts]

    def score(self, quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]]) -> float:
        idx = {i: n for n, i in enumerate(self.ids)}
        s = sum(float(self.lq[idx[i], quad[i] - 1]) for i in self.ids)
        for (a, b), (rab, rba) in pairs.items():
            s += float(self.ld[idx[a], idx[b], REL_INDEX[rab]] + self.ld[idx[b], idx[a], REL_INDEX[rba]])
        return s

    def changes(self, quad: Mapping[str, int], pairs: Mapping[tuple[str, str], tuple[str, str]]) -> int:
        """How many raw argmax groundings (quadrants, unordered pairs) the decoded scene differs from."""
        n = sum(quad[i] != self.raw_quad[i] for i in self.ids)
        return n + sum((self.raw_rel[(a, b)], self.raw_rel[(b, a)]) != o for (a, b), o in pairs.items())


# --- the study's procedure, and the greedy it generalises ------------------------------

def _greedy(geo: _Geometry, quad: Mapping[str, int],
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
    """The pair option meaning ``rel`` for (a, b) (``forward``) or for (b, a)."""
    if rel in DIRECTIONS:
        opp = DIRECTIONS[(DIRECTIONS.index(rel) + 4) % 8]
        return (rel, opp) if forward else (opp, rel)
    if rel == "IN":
        return _IN_AB if forward else _IN_BA
    return _IN_BA if forward else _IN_AB  # NONE in one quadrant: the other one is IN this one


def _decode_study(sc: _Scores, geo: _Geometry) -> DecodeResult:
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
        queue.append((key, [_option_for(RELATIONS[int(r)], forward) for r in order]))
    # quadrants do not interact: one greedy (and smaller LPs) per quadrant
    pairs = {p: _NONE for p in sc.options}
    unresolved = 0
    for q in QUADRANTS:
        members = [i for i in ids if quad[i] == q]
        if len(members) >= 2:
            got, unres = _greedy(geo, quad, [(p, o) for p, o in queue if quad[p[0]] == q], members)
            pairs.update(got)
            unresolved += unres
    conflicts = sc.changes(quad, pairs)
    return DecodeResult(_to_relations(ids, quad, pairs), conflicts, conflicts - unresolved, "study",
                        sc.score(quad, pairs))


# --- the joint decoder --------------------------------------------------------------------
#
# Exact, in two nested searches.  For a quadrant assignment Q the objective is
#     J(Q) = sum_i log P(quad_i) + sum_{pairs across quadrants} s_NONE + sum_q G(members of q)
# where G(M) is the best realisable choice of options for the pairs of M.  G(M) is at most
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


def _geometry_cuts(geo: _Geometry, quad, local, members) -> list[list[tuple[tuple[str, str], tuple[str, str]]]]:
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
    """G(M): the best realisable options for the pairs of one quadrant's members (cached)."""

    def __init__(self, sc: "_Scores", geo: _Geometry, deadline: float):
        self.sc, self.geo, self.deadline = sc, geo, deadline
        self.rounds = 0  # MILP rounds spent, against MAX_CUT_ROUNDS
        self.cache: dict[tuple[str, ...], tuple[float, dict, bool]] = {}
        # each pair's options within a quadrant (NONE excluded), best first
        self.opts = {p: sorted(((o, s) for o, s in opts if o != _NONE), key=lambda t: -t[1])
                     for p, opts in sc.options.items()}

    @property
    def exhausted(self) -> bool:
        """Whether the decode's work budget (or its safety-net deadline) is spent."""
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
        if _stars_ok(local) and not _geometry_cuts(self.geo, quad, local, members):
            return sum(self.opts[p][0][1] for p in pairs), local, True
        # a MILP over the options: one binary each, IN as stars, geometry as lazy cuts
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
        n = len(cost)
        optimal = True
        while not self.exhausted:
            self.rounds += 1
            left = self.deadline - time.monotonic()
            res = milp(np.array(cost), constraints=[rows.constraint(n)], integrality=np.ones(n),
                       bounds=Bounds(np.zeros(n), np.ones(n)),
                       options={"time_limit": max(left, 0.05), "mip_rel_gap": 1e-9})
            if res.x is None:  # out of time (or nothing realisable): fall back to the greedy
                break
            local = {p: max(zs.items(), key=lambda t: res.x[t[1]])[0] for p, zs in z.items()}
            cuts = _geometry_cuts(self.geo, quad, local, members)
            if not cuts:
                if res.status != 0:
                    optimal = False
                return -float(res.fun), local, optimal
            for cut in cuts:
                # only a cut from the triangle table may be widened to the whole triangle: a three-pair
                # core from the LP (a chain too long for the quadrant, say) may be a triple the table
                # allows, which those rows would not forbid, and the loop would meet it again and again
                if _table_triangle(cut):
                    self._triangle_rows(rows, z, [p for p, _ in cut])
                else:
                    rows.add({z[p][o]: 1.0 for p, o in cut}, ub=len(cut) - 1.0)
        queue = [(p, [o for o, _ in self.opts[p]]) for p in pairs]
        got, unresolved = _greedy(self.geo, quad, queue, members)
        if unresolved:
            packed = _packed_options(self.geo, self.sc, members)
            if packed is not None and _stars_ok(packed) and not _geometry_cuts(self.geo, quad, packed, members):
                got, unresolved = packed, 0
        score = sum(dict(self.sc.options[p])[o] for p, o in got.items()) if not unresolved else -math.inf
        return score, got, False


def _packed_options(geo: _Geometry, sc: "_Scores", members: tuple[str, ...]):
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


def _decode_joint(sc: _Scores, geo: _Geometry) -> DecodeResult:
    ids = sc.ids
    k = len(ids)
    quad0 = dict(sc.raw_quad)
    best_opts = {p: max(opts, key=lambda t: t[1])[0] for p, opts in sc.options.items()}
    # the unconstrained optimum: if it is realisable it is the answer
    if _consistent(geo, quad0, best_opts):
        return _result(sc, quad0, best_opts, 0, True)
    deadline = time.monotonic() + JOINT_TIME_LIMIT
    inner = _Inner(sc, geo, deadline)
    idx = {oid: n for n, oid in enumerate(ids)}
    none = np.zeros((k, k))
    same = np.zeros((k, k))
    for (a, b), opts in sc.options.items():
        d = dict(opts)
        none[idx[a], idx[b]] = none[idx[b], idx[a]] = d[_NONE]
        same[idx[a], idx[b]] = same[idx[b], idx[a]] = max(s for o, s in opts if o != _NONE)
    W = same - none  # the bonus of sharing a quadrant, before geometry
    const = float(np.triu(none, 1).sum())
    lq = sc.lq

    best_sum: dict[tuple[str, ...], float] = {}

    def groups(assign: Sequence[int]) -> list[tuple[str, ...]]:
        """Each quadrant's assigned members, in id order."""
        out: list[list[str]] = [[] for _ in QUADRANTS]
        for i in range(k):
            if assign[i] >= 0:
                out[assign[i]].append(ids[i])
        return [tuple(g) for g in out]

    def loss(members: tuple[str, ...], solve: bool) -> float | None:
        """What geometry costs the members of one quadrant against their pairs' best options.

        A superset of members loses at least as much (restricting a realisable
        scene to fewer objects keeps it realisable), so cached losses of the
        objects assigned so far bound every completion.
        """
        if len(members) < 2:
            return 0.0
        if not solve and members not in inner.cache:
            return None
        g = inner.best(members)[0]
        top = best_sum.get(members)
        if top is None:  # the members' pairs' best options, summed once per member set
            rows = [idx[m] for m in members]
            top = best_sum[members] = float(np.triu(same[np.ix_(rows, rows)], 1).sum())
        return top - g

    def cached_losses(assign: Sequence[int]) -> float:
        return sum(v for m in groups(assign) if len(m) >= 2 and (v := loss(m, False)) is not None)

    def leaf(assign: Sequence[int], r_value: float) -> None:
        """Evaluate J(Q) = R(Q) - sum of losses, solving uncached quadrants only while Q can still win."""
        nonlocal best_val, best_pairs, best_assign, proven
        members = [m for m in groups(assign) if len(m) >= 2]
        known = {m: loss(m, False) for m in members}
        bound = r_value - sum(v for v in known.values() if v is not None)
        if bound <= best_val + 1e-9:
            return
        late = best_pairs is not None and inner.exhausted
        for m in members:
            if known[m] is None:
                if late:  # out of time: only leaves already evaluated cheaply compete
                    return
                known[m] = loss(m, True)
                bound -= known[m]
                if bound <= best_val + 1e-9:
                    return
        pairs: dict[tuple[str, str], tuple[str, str]] = {p: _NONE for p in sc.options}
        ok = True
        for m in members:
            _, local, good = inner.best(m)
            pairs.update(local)
            ok &= good
        best_val, best_pairs, best_assign, proven = bound, pairs, list(assign), ok

    # branch and bound, most confident objects first; the first leaf is the argmax quadrants
    order = sorted(range(k), key=lambda i: -(np.sort(lq[i])[-1] - np.sort(lq[i])[-2]))
    pos_w = np.maximum(W, 0.0)
    assign = [-1] * k
    gain = lq.copy()  # gain[i, q]: lq + bonuses from assigned objects sharing q
    best_val, best_pairs, best_assign, proven = -math.inf, None, None, False
    nodes = 0
    budget_hit = False

    # the free objects at each depth are fixed (``order[depth:]``), so their pairs' bonus is too:
    # computed once here rather than at every node (the same numbers, in the same order)
    free_bonus = [np.triu(pos_w[np.ix_(order[d:], order[d:])], 1).sum() for d in range(k)]

    def rest_bound(depth: int) -> float:
        un = order[depth:]
        if not un:
            return 0.0
        return float(gain[un].max(axis=1).sum() + free_bonus[depth])

    def search(depth: int, fixed: float) -> None:
        nonlocal nodes, budget_hit
        nodes += 1
        if depth == k:
            leaf(assign, const + fixed)
            return
        if nodes > MAX_NODES or inner.exhausted:
            budget_hit = True
            return
        i = order[depth]
        for q in np.argsort(-gain[i], kind="stable"):
            q = int(q)
            assign[i] = q
            col = W[:, i]
            step = gain[i, q]
            gain[:, q] += col
            bound = const + fixed + step + rest_bound(depth + 1)
            if bound > best_val + 1e-9 and (depth + 1 == k or bound - cached_losses(assign) > best_val + 1e-9):
                search(depth + 1, fixed + step)
            gain[:, q] -= col
            assign[i] = -1

    search(0, 0.0)
    if best_pairs is None:
        # nothing realisable within the budget: keep the argmax quadrants and let each quadrant's own
        # fallbacks (greedy, then a row packing) decide its pairs; only if one of them fails, the study's
        # procedure as it is
        pairs = {p: _NONE for p in sc.options}
        argmax = [QUADRANTS.index(quad0[oid]) for oid in ids]
        for m in groups(argmax):
            if len(m) < 2:
                continue
            score, local, _ = inner.best(m)
            if score == -math.inf:
                break
            pairs.update(local)
        else:
            return _result(sc, quad0, pairs, 0, False)
        study = _decode_study(sc, geo)
        return DecodeResult(study.relations, study.conflicts, study.resolved, "joint", study.score, False)
    quad = {ids[i]: QUADRANTS[best_assign[i]] for i in range(k)}
    return _result(sc, quad, best_pairs, 0, proven and not budget_hit)


def _consistent(geo: _Geometry, quad, pairs) -> bool:
    rel = _to_relations(geo.ids, quad, pairs)
    if relation_problems(geo.ids, rel, geo.objects):
        return False
    return geo.witness(quad, {p: o for p, o in pairs.items() if o != _NONE}) is not None


def _result(sc: _Scores, quad, pairs, unresolved: int, exact: bool) -> DecodeResult:
    conflicts = sc.changes(quad, pairs)
    return DecodeResult(_to_relations(sc.ids, quad, pairs), conflicts, conflicts - unresolved, "joint",
                        sc.score(quad, pairs), exact)


# --- entry point ------------------------------------------------------------------------

def decode(probs: RelationProbs, scene: Scene, method: str = "joint") -> DecodeResult:
    """Turn ``probs`` (rows following ``scene.ids``) into complete, consistent relations.

    ``method`` is ``"joint"`` (the exact most probable realisable scene) or
    ``"study"`` (the study's greedy procedure).  Raises ``ValueError`` for an
    unknown method, probabilities for other objects, or invalid probabilities.
    """
    _check(probs, scene, method)
    sc = _Scores(probs, scene)
    geo = _Geometry(scene)
    if scene.k < 2:
        quad = dict(sc.raw_quad)
        return DecodeResult(_to_relations(scene.ids, quad, {}), 0, 0, method, sc.score(quad, {}), method == "joint")
    return _decode_study(sc, geo) if method == "study" else _decode_joint(sc, geo)
