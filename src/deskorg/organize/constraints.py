"""The geometry of relations: sector cones, separation sides, IN fits, consistency rules, realisability.

Shared by the decoder (:mod:`deskorg.organize.decoding`), whose "realisable"
is the feasibility of the layout's first LP, and the layout
(:mod:`deskorg.organize.layouts`).  :class:`Geometry` is one scene's realisability
LP (with a polygon-clip shortcut for two objects and a Farkas core for cuts).
"""

from __future__ import annotations

import itertools
import math
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import LinearConstraint
from scipy.sparse import coo_matrix

from .._deprecated import renamed as _renamed
from ..core.domain import (
    DIRECTIONS,
    QUADRANTS,
    RELATIONS,
    DeskObject,
    Relations,
    Scene,
    opposite,
)
from ..core.packing import quadrant_region
from ._lp import solve as solve_lp

#: degrees kept clear of each sector boundary, so that floating-point annotation is unambiguous
ANGLE_MARGIN = 1.0
#: minimum clearance between the footprints of a laid-out desk that are not IN one another (desk units);
#: the row packing's gap is :data:`deskorg.core.packing.PACKING_GAP`
LAYOUT_GAP = 0.005
#: clearance between a contained footprint and its container's edge
IN_CLEARANCE = 0.001
#: the largest extra gap the layout spreads objects by
MAX_SLACK = 0.05
#: a direction's offset must keep this far (desk units) inside its narrowed sector
SECTOR_CLEARANCE = 1e-3
#: the quadrant margin realisability assumes (the layout's default)
DECODE_MARGIN = 0.02
#: how clearly (desk units) a two-object verdict must hold before it is trusted without the LP
FAST_EPS = 1e-6

# A pair option is (relation of a to b, relation of b to a), for a pair (a, b) in id order.
#: the eight direction options, each with its converse
DIR_OPTIONS = tuple((r, DIRECTIONS[(i + 4) % 8]) for i, r in enumerate(DIRECTIONS))
#: a IN b
OPT_IN_AB = ("IN", "NONE")
#: b IN a
OPT_IN_BA = ("NONE", "IN")
#: no relation (the pair spans two quadrants)
OPT_NONE = ("NONE", "NONE")


def sector_halfplanes(rel: str, angle_margin: float = ANGLE_MARGIN) -> np.ndarray:
    """Two rows ``n`` with ``n @ (dx, dy) >= 0`` iff (dx, dy) lies in ``rel``'s narrowed sector.

    Sector s (counter-clockwise from east) covers angles (45 s - 22.5, 45 s + 22.5];
    ``angle_margin`` degrees are cut from both sides.
    """
    s = DIRECTIONS.index(rel)
    lo = math.radians(45.0 * s - 22.5 + angle_margin)
    hi = math.radians(45.0 * s + 22.5 - angle_margin)
    return np.array([[-math.sin(lo), math.cos(lo)], [math.sin(hi), -math.cos(hi)]])


def sector_axis(rel: str) -> np.ndarray:
    """The unit vector through the middle of ``rel``'s sector."""
    a = math.radians(45.0 * DIRECTIONS.index(rel))
    return np.array([math.cos(a), math.sin(a)])


#: separation sides: unit normal n with n @ (a - b) >= clearance
SIDES = {"R": (1.0, 0.0), "L": (-1.0, 0.0), "A": (0.0, 1.0), "B": (0.0, -1.0)}


def separation_sides(rel: str) -> tuple[str, ...]:
    """The sides (R/L along x, A/B along y) on which a can clear b when ``dir(a, b) = rel``."""
    hit = _SEPARATION_SIDES.get(rel)
    if hit is None:
        hit = _SEPARATION_SIDES[rel] = _separation_sides(rel)
    return hit


_SEPARATION_SIDES: dict[str, tuple[str, ...]] = {}  # the LPs ask for the same few over and over


