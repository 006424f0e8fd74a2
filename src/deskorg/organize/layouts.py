"""Layout: from decoded relations to goal positions on a desk.

:func:`layout` places every object of a scene so that annotating the result
(:func:`deskorg.core.annotation.relations`) gives back exactly the relations asked
for.  Each quadrant is an independent mixed-integer program solved by SciPy's
HiGHS (:func:`scipy.optimize.milp`):

* variables: each object's centre ``x, y`` and one slack ``t`` (the common
  extra gap between neighbours, maximised so the desk is not cramped);
* the footprint lies inside the quadrant, ``margin`` away from the desk edge
  and the quadrant lines;
* a direction ``dir(a, b) = r`` puts ``a - b`` inside r's compass sector,
  narrowed by :data:`ANGLE_MARGIN` degrees on each side (a sector is a linear
  cone, so this is two linear inequalities);
* two objects that are not IN one another do not overlap: they are separated
  by at least :data:`LAYOUT_GAP` ``+ t`` along x or along y.  First each pair gets
  one side (its sector's main axis; for a diagonal the cheaper one), which
  makes the program an LP; only if that is infeasible does every side the
  sector allows get a binary (the only disjunction, so an exact MILP);
* ``a IN b`` puts a's footprint wholly inside b's (a writing tool stands
  upright: its ``extra["upright"]`` footprint replaces w x d).

Quadrants do not interact (every cross-quadrant pair is NONE), so a K = 30
desk is four problems of about eight objects each.  The result is checked by
re-annotating it, so a returned scene always reproduces the relations.
The geometric helpers here (sector cones, separation sides, IN footprints,
the consistency rules) are shared with :mod:`deskorg.organize.decoding`, whose
"realisable" is exactly the feasibility of the first LP, so every scene it
decodes lays out.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Mapping

import numpy as np
from scipy.optimize import Bounds, milp

from ..core.annotation import annotate_relations
from ..core.domain import (
    QUADRANTS,
    Relations,
    Scene,
)
from ..core.packing import quadrant_region
from ..errors import (
    InputError,
    LayoutError,  # noqa: F401  (re-exported: defined in deskorg.errors)
)
from .constraints import (
    IN_CLEARANCE,
    LAYOUT_GAP,
    MAX_SLACK,
    SIDES,
    Rows,
    centre_span,
    containers,
    in_footprint,
    preferred_side,
    relation_problems,
    sector_halfplanes,
    separation_sides,
)

# --- the layout ------------------------------------------------------------------------

def _sizes(scene: Scene, inside: Mapping[str, str]) -> dict[str, tuple[float, float]]:
    missing = [o.id for o in scene.objects if o.w is None or o.d is None]
    if missing:
        raise LayoutError(f"scene {scene.scene}: objects {', '.join(missing)} have no footprint (w, d); "
                          "layout needs every object's w and d")
    out = {}
    for o in scene.objects:
        out[o.id] = in_footprint(o) if o.id in inside else (float(o.w), float(o.d))
    return out


def _solve_quadrant(scene: Scene, q: int, members: list[str], rel: Relations, inside: Mapping[str, str],
                    size: Mapping[str, tuple[float, float]], margin: float, free_sides: bool,
                    time_limit: float) -> dict[str, tuple[float, float]] | None:
    """Centres for one quadrant's objects, or ``None`` when the program is infeasible.

    With ``free_sides`` every allowed separation side gets a binary (exact);
    without, each pair uses its preferred side and the program is an LP (fast,
    but may miss a layout that exists).
    """
    x0, y0, x1, y1 = quadrant_region(scene.desk, q, margin)
    n = len(members)
    col = {m: i for i, m in enumerate(members)}
    nx = 2 * n + 1  # x's, y's, t
    T = 2 * n
    lo = np.zeros(nx)
    hi = np.zeros(nx)
    for m in members:
        w, d = size[m]
        i = col[m]
        lo[i], hi[i] = centre_span(x0, x1, w)
        lo[n + i], hi[n + i] = centre_span(y0, y1, d)
    lo[T], hi[T] = 0.0, MAX_SLACK
    rows = Rows()
    side_rows: list[tuple[list[tuple[int, float]], float, float]] = []  # (coefs without binary, rhs, big-M)
    groups: list[list[int]] = []
    extent_x, extent_y = x1 - x0, y1 - y0
    for ai, a in enumerate(members):
        for b in members[ai + 1:]:
            ia, ib = col[a], col[b]
            r = rel.dir[(a, b)]
            if r in ("IN", "NONE"):
                inner, outer = (a, b) if r == "IN" else (b, a)
                (wi, di), (wo, do) = size[inner], size[outer]
                ci, co = col[inner], col[outer]
                hx, hy = (wo - wi) / 2 - IN_CLEARANCE, (do - di) / 2 - IN_CLEARANCE
                rows.add({ci: 1.0, co: -1.0}, -hx, hx)
                rows.add({n + ci: 1.0, n + co: -1.0}, -hy, hy)
                continue
            for nrm in sector_halfplanes(r):
                rows.add({ia: nrm[0], ib: -nrm[0], n + ia: nrm[1], n + ib: -nrm[1]}, 0.0)
            # a content clears outsiders through its container; only co-contents need their own clearance
            ca, cb = inside.get(a), inside.get(b)
            if (ca is not None or cb is not None) and ca != cb:
                continue
            sx = (size[a][0] + size[b][0]) / 2 + LAYOUT_GAP
            sy = (size[a][1] + size[b][1]) / 2 + LAYOUT_GAP
            sides = separation_sides(r) if free_sides else (preferred_side(r, sx, sy, extent_x=extent_x, extent_y=extent_y),)
            grp = []
            for side in sides:
                nvec = SIDES[side]
                s = sx if nvec[0] else sy
                coefs = [(ia, nvec[0]), (ib, -nvec[0]), (n + ia, nvec[1]), (n + ib, -nvec[1]), (T, -1.0)]
                if not free_sides:
                    rows.add(coefs, s)
                    continue
                grp.append(len(side_rows))
                side_rows.append((coefs, s, (extent_x if nvec[0] else extent_y) + s + MAX_SLACK))
            if grp:
                groups.append(grp)
    nb = len(side_rows)
    ncols = nx + nb
    for k, (coefs, s, big) in enumerate(side_rows):
        # n.(a - b) - t >= s - M (1 - z)   <=>   n.(a - b) - t - M z >= s - M
        rows.add(list(coefs) + [(nx + k, -big)], s - big)
    for grp in groups:
        rows.add({nx + k: 1.0 for k in grp}, 1.0, 1.0)
    c = np.zeros(ncols)
    c[T] = -1.0  # maximise the common slack
    integrality = np.r_[np.zeros(nx), np.ones(nb)]
    bounds = Bounds(np.r_[lo, np.zeros(nb)], np.r_[hi, np.ones(nb)])
    cons = [rows.constraint(ncols)] if rows.lb else []
    res = milp(c, constraints=cons, integrality=integrality, bounds=bounds,
               options={"time_limit": time_limit, "presolve": True})
    if res.x is None:
        return None
    return {m: (float(res.x[col[m]]), float(res.x[n + col[m]])) for m in members}


def _layout_quadrant(scene: Scene, q: int, members: list[str], rel: Relations, inside: Mapping[str, str],
                     size: Mapping[str, tuple[float, float]], margin: float,
                     time_limit: float) -> dict[str, tuple[float, float]]:
    x0, y0, x1, y1 = quadrant_region(scene.desk, q, margin)
    too_big = [m for m in members if size[m][0] > x1 - x0 or size[m][1] > y1 - y0]
    if x1 <= x0 or y1 <= y0 or too_big:
        raise LayoutError(f"scene {scene.scene}: objects {', '.join(too_big or members)} do not fit in quadrant {q} "
                          f"({max(x1 - x0, 0):g} x {max(y1 - y0, 0):g} after a {margin:g} margin)")
    if len(members) == 1:
        return {members[0]: ((x0 + x1) / 2, (y0 + y1) / 2)}
    # An LP with one separation side per pair usually succeeds; the exact MILP settles the rest.
    pos = _solve_quadrant(scene, q, members, rel, inside, size, margin, False, time_limit)
    if pos is None:
        pos = _solve_quadrant(scene, q, members, rel, inside, size, margin, True, time_limit)
    if pos is None:
        raise LayoutError(f"scene {scene.scene}: objects {', '.join(members)} do not fit in quadrant {q} with the "
                          f"decoded relations ({x1 - x0:g} x {y1 - y0:g} after a {margin:g} margin, gap {LAYOUT_GAP:g})")
    return pos


def layout(scene: Scene, relations: Relations, *, margin: float = 0.02, time_limit: float = 20.0) -> Scene:
    """Place ``scene``'s objects on ``scene.desk`` so that they realise ``relations``.

    Every footprint (w x d; an object IN a container uses its ``extra["upright"]``
    footprint when it has one, and the returned object carries that footprint)
    lies inside its quadrant, ``margin`` from the desk edge and from the
    quadrant lines; footprints do not overlap except an object IN its
    container, which lies wholly inside it.  The returned scene has positions,
    ``relations`` set, polygons dropped, and annotating it gives back exactly
    ``relations``.  Raises :class:`LayoutError` (a ``ValueError``) naming the
    objects when the relations are inconsistent, an object has no w/d, or the
    objects do not fit (or HiGHS finds no layout within ``time_limit`` seconds
    per quadrant, never seen in practice).
    """
    ids = scene.ids
    if margin < 0 or not math.isfinite(margin):
        raise InputError(f"margin {margin!r}: expected a non-negative number")
    objects = {o.id: o for o in scene.objects}
    problems = relation_problems(ids, relations, objects)
    if problems:
        raise LayoutError(f"scene {scene.scene}: relations are not consistent: " + "; ".join(problems))
    inside = containers(ids, relations)
    size = _sizes(scene, inside)
    pos: dict[str, tuple[float, float]] = {}
    for q in QUADRANTS:
        members = [i for i in ids if relations.quad[i] == q]
        if members:
            pos.update(_layout_quadrant(scene, q, members, relations, inside, size, margin, time_limit))
    placed = []
    for o in scene.objects:
        w, d = size[o.id]
        placed.append(replace(o, x=pos[o.id][0], y=pos[o.id][1], w=w, d=d, polygon=None))
    out = scene.with_objects(placed, relations=Relations(quad=dict(relations.quad), dir=dict(relations.dir)))
    got = annotate_relations(out)
    wrong = [f"{a}/{b}: {got.dir[(a, b)]} instead of {r}" for (a, b), r in relations.dir.items() if got.dir[(a, b)] != r]
    wrong += [f"{i}: quadrant {got.quad[i]} instead of {relations.quad[i]}" for i in ids if got.quad[i] != relations.quad[i]]
    if wrong:  # pragma: no cover - a solver tolerance problem, never expected
        raise LayoutError(f"scene {scene.scene}: the layout does not reproduce the relations ({'; '.join(wrong[:5])})")
    return out
