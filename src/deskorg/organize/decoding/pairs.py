"""The joint decoder's inner search: the best realisable options for the pairs of one quadrant's members
(:class:`PairSearch`, ``G(M)``), by LP, enumeration or a small geometry MILP with lazy cuts."""

from __future__ import annotations

import itertools
import math
import time
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import Bounds, milp

from ...core.annotation import annotate_relations
from ...core.domain import (
    DIRECTIONS,
    Scene,
)
from ...core.packing import PlacementError, pack_rows, transpose
from ..constraints import ANGLE_MARGIN, Geometry, Rows
from ..constraints import OPT_IN_AB as _IN_AB
from ..constraints import OPT_IN_BA as _IN_BA
from ..constraints import OPT_NONE as _NONE
from .scores import (
    CAP_ROUNDS,
    EASTWARD,
    ENUM_MAX_COMBOS,
    ENUM_START_GAP,
    MAX_CUT_ROUNDS,
    MILP_MAX_OPTIONS,
    MILP_NODES,
    Scores,
)
from .study import greedy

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

def triangle_table() -> np.ndarray:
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


TRIANGLES = triangle_table()
DIR_INDEX = {r: i for i, r in enumerate(DIRECTIONS)}


def geometry_cuts(geo: Geometry, quad, local, *, members) -> list[list[tuple[tuple[str, str], tuple[str, str]]]]:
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
        if oab[0] in DIR_INDEX and obc[0] in DIR_INDEX and oac[0] in DIR_INDEX:
            if not TRIANGLES[DIR_INDEX[oab[0]], DIR_INDEX[obc[0]], DIR_INDEX[oac[0]]]:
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


def table_triangle(cut: Sequence[tuple[tuple[str, str], tuple[str, str]]]) -> bool:
    """Whether ``cut`` is pairs (a, b), (b, c), (a, c) with directions the triangle table rules out."""
    if len(cut) != 3:
        return False
    ((a, b), oab), ((b2, c), obc), ((a2, c2), oac) = cut
    if (b2, a2, c2) != (b, a, c) or not all(o[0] in DIR_INDEX for o in (oab, obc, oac)):
        return False
    return not TRIANGLES[DIR_INDEX[oab[0]], DIR_INDEX[obc[0]], DIR_INDEX[oac[0]]]


def stars_ok(local: Mapping[tuple[str, str], tuple[str, str]]) -> bool:
    inside: dict[str, str] = {}
    for (a, b), o in local.items():
        if o in (_IN_AB, _IN_BA):
            inner, outer = (a, b) if o == _IN_AB else (b, a)
            if inner in inside:
                return False
            inside[inner] = outer
    return not any(outer in inside for outer in inside.values())


class PairSearch:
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

    def __init__(self, sc: "Scores", geo: Geometry, deadline: float):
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
            if o1[0] not in DIR_INDEX:
                continue
            for o2, v2 in z[bc].items():
                if o2[0] not in DIR_INDEX:
                    continue
                bad = [v3 for o3, v3 in z[ac].items() if o3[0] in DIR_INDEX
                       and not TRIANGLES[DIR_INDEX[o1[0]], DIR_INDEX[o2[0]], DIR_INDEX[o3[0]]]]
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
        if stars_ok(local):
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
        found = geometry_cuts(self.geo, quad, local, members=members)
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
            combos, total = option_combinations(gaps, t, pair_rules(opts, pairs, members, cuts=cuts))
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
                    alive &= cut_rule(opts, cols, cut)(combos)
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
                if table_triangle(cut):
                    self._triangle_rows(rows, z, [p for p, _ in cut])
                else:
                    rows.add({z[p][o]: 1.0 for p, o in cut}, ub=len(cut) - 1.0)
        return None

    def _fallback(self, members, pairs, quad) -> tuple[float, dict, bool]:
        """The greedy over the pairs, most confident first (then the row packing): realisable, not proven."""
        ranked = sorted(pairs, key=lambda p: -self.opts[p][0][1])
        queue = [(p, [o for o, _ in self.opts[p]]) for p in ranked]
        got, unresolved = greedy(self.geo, quad, queue, members=members)
        if unresolved:
            packed = packed_options(self.geo, self.sc, members)
            if packed is not None and stars_ok(packed) and not geometry_cuts(self.geo, quad, packed, members=members):
                got, unresolved = packed, 0
        score = sum(dict(self.sc.options[p])[o] for p, o in got.items()) if not unresolved else -math.inf
        return score, got, False


def option_combinations(gaps: Sequence[np.ndarray], t: float, rules: Sequence[Sequence]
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


def pair_rules(opts, pairs, members, *, cuts) -> list[list]:
    """The enumeration's rules per column (see :func:`option_combinations`): every direction triangle the
    table allows, IN a set of stars, and no learned geometry cut, each checked at its last pair."""
    col = {p: j for j, p in enumerate(pairs)}
    pos = {m: i for i, m in enumerate(members)}
    rules: list[list] = [[] for _ in pairs]
    dirs = [np.array([DIR_INDEX.get(o[0], -1) for o, _ in op]) for op in opts]
    for a, b, c in itertools.combinations(members, 3):
        js = (col[(a, b)], col[(b, c)], col[(a, c)])

        def triangle(idx, js=js):
            d1, d2, d3 = (dirs[j][idx[:, j]] for j in js)
            return (d1 < 0) | (d2 < 0) | (d3 < 0) | TRIANGLES[np.maximum(d1, 0), np.maximum(d2, 0),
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
        rules[max(col[p] for p, _ in cut)].append(cut_rule(opts, col, cut))
    return rules


def cut_rule(opts, col, cut):
    """A rule (see :func:`pair_rules`) forbidding the rows that choose every pair option of ``cut``."""
    where = [(col[p], [o for o, _ in opts[col[p]]].index(o)) for p, o in cut]

    def rule(idx):
        hit = np.ones(len(idx), dtype=bool)
        for j, k in where:
            hit &= idx[:, j] == k
        return ~hit
    return rule


def packed_options(geo: Geometry, sc: "Scores", members: tuple[str, ...]):
    """A realisable set of pair options for a crowded quadrant, or ``None`` if its objects cannot fit.

    The last resort when the budget ran out and the greedy left pairs unresolved:
    the members are packed in rows (west to east in the order the predictions
    rank them, most often-east last), and the relations of that packing are
    taken.  A packing exists whenever the footprints fit, so a crowded quadrant
    still gets a scene the layout can build, at some cost in probability.
    """
    east = {m: 0.0 for m in members}
    for (a, b) in itertools.combinations(members, 2):
        best = max((t for t in sc.options[(a, b)] if t[0][0] in DIR_INDEX), key=lambda t: t[1], default=None)
        if best is not None:
            dx = EASTWARD.get(best[0][0], 0)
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
    rel = annotate_relations(Scene(scene=geo.scene.scene, objects=tuple(placed), desk=geo.scene.desk)).dir
    options = {(a, b): (rel[(a, b)], rel[(b, a)]) for a, b in itertools.combinations(members, 2)}
    return None if _NONE in options.values() else options