def _separation_sides(rel: str) -> tuple[str, ...]:
    # the narrowed sector's boundary rays; a side is usable iff one ray points into it
    s = DIRECTIONS.index(rel)
    rays = [np.array([math.cos(math.radians(45.0 * s + sgn * (22.5 - ANGLE_MARGIN))),
                      math.sin(math.radians(45.0 * s + sgn * (22.5 - ANGLE_MARGIN)))]) for sgn in (-1, 1)]
    return tuple(k for k, n in SIDES.items() if max(float(np.dot(n, r)) for r in rays) > 1e-9)


def in_footprint(obj: DeskObject) -> tuple[float, float] | None:
    """(w, d) of ``obj`` standing in a container: ``extra["upright"]`` when given, else w x d."""
    up = obj.extra.get("upright") if obj.extra else None
    if up is not None:
        return float(up[0]), float(up[1])
    if obj.w is None or obj.d is None:
        return None
    return float(obj.w), float(obj.d)


def can_contain(inner: DeskObject, outer: DeskObject) -> bool:
    """Whether ``inner`` (upright if it can stand) fits strictly inside ``outer``'s footprint.

    Unknown footprints (no w/d) do not rule IN out.  Fitting also makes the
    annotator's IN rule hold: a smaller area, wholly on the container.
    """
    fin = in_footprint(inner)
    if fin is None or outer.w is None or outer.d is None:
        return True
    w, d = fin
    return (w <= outer.w - 2 * IN_CLEARANCE and d <= outer.d - 2 * IN_CLEARANCE and w * d < outer.w * outer.d)


def relation_problems(ids: Sequence[str], rel: Relations, objects: Mapping[str, DeskObject] | None = None
                      ) -> list[str]:
    """Everything that makes ``rel`` inconsistent, pair by pair (an empty list when it is consistent).

    Checks completeness, converses (opposite directions, IN <-> NONE, NONE <-> NONE),
    agreement with quadrants (different quadrants -> NONE; same quadrant -> a
    direction or IN), and IN's structure: into at most one container, no
    chains, into a footprint that can hold it (when ``objects`` gives sizes).
    Geometric realisability (cones) is checked by :func:`deskorg.organize.decoding.realisable`.
    """
    problems: list[str] = []
    idset = set(ids)
    missing_q = [i for i in ids if i not in rel.quad]
    if missing_q:
        problems.append(f"no quadrant for {', '.join(missing_q)}")
    for i in ids:
        if i in rel.quad and rel.quad[i] not in QUADRANTS:
            problems.append(f"object {i}: quadrant {rel.quad[i]!r} is not one of 1, 2, 3, 4")
    extra = sorted(set(rel.quad) - idset)
    if extra:
        problems.append(f"quadrants given for unknown objects {', '.join(map(str, extra))}")
    if problems:
        return problems
    container: dict[str, list[str]] = {}
    for ai, a in enumerate(ids):
        for b in ids[ai + 1:]:
            ab, ba = rel.dir.get((a, b)), rel.dir.get((b, a))
            if ab is None or ba is None:
                problems.append(f"pair ({a}, {b}): relation missing")
                continue
            if ab not in RELATIONS or ba not in RELATIONS:
                problems.append(f"pair ({a}, {b}): relation {ab!r}/{ba!r} is not one of {', '.join(RELATIONS)}")
                continue
            same = rel.quad[a] == rel.quad[b]
            if not same:
                if ab != "NONE" or ba != "NONE":
                    problems.append(f"pair ({a}, {b}): {ab}/{ba} across quadrants {rel.quad[a]} and "
                                    f"{rel.quad[b]}, expected NONE")
                continue
            if ab in DIRECTIONS or ba in DIRECTIONS:
                if ab not in DIRECTIONS or ba != opposite(ab):
                    problems.append(f"pair ({a}, {b}): {ab} and {ba} are not opposite directions")
                continue
            if {ab, ba} != {"IN", "NONE"}:
                problems.append(f"pair ({a}, {b}): {ab}/{ba} in one quadrant, expected a direction or IN/NONE")
                continue
            inner, outer = (a, b) if ab == "IN" else (b, a)
            if objects is not None and not can_contain(objects[inner], objects[outer]):
                problems.append(f"{inner} IN {outer}: {inner} does not fit inside {outer}")
            container.setdefault(inner, []).append(outer)
    for inner, outers in container.items():
        if len(outers) > 1:
            problems.append(f"{inner} is IN several objects ({', '.join(outers)}), expected at most one")
        for o in outers:
            if o in container:
                problems.append(f"IN chain: {inner} IN {o} IN {', '.join(container[o])}")
    return problems


