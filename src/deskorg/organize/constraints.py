"""The geometry of relations: sector cones, separation sides, IN fits, consistency rules.

Shared by the decoder (:mod:`deskorg.organize.decoding`), whose "realisable"
is the feasibility of the layout's first LP, and the layout
(:mod:`deskorg.organize.layouts`).
"""

from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import LinearConstraint
from scipy.sparse import coo_matrix

from ..core.domain import (
    DIRECTIONS,
    QUADRANTS,
    RELATIONS,
    DeskObject,
    Relations,
    opposite,
)

#: degrees kept clear of each sector boundary, so that floating-point annotation is unambiguous
ANGLE_MARGIN = 1.0
#: minimum clearance between footprints that are not IN one another (desk units)
GAP = 0.005
#: clearance between a contained footprint and its container's edge
IN_CLEARANCE = 0.001
#: the largest extra gap the layout spreads objects by
MAX_SLACK = 0.05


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


def preferred_side(rel: str, sx: float, sy: float, extent_x: float, extent_y: float) -> str:
    """The one separation side tried first: along the sector's axis, or for a diagonal the cheaper one."""
    sides = separation_sides(rel)
    axis = sector_axis(rel)
    aligned = [k for k in sides if np.dot(SIDES[k], axis) > 0.9]
    if aligned:
        return aligned[0]
    return min((k for k in sides if np.dot(SIDES[k], axis) > 0),
               key=lambda k: (sx / extent_x) if SIDES[k][0] else (sy / extent_y))
