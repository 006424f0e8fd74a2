"""Packing footprints into desk quadrants: the shared placement geometry.

Quadrant regions, row packing and the placement of objects by quadrant are
used by the data generators (:mod:`deskorg.datasets`), the decoder and layout
(:mod:`deskorg.organize`) and the study app's placement rules.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable, Sequence

import numpy as np

from .._deprecated import renamed as _renamed
from ..errors import (
    InputError,
    PlacementError,  # noqa: F401  (re-exported: defined in deskorg.errors)
)
from .catalogue import is_container, is_writing_tool
from .domain import Desk, DeskObject

#: clearance from the desk edge and from the quadrant lines (desk units)
MARGIN = 0.02
#: the row packing's gap between neighbouring footprints (the layout LP's clearance is
#: :data:`deskorg.organize.constraints.LAYOUT_GAP`)
PACKING_GAP = 0.01
STUDY_DESK = Desk(1.6, 0.9)


def quadrant_region(desk: Desk, quad: int, margin: float = MARGIN) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) of a quadrant, ``margin`` away from its edges and the centre lines."""
    hw, hd = desk.width / 2, desk.depth / 2
    x0, x1 = (margin, hw - margin) if quad in (1, 4) else (-hw + margin, -margin)
    y0, y1 = (margin, hd - margin) if quad in (1, 2) else (-hd + margin, -margin)
    return x0, y0, x1, y1


def pack_rows(objs: Sequence[DeskObject], region, rng: np.random.Generator | None = None,
              *, reverse: bool = False) -> list[DeskObject]:
    """Place ``objs`` west-to-east (east-to-west if ``reverse``) in rows filling ``region``.

    Rows start at the region's outer (away from the desk centre) y edge.  With
    ``rng`` the spare room is spread randomly between objects and rows (human-like
    variation that keeps the order); without it spacing is even.  Raises
    :class:`PlacementError` when the objects do not fit.
    """
    x0, y0, x1, y1 = region
    width, depth = x1 - x0, y1 - y0
    rows: list[list[DeskObject]] = [[]]
    used = 0.0
    for o in objs:
        need = o.w + (PACKING_GAP if rows[-1] else 0.0)
        if rows[-1] and used + need > width:
            rows.append([])
            need, used = o.w, 0.0
        if o.w > width:
            raise PlacementError(f"object {o.id} ({o.label}) is wider ({o.w:g}) than a quadrant ({width:g})")
        rows[-1].append(o)
        used += need
    row_depths = [max(o.d for o in r) for r in rows]
    spare_y = depth - sum(row_depths) - PACKING_GAP * (len(rows) - 1)
    if spare_y < 0:
        names = ", ".join(o.id for o in objs)
        raise PlacementError(f"objects {names} do not fit in a {width:g} x {depth:g} quadrant")
    # Outer edge first: for the far quadrants (1, 2) rows go north to south.
    far = (y0 + y1) / 2 > 0
    gaps_y = rng.dirichlet(np.ones(len(rows) + 1)) * spare_y if rng is not None else np.r_[np.zeros(len(rows)), spare_y]
    placed: list[DeskObject] = []
    cursor = y1 if far else y0
    for ri, (row, rd) in enumerate(zip(rows, row_depths)):
        cursor += -gaps_y[ri] if far else gaps_y[ri]
        cy = cursor - rd / 2 if far else cursor + rd / 2
        cursor += -(rd + PACKING_GAP) if far else rd + PACKING_GAP
        spare_x = width - sum(o.w for o in row) - PACKING_GAP * (len(row) - 1)
        gaps_x = rng.dirichlet(np.ones(len(row) + 1)) * spare_x if rng is not None \
            else np.full(len(row) + 1, spare_x / (len(row) + 1))
        seq = list(reversed(row)) if reverse else row
        gx = list(reversed(gaps_x[:-1])) if reverse else list(gaps_x[:-1])
        cx = x0
        positions = {}
        for o, g in zip(seq, gx):
            cx += g
            ox = cx + o.w / 2
            cx += o.w + PACKING_GAP
            # Within its row an object may sit anywhere in the row's depth band.
            jitter = (rd - o.d) / 2
            oy = cy + (rng.uniform(-jitter, jitter) if rng is not None and jitter > 0 else 0.0)
            positions[o.id] = (ox, oy)
        placed.extend(o.moved(*positions[o.id]) for o in row)
    return placed


# Offsets (fractions of the container's half-extent) for items standing IN it;
# spread out so that the items' own footprints never overlap each other.
_CUP_SLOTS = ((-0.45, -0.45), (0.45, 0.45), (-0.45, 0.45), (0.45, -0.45), (0.0, 0.0))


def put_in(container: DeskObject, items: Sequence[DeskObject]) -> list[DeskObject]:
    """Stand ``items`` (at most 5) in ``container``, each wholly inside its footprint."""
    out = []
    for (fx, fy), it in zip(_CUP_SLOTS, items):
        up = it.extra.get("upright") or [min(it.w, it.d)] * 2
        it = replace(it, w=float(up[0]), d=float(up[1]))
        out.append(it.moved(container.x + fx * (container.w - it.w) / 2, container.y + fy * (container.d - it.d) / 2))
    return out


def transpose(o: DeskObject) -> DeskObject:
    """The object mirrored in the line x = y (footprint and centre), to pack columns as rows."""
    return replace(o, w=o.d, d=o.w, x=o.y, y=o.x)


def place_by_quadrant(desk: Desk, objects: Sequence[DeskObject], quads: dict[str, int],
                      *, order_key: Callable[[DeskObject], tuple], reverse: bool,
                      rng: np.random.Generator | None, into_container: bool, axis: str = "x") -> list[DeskObject]:
    """Place objects in their assigned quadrants, ordered by ``order_key`` along ``axis``.

    ``axis="x"`` fills rows west to east, ``axis="y"`` columns south to north
    (``reverse`` flips either).  With ``into_container``, writing tools in a
    quadrant that holds a container stand IN it rather than lying in the row.
    """
    if axis not in ("x", "y"):
        raise InputError(f"axis {axis!r}: expected 'x' or 'y'")
    placed: dict[str, DeskObject] = {}
    for q in (1, 2, 3, 4):
        members = [o for o in objects if quads[o.id] == q]
        if not members:
            continue
        cups = [o for o in members if is_container(o)]
        tools = [o for o in members if is_writing_tool(o)] if into_container and cups else []
        tools = tools[: len(_CUP_SLOTS)]
        row = sorted((o for o in members if o not in tools), key=order_key)
        region = quadrant_region(desk, q)
        if axis == "y":  # pack columns as rows of the transposed desk
            x0, y0, x1, y1 = region
            cols = pack_rows([transpose(o) for o in row], (y0, x0, y1, x1), rng, reverse=reverse)
            packed = [transpose(o) for o in cols]
        else:
            packed = pack_rows(row, region, rng, reverse=reverse)
        for o in packed:
            placed[o.id] = o
        if tools:
            for o in put_in(placed[cups[0].id], tools):
                placed[o.id] = o
    return [placed[o.id] for o in objects]


# renamed (two GAPs of different sizes, two footprints of different kinds); the old names warn for one release
__getattr__ = _renamed(__name__, {"GAP": "PACKING_GAP"})