def containers(ids: Sequence[str], rel: Relations) -> dict[str, str]:
    """inner id -> its container's id, for a consistent ``rel``."""
    return {a: b for a in ids for b in ids if a != b and rel.dir[(a, b)] == "IN"}


class Rows:
    """Sparse constraint rows ``lb <= A x <= ub`` built one at a time."""

    def __init__(self):
        self.r: list[int] = []
        self.c: list[int] = []
        self.v: list[float] = []
        self.lb: list[float] = []
        self.ub: list[float] = []

    def add(self, coefs: Mapping[int, float] | Sequence[tuple[int, float]], lb: float = -np.inf,
            ub: float = np.inf) -> None:
        row = len(self.lb)
        for col, val in (coefs.items() if isinstance(coefs, dict) else coefs):
            if val != 0.0:
                self.r.append(row)
                self.c.append(col)
                self.v.append(float(val))
        self.lb.append(lb)
        self.ub.append(ub)

    def constraint(self, ncols: int) -> LinearConstraint:
        a = coo_matrix((self.v, (self.r, self.c)), shape=(len(self.lb), ncols)).tocsr()
        return LinearConstraint(a, np.array(self.lb), np.array(self.ub))


def preferred_side(rel: str, sx: float, sy: float, *, extent_x: float, extent_y: float) -> str:
    """The one separation side tried first: along the sector's axis, or for a diagonal the cheaper one."""
    sides = separation_sides(rel)
    axis = sector_axis(rel)
    aligned = [k for k in sides if np.dot(SIDES[k], axis) > 0.9]
    if aligned:
        return aligned[0]
    return min((k for k in sides if np.dot(SIDES[k], axis) > 0),
               key=lambda k: (sx / extent_x) if SIDES[k][0] else (sy / extent_y))


# --- realisability: the layout's first LP ------------------------------------------------

def footprint_size(o: DeskObject, contained: bool) -> tuple[float, float]:
    """The (w, d) an object takes in the layout's LP: its IN footprint when ``contained``, else its own
    (a polygon is :func:`deskorg.core.geometry.footprint`)."""
    if contained:
        f = in_footprint(o)
        if f is not None:
            return f
    return (float(o.w), float(o.d)) if o.w is not None and o.d is not None else (0.0, 0.0)


def centre_span(lo: float, hi: float, size: float) -> tuple[float, float]:
    """The range a centre may take for a ``size`` wide footprint inside [lo, hi], never reversed: a single point
    when it fills it (``lo + size / 2`` can exceed ``hi - size / 2`` by a rounding, bounds no LP solver need
    accept: scipy 1.11-1.14's HiGHS called such an LP infeasible).  The decoder's LP and the layout's MILP both
    take their centre bounds from here."""
    a, b = lo + size / 2, hi - size / 2
    return (a, b) if a <= b else ((lo + hi) / 2, (lo + hi) / 2)


