"""The study's placement rules, checked on the server for every submitted scene.

A placement maps each object id of the scene to ``{"x": .., "y": .., "in": null | container id,
"rot": 0 | 90}`` (desk frame, metres, centre of the footprint; ``rot`` 90 turns the object a
quarter turn, swapping its footprint's w and d; ``in`` and ``rot`` may be left out).  It is accepted when

* every object of the scene is placed, and no other id appears;
* every footprint lies on the desk;
* no footprint spans a quadrant line (x = 0 or y = 0; touching is fine);
* no two footprints overlap, except a writing tool standing IN a container
  (``"in"``): it then takes its upright footprint, which must be IN the
  container by the annotator's definition (:func:`deskorg.core.annotation.is_in`),
  and items in the same container may not overlap each other.

The browser enforces the same rules as the participant drags (``static/desk.js``);
this module is the authority.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Sequence

from ..core.annotation import is_in
from ..core.catalogue import is_container, is_writing_tool
from ..core.domain import Desk, DeskObject
from ..core.geometry import overlap_area
from ..core.packing import place_by_quadrant
from ..errors import PlacementRejected  # noqa: F401  (re-exported: defined in deskorg.errors)

#: tolerance for "touching" a line or another footprint (desk units)
EPS = 1e-9


def _name(o: DeskObject) -> str:
    return f"{o.label} ({o.id})" if o.name else o.id


def _finite(v: Any) -> bool:
    """A JSON number that is a finite float (an integer such as 10**400 is not: it has no float)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def catalogue_problems(catalogue: Sequence[DeskObject], desk: Desk) -> list[str]:
    """Why items of ``catalogue`` could never be placed on ``desk`` under these rules (empty: all can).

    An object must fit wholly inside one quadrant (``desk.width / 2`` by
    ``desk.depth / 2``), as it is or turned a quarter turn; a writing tool's
    upright footprint must fit too.
    """
    qw, qd = desk.width / 2, desk.depth / 2

    def fits(w: float, d: float) -> bool:
        return (w <= qw + EPS and d <= qd + EPS) or (d <= qw + EPS and w <= qd + EPS)

    out = []
    for it in catalogue:
        if not fits(it.w, it.d):
            out.append(f"object {it.id}: footprint {it.w:g} x {it.d:g} m does not fit in a quadrant of the "
                       f"{desk.width:g} x {desk.depth:g} m desk (expected at most {qw:g} x {qd:g} m)")
        elif is_writing_tool(it) and not fits(upright(it).w, upright(it).d):
            up = upright(it)
            out.append(f"object {it.id}: upright footprint {up.w:g} x {up.d:g} m does not fit in a quadrant "
                       f"(expected at most {qw:g} x {qd:g} m)")
    return out


def upright(o: DeskObject) -> DeskObject:
    """The object standing up (its ``upright`` footprint, else its smaller side squared)."""
    up = o.extra.get("upright") or [min(o.w, o.d)] * 2
    return replace(o, w=float(up[0]), d=float(up[1]))


