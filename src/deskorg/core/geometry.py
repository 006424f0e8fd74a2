"""Footprint geometry in the desk frame.

Axis-aligned boxes (``w x d`` around the centre) are handled in closed form;
polygon footprints (hand-drawn masks) go through shapely, which copes with
non-convex outlines.
"""

from __future__ import annotations

import math

from shapely.geometry import Polygon, box

from ..errors import InputError
from .domain import DIRECTIONS, DeskObject


def centre(obj: DeskObject) -> tuple[float, float]:
    """The object's centre: ``x, y`` when given, else its polygon's centroid."""
    if obj.x is not None and obj.y is not None:
        return float(obj.x), float(obj.y)
    if obj.polygon is not None:
        c = Polygon(obj.polygon).centroid
        return float(c.x), float(c.y)
    raise InputError(f"object {obj.id}: not placed (no x/y and no polygon)")


def footprint(obj: DeskObject) -> Polygon:
    """The object's footprint as a shapely polygon."""
    if obj.polygon is not None:
        poly = Polygon(obj.polygon)
        return poly if poly.is_valid else poly.buffer(0)
    x, y = centre(obj)
    if obj.w is None or obj.d is None:
        raise InputError(f"object {obj.id}: footprint needs w and d, or a polygon")
    return box(x - obj.w / 2, y - obj.d / 2, x + obj.w / 2, y + obj.d / 2)


def _box(obj: DeskObject) -> tuple[float, float, float, float] | None:
    if obj.polygon is not None or obj.w is None or obj.d is None or obj.x is None or obj.y is None:
        return None
    return (obj.x - obj.w / 2, obj.y - obj.d / 2, obj.x + obj.w / 2, obj.y + obj.d / 2)


def area(obj: DeskObject) -> float:
    """Footprint area."""
    b = _box(obj)
    if b is not None:
        return (b[2] - b[0]) * (b[3] - b[1])
    return float(footprint(obj).area)


def overlap_area(a: DeskObject, b: DeskObject) -> float:
    """Area of the intersection of two footprints (0 when they only touch)."""
    ba, bb = _box(a), _box(b)
    if ba is not None and bb is not None:
        w = min(ba[2], bb[2]) - max(ba[0], bb[0])
        d = min(ba[3], bb[3]) - max(ba[1], bb[1])
        return w * d if w > 0 and d > 0 else 0.0
    return float(footprint(a).intersection(footprint(b)).area)


def bounds(obj: DeskObject) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) of the footprint."""
    b = _box(obj)
    return b if b is not None else tuple(float(v) for v in footprint(obj).bounds)


def quadrant(x: float, y: float) -> int:
    """Quadrant of a point: 1 = x>=0,y>=0 (far right), 2 = far left, 3 = near left, 4 = near right."""
    if y >= 0:
        return 1 if x >= 0 else 2
    return 3 if x < 0 else 4


def _sector(dx: float, dy: float) -> int:
    # Sector s covers angles (45s - 22.5, 45s + 22.5] counter-clockwise from east.
    theta = math.degrees(math.atan2(dy, dx))
    return math.ceil((theta - 22.5) / 45.0) % 8


def direction(dx: float, dy: float) -> str | None:
    """8-way compass direction of the offset (dx, dy); ``None`` for a zero offset.

    Offsets in the lower half-plane are computed as the opposite of their
    negation, so ``direction(-dx, -dy)`` is always exactly the opposite of
    ``direction(dx, dy)`` even on sector boundaries, where floating-point
    ``atan2`` alone could disagree by one ulp.
    """
    if dx == 0 and dy == 0:
        return None
    if dy < 0 or (dy == 0 and dx < 0):
        return DIRECTIONS[(_sector(-dx, -dy) + 4) % 8]
    return DIRECTIONS[_sector(dx, dy)]