class Geometry:
    """The fixed geometry of one scene: regions per quadrant and object footprints."""

    def __init__(self, scene: Scene):
        self.scene = scene
        self.ids = scene.ids
        self.objects = {o.id: o for o in scene.objects}
        self.regions = {q: quadrant_region(scene.desk, q, DECODE_MARGIN) for q in QUADRANTS}
        self.cones = {r: sector_halfplanes(r) for r in DIRECTIONS}
        self._feasible: dict[tuple, bool] = {}
        self._index = {i: n for n, i in enumerate(self.ids)}
        self._rows: dict[tuple, np.ndarray] = {}  # the LP's rows per pair option
        self._separation: dict[tuple, tuple[np.ndarray, float]] = {}
        self._relax: dict[tuple, np.ndarray] = {}  # surely_infeasible's rows, per object or pair

    def separation(self, a: str, b: str, rel: str, inside: Mapping[str, str]) -> tuple[np.ndarray, float] | None:
        """The layout's preferred clearance for ``dir(a, b) = rel`` as (n, s): n . (p_a - p_b) >= s.

        ``None`` when the pair needs none of its own: exactly one of them stands
        in a container (it clears outsiders through the container).
        """
        ca, cb = inside.get(a), inside.get(b)
        if (ca is not None or cb is not None) and ca != cb:
            return None
        key = (a, b, rel, ca, cb)  # all it depends on (a footprint is its IN one when it has a container)
        hit = self._separation.get(key)
        if hit is None:
            hit = self._separation[key] = self._separation_of(a, b, rel, inside)
        return hit

    def _separation_of(self, a: str, b: str, rel: str, inside: Mapping[str, str]) -> tuple[np.ndarray, float]:
        (wa, da) = footprint_size(self.objects[a], a in inside)
        (wb, db) = footprint_size(self.objects[b], b in inside)
        sx, sy = (wa + wb) / 2 + LAYOUT_GAP, (da + db) / 2 + LAYOUT_GAP
        r = self.regions[1]
        side = preferred_side(rel, sx, sy, extent_x=r[2] - r[0], extent_y=r[3] - r[1])
        n = np.array(SIDES[side])
        return n, (sx if n[0] else sy)

    def _centre_box(self, quad, i: str, inside: Mapping[str, str]) -> tuple[tuple[float, float], tuple[float, float]]:
        """The x and y ranges ``i``'s centre may take in its quadrant (footprint inside it)."""
        x0, y0, x1, y1 = self.regions[quad[i]]
        w, d = footprint_size(self.objects[i], i in inside)
        # an object too big for a quadrant is treated as fitting here; the layout will name it
        w, d = min(w, x1 - x0), min(d, y1 - y0)
        return centre_span(x0, x1, w), centre_span(y0, y1, d)

    def pair_realisable(self, quad, a: str, b: str, option: tuple[str, str]) -> bool | None:
        """Whether two objects alone can take ``option`` (the LP's verdict), or ``None`` when too close to call.

        With two objects only the offset p_a - p_b matters, and it ranges over
        a box (the difference of their centre boxes), so realisability is
        whether that box meets the option's half-planes: a convex polygon clip,
        no LP.  The verdict is only given when it holds with every constraint
        moved :data:`FAST_EPS` either way, far beyond HiGHS's tolerances, so
        it is the verdict the LP gives; otherwise ``None`` (ask the LP).
        """
        if option == OPT_NONE:
            return True  # no constraints
        inside = inside_of({(a, b): option})
        (ax, ay), (bx, by) = self._centre_box(quad, a, inside), self._centre_box(quad, b, inside)
        box = ((ax[0] - bx[1], ax[1] - bx[0]), (ay[0] - by[1], ay[1] - by[0]))  # range of p_a - p_b
        if option in (OPT_IN_AB, OPT_IN_BA):
            inner, outer = (a, b) if option == OPT_IN_AB else (b, a)
            hx, hy = self._in_box(inner, outer)
            sign = 1.0 if option == OPT_IN_AB else -1.0  # rows bound p_inner - p_outer = sign (p_a - p_b)
            verdicts = []
            for (lo, hi), h in zip(box, (hx, hy)):
                lo, hi = (lo, hi) if sign > 0 else (-hi, -lo)
                # how far [lo, hi] and [-h, h] overlap (negative: their gap); h may be 0 (same footprint)
                room = min(hi + h, h - lo)
                verdicts.append(None if abs(room) <= FAST_EPS else room > 0)
            if False in verdicts:
                return False
            return None if None in verdicts else True
        planes = [(nrm, SECTOR_CLEARANCE) for nrm in self.cones[option[0]]]
        sep = self.separation(a, b, option[0], inside)
        if sep is not None:
            planes.append(sep)
        (x0, x1), (y0, y1) = box
        poly = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        if clip_polygon(poly, planes, FAST_EPS):
            return True
        if not clip_polygon(poly, planes, -FAST_EPS):
            return False
        return None

    def _lp(self, quad, pairs, members, free_t: bool):
        """The realisability LP: maximise the common clearance t (added to every sector clearance and
        separation); returns (:class:`~deskorg.organize._lp.LPResult`, linprog's answer, or None without
        constraints; row owners; members)."""
        ids = tuple(members)
        k = len(ids)
        col = {i: n for n, i in enumerate(ids)}
        inside = inside_of(pairs)
        xb, yb = [], []
        for i in ids:
            bx, by = self._centre_box(quad, i, inside)
            xb.append(bx)
            yb.append(by)
        T = 2 * k
        blocks: list[np.ndarray] = []
        where: list[np.ndarray] = []
        owner: list[tuple[str, str]] = []
        for (a, b), o in pairs.items():
            rows = self._lp_rows(a, b, o, inside)
            if len(rows):
                ia, ib = col[a], col[b]
                blocks.append(rows)
                where.append(np.broadcast_to(np.array([ia, ib, k + ia, k + ib, T]), (len(rows), 5)))
                owner.extend([(a, b)] * len(rows))
        if not blocks:
            return None, owner, ids
        rows = np.concatenate(blocks)
        a_ub = np.zeros((len(rows), 2 * k + 1))
        # every row's five columns are distinct, so this writes each coefficient once, as the rows say
        np.add.at(a_ub, (np.arange(len(rows))[:, None], np.concatenate(where)), rows[:, :5])
        b_ub = rows[:, 5]
        c = np.zeros(2 * k + 1)
        c[T] = -1.0
        bnds = np.array(xb + yb + [(-np.inf if free_t else 0.0, MAX_SLACK)], dtype=float)
        return solve_lp(c, a_ub, b_ub, bnds[:, 0], bnds[:, 1]), owner, ids

    def _lp_rows(self, a: str, b: str, o: tuple[str, str], inside: Mapping[str, str]) -> np.ndarray:
        """The LP's rows for option ``o`` of (a, b): each (coefficients on x_a, x_b, y_a, y_b, t; bound)
        of ``row . v <= bound``, remembered per (pair, option, containers of a and b), all they
        depend on."""
        key = (a, b, o, inside.get(a), inside.get(b))
        hit = self._rows.get(key)
        if hit is not None:
            return hit
        rows = []
        if o in (OPT_IN_AB, OPT_IN_BA):
            hx, hy = self._in_box(*((a, b) if o == OPT_IN_AB else (b, a)))
            for sgn in (1.0, -1.0):  # p_inner - p_outer within the IN box
                s = sgn if o == OPT_IN_AB else -sgn
                rows.append((s, -s, 0.0, 0.0, 0.0, hx))
                rows.append((0.0, 0.0, s, -s, 0.0, hy))
        elif o != OPT_NONE:
            for nrm in self.cones[o[0]]:  # n . (pa - pb) - t >= clearance
                rows.append((-nrm[0], nrm[0], -nrm[1], nrm[1], 1.0, -SECTOR_CLEARANCE))
            sep = self.separation(a, b, o[0], inside)
            if sep is not None:
                n, gap = sep
                rows.append((-n[0], n[0], -n[1], n[1], 1.0, -gap))
        hit = self._rows[key] = np.array(rows, dtype=float).reshape(-1, 6)
        return hit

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
        marg = np.abs(res.marginals)
        return sorted({owner[n] for n in np.flatnonzero(marg > 1e-9)})

    def _box_rows(self, quad, i: str, inside: Mapping[str, str]) -> np.ndarray:
        """Rows (axis, u, v, w) of :meth:`surely_infeasible`'s graph bounding ``i``'s centre box along each
        of :data:`RELAX_AXES` (node ``len(ids)`` is the origin)."""
        key = ("box", i, quad[i], i in inside)
        hit = self._relax.get(key)
        if hit is None:
            (x0, x1), (y0, y1) = self._centre_box(quad, i, inside)
            n, o = self._index[i], len(self.ids)
            rows = []
            for axis, (ux, uy) in enumerate(RELAX_AXES):
                hi = max(ux * x0, ux * x1) + max(uy * y0, uy * y1)
                lo = min(ux * x0, ux * x1) + min(uy * y0, uy * y1)
                rows += [(axis, o, n, hi), (axis, n, o, -lo)]
            hit = self._relax[key] = np.array(rows, dtype=float).reshape(-1, 4)
        return hit

    def _pair_rows(self, a: str, b: str, o: tuple[str, str], inside: Mapping[str, str]) -> np.ndarray:
        """Rows (axis, u, v, w), each "z_v - z_u <= w" for z = axis . p, that ``o`` for (a, b) implies."""
        key = (a, b, o, inside.get(a), inside.get(b))
        hit = self._relax.get(key)
        if hit is not None:
            return hit
        ia, ib = self._index[a], self._index[b]
        rows = []
        if o in (OPT_IN_AB, OPT_IN_BA):
            inner, outer = (a, b) if o == OPT_IN_AB else (b, a)
            hx, hy = self._in_box(inner, outer)
            ci, co = self._index[inner], self._index[outer]
            for axis, (ux, uy) in enumerate(RELAX_AXES):
                h = abs(ux) * hx + abs(uy) * hy
                rows += [(axis, co, ci, h), (axis, ci, co, h)]
        elif o != OPT_NONE:
            sep = self.separation(a, b, o[0], inside)
            planes = [(nrm, SECTOR_CLEARANCE) for nrm in self.cones[o[0]]]
            if sep is not None:
                planes.append(sep)
            # d = p_a - p_b ranges over the polygon these half-planes cut; along every u both of the
            # sector's boundary rays point along, it is bounded on that side, at one of its vertices
            verts = []
            for (n1, c1), (n2, c2) in itertools.combinations(planes, 2):
                m = np.array([n1, n2], dtype=float)
                if abs(np.linalg.det(m)) < 1e-12:
                    continue
                p = np.linalg.solve(m, np.array([c1, c2], dtype=float))
                if all(float(np.dot(n, p)) >= c - 1e-12 for n, c in planes):
                    verts.append(p)
            verts = np.array(verts)
            for axis, sign in _cone_sides(o[0]):
                along = verts @ np.array(RELAX_AXES[axis])
                if sign > 0:  # u . d >= its least vertex value
                    rows.append((axis, ia, ib, -float(along.min())))
                else:  # u . d <= its greatest
                    rows.append((axis, ib, ia, float(along.max())))
            if sep is not None:
                n, gap = sep
                axis = RELAX_AXES_X if n[0] else RELAX_AXES_Y
                rows.append((axis, ia, ib, -gap) if n[0] + n[1] > 0 else (axis, ib, ia, -gap))
        hit = self._relax[key] = np.array(rows, dtype=float).reshape(-1, 4)
        return hit

    def surely_infeasible(self, quad, pairs: Mapping[tuple[str, str], tuple[str, str]],
                          members: Sequence[str]) -> bool:
        """True only when :meth:`witness` (``quad``, ``pairs``, ``members``) is ``None``, proven without an LP.

        A relaxation: for each direction u of :data:`RELAX_AXES`, z_i = u . p_i obeys difference
        constraints the LP implies: its centre box's extent along u, an IN box's, a direction's
        (the polygon its sector cone and separation cut, bounded at a vertex along every u both of
        the sector's boundary rays point along) and, along x or y, a separation.  A negative cycle in one of them (Bellman-Ford, each row
        loosened by :data:`RELAX_EPS`, so a cycle of L rows is negative by more than L times that,
        far beyond HiGHS's feasibility tolerance) proves the LP infeasible.  ``False``: ask the LP.
        """
        inside = inside_of(pairs)
        blocks = [self._box_rows(quad, i, inside) for i in members]
        blocks += [self._pair_rows(a, b, o, inside) for (a, b), o in pairs.items()]
        rows = np.concatenate(blocks)
        span = len(self.ids) + 1
        u = (rows[:, 0] * span + rows[:, 1]).astype(np.intp)
        v = (rows[:, 0] * span + rows[:, 2]).astype(np.intp)
        w = rows[:, 3] + RELAX_EPS
        d = np.zeros(span * len(RELAX_AXES))  # a virtual source at distance 0 to every node
        for _ in range(len(members) + 2):  # members + origin nodes per axis: settled within that many rounds
            nd = d.copy()
            np.minimum.at(nd, v, d[u] + w)
            if np.array_equal(nd, d):
                return False
            d = nd
        return True  # still relaxing: a negative cycle

    def _in_box(self, inner: str, outer: str) -> tuple[float, float]:
        """Half-extents of the box the inner centre may take around the outer centre."""
        wi, di = footprint_size(self.objects[inner], True)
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
        if option in (OPT_IN_AB, OPT_IN_BA):
            return False
        if option == OPT_NONE:
            return False  # NONE within a quadrant is never realisable
        if not np.all(self.cones[option[0]] @ delta >= SECTOR_CLEARANCE + 1e-9):
            return False
        sep = self.separation(a, b, option[0], inside)
        return sep is None or float(sep[0] @ delta) >= sep[1] + 1e-9