def check_placement(objects: Sequence[DeskObject], raw: Any, desk: Desk) -> tuple[dict, list[DeskObject]]:
    """Check ``raw`` (parsed JSON) against the rules for the unplaced ``objects``.

    Returns the clean placement (rounded to 0.1 mm) and the placed objects
    (upright footprints for those IN a container, w and d swapped when turned).  Raises
    :class:`PlacementRejected` listing every problem.
    """
    problems: list[str] = []
    if not isinstance(raw, dict):
        raise PlacementRejected(["positions: expected an object mapping each object id to its position"])
    by_id = {o.id: o for o in objects}
    unknown = [k for k in raw if k not in by_id]
    for k in unknown:
        problems.append(f"unknown object id {str(k)[:40]!r}; this scene has {', '.join(by_id)}")
    missing = [o for o in objects if o.id not in raw]
    if missing:
        problems.append(f"not placed yet: {', '.join(_name(o) for o in missing)}; put every object on the desk")
    clean: dict[str, dict[str, Any]] = {}
    for oid, pos in raw.items():
        if oid not in by_id:
            continue
        o = by_id[oid]
        if not isinstance(pos, dict) or set(pos) - {"x", "y", "in", "rot"} or not {"x", "y"} <= set(pos):
            problems.append(f"{_name(o)}: position {str(pos)[:60]!r} is not {{x, y[, in, rot]}}")
            continue
        x, y, into, rot = pos["x"], pos["y"], pos.get("in"), pos.get("rot", 0)
        if not all(_finite(v) for v in (x, y)):
            problems.append(f"{_name(o)}: x {x!r}, y {y!r} are not finite numbers")
            continue
        if into is not None and not isinstance(into, str):
            problems.append(f"{_name(o)}: in {into!r} is not a container id")
            continue
        if rot not in (0, 90) or isinstance(rot, bool):
            problems.append(f"{_name(o)}: rot {str(rot)[:20]!r} is not 0 or 90")
            continue
        clean[oid] = {"x": round(float(x), 4), "y": round(float(y), 4), "in": into}
        if rot == 90:  # stored only when turned, so an unturned placement reads as before
            clean[oid]["rot"] = 90
    if problems:
        raise PlacementRejected(problems)

    placed: dict[str, DeskObject] = {}
    for oid, pos in clean.items():
        o = by_id[oid]
        into = pos["in"]
        if into is not None:
            c = by_id.get(into)
            if c is None or into == oid:
                problems.append(f"{_name(o)}: in {into[:40]!r} is not another object of this scene")
                continue
            if not is_container(c):
                problems.append(f"{_name(o)}: {_name(c)} is not a container, nothing can go IN it")
                continue
            if not is_writing_tool(o):
                problems.append(f"{_name(o)}: only writing tools can stand IN {_name(c)}")
                continue
            if clean[into]["in"] is not None:
                problems.append(f"{_name(c)} is itself IN something, so {_name(o)} cannot go IN it")
                continue
            o = upright(o)
        elif pos.get("rot") == 90:
            o = replace(o, w=o.d, d=o.w)
        placed[oid] = replace(o, x=pos["x"], y=pos["y"])
    if problems:
        raise PlacementRejected(problems)

    hw, hd = desk.width / 2, desk.depth / 2
    for o in placed.values():
        if not desk.contains(o.x, o.y, o.w, o.d):
            problems.append(f"{_name(o)} is partly off the desk; the desk spans x from {-hw:g} to {hw:g} "
                            f"and y from {-hd:g} to {hd:g}")
        crosses = [axis for axis, c, e in (("x = 0", o.x, o.w), ("y = 0", o.y, o.d))
                   if c - e / 2 < -EPS and c + e / 2 > EPS]
        if crosses:
            problems.append(f"{_name(o)} spans the quadrant line {' and '.join(crosses)}; "
                            "put it wholly inside one quadrant")
    ids = list(placed)
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            oa, ob = placed[a], placed[b]
            if clean[a]["in"] == b or clean[b]["in"] == a:
                inner, outer = (oa, ob) if clean[a]["in"] == b else (ob, oa)
                if not is_in(inner, outer):
                    problems.append(f"{_name(inner)} is not IN {_name(outer)}: drop it onto the container")
                continue
            if overlap_area(oa, ob) > EPS * EPS:
                problems.append(f"{_name(oa)} rests on {_name(ob)}; objects may not be on top of one another "
                                "(only writing tools may stand IN a container)")
    if problems:
        raise PlacementRejected(problems)
    return clean, [placed[o.id] for o in objects]


def sample_placement(objects: Sequence[DeskObject], desk: Desk, rng) -> dict:
    """A random placement that follows the rules, e.g. to simulate participants.

    Each object goes to a random quadrant, laid out in rows there
    (:func:`deskorg.simulate.place_by_quadrant`); writing tools sharing a
    quadrant with a container stand IN it.  Raises
    :class:`deskorg.simulate.PlacementError` when a quadrant's objects do not fit.
    """
    quads = {o.id: int(rng.integers(1, 5)) for o in objects}
    placed = place_by_quadrant(desk, objects, quads, order_key=lambda o: (o.id,), reverse=False, rng=rng, into_container=True)
    return {o.id: {"x": round(o.x, 4), "y": round(o.y, 4),
                   "in": next((c.id for c in placed if c.id != o.id and is_container(c) and is_in(o, c)), None)}
            for o in placed}