#: how much each difference row is loosened before a negative cycle is taken as proof of infeasibility
RELAX_EPS = 1e-6


#: the directions u (every 22.5 degrees over a half turn) along which :meth:`Geometry.surely_infeasible`
#: projects the LP into difference constraints; x and y are among them
RELAX_AXES = tuple((math.cos(math.radians(22.5 * n)), math.sin(math.radians(22.5 * n))) for n in range(8))
RELAX_AXES_X, RELAX_AXES_Y = 0, 4


def _cone_sides(rel: str) -> list[tuple[int, float]]:
    """(axis, sign) for each u of :data:`RELAX_AXES` along which both boundary rays of ``rel``'s narrowed
    sector point the same way (sign +1: forward, -1: backward), so that u . (p_a - p_b) is bounded on
    that side."""
    hit = _CONE_SIDES.get(rel)
    if hit is None:
        s = DIRECTIONS.index(rel)
        lo = math.radians(45.0 * s - 22.5 + ANGLE_MARGIN)
        hi = math.radians(45.0 * s + 22.5 - ANGLE_MARGIN)
        rays = np.array([[math.cos(lo), math.sin(lo)], [math.cos(hi), math.sin(hi)]])
        hit = []
        for axis, u in enumerate(RELAX_AXES):
            along = rays @ np.array(u)
            if np.all(along > 1e-9):
                hit.append((axis, 1.0))
            elif np.all(along < -1e-9):
                hit.append((axis, -1.0))
        _CONE_SIDES[rel] = hit
    return hit


_CONE_SIDES: dict[str, list[tuple[int, float]]] = {}


def inside_of(pairs: Mapping[tuple[str, str], tuple[str, str]]) -> dict[str, str]:
    """inner -> container for the IN options of ``pairs``."""
    return {a if o == OPT_IN_AB else b: (b if o == OPT_IN_AB else a) for (a, b), o in pairs.items()
            if o in (OPT_IN_AB, OPT_IN_BA)}


def clip_polygon(poly: list[tuple[float, float]], planes, eps: float) -> list[tuple[float, float]]:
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


# renamed (two GAPs of different sizes, two footprints of different kinds); the old names warn for one release
__getattr__ = _renamed(__name__, {"GAP": "LAYOUT_GAP", "footprint": "footprint_size"})
