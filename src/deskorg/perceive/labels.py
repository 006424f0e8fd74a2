"""Label placement for the perception overlay: labels that do not hide each other (pure Python).

:func:`place_labels` puts each label box at its anchor (an object's centre) when it fits there, else at
the nearest of a ring of positions around it (above, below, beside, diagonal, at growing distances)
that overlaps no label placed before it and stays inside the picture; among those, one that covers
the fewest other objects (``obstacles``: each label's own object is not one).  Labels are placed in
the order given, so the caller decides who keeps its place (the overlay: smaller objects first, whose
labels have the least room).  Where every candidate overlaps a label, the one overlapping least is taken.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["place_labels"]

Box = tuple[float, float, float, float]  # x0, y0, x1, y1

#: space kept between two labels, pixels
GAP = 2.0
#: rings of candidate positions, in label heights from the anchor
RINGS = (1.0, 2.0, 3.0, 4.5, 6.0, 8.0)


def _overlap(a: Box, b: Box) -> float:
    w = min(a[2], b[2]) - max(a[0], b[0]) + GAP
    h = min(a[3], b[3]) - max(a[1], b[1]) + GAP
    return w * h if w > 0 and h > 0 else 0.0


def _candidates(x: float, y: float, w: float, h: float) -> list[tuple[float, float]]:
    """Top-left corners for a ``w`` x ``h`` box round the anchor (x, y), nearest first."""
    out = [(x - w / 2, y - h / 2)]
    for r in RINGS:
        d = r * h
        for dx, dy in ((0, -1), (0, 1), (1, 0), (-1, 0), (1, -1), (-1, -1), (1, 1), (-1, 1)):
            out.append((x - w / 2 + dx * (w / 2 + d), y - h / 2 + dy * d))
    return out


def place_labels(anchors: Sequence[tuple[float, float]], sizes: Sequence[tuple[float, float]],
                 width: float, height: float, obstacles: Sequence[Box] | None = None) -> list[Box]:
    """One box (x0, y0, x1, y1) per label, in the order given, that overlaps no earlier box where any
    candidate position allows, and lies inside the ``width`` x ``height`` picture where it fits.

    ``obstacles[i]`` is label i's object (x0, y0, x1, y1): a label free of other labels prefers, nearest
    first, a place that covers no other object, else the one covering least of them.
    """
    placed: list[Box] = []
    obstacles = list(obstacles) if obstacles is not None else []
    for i, ((x, y), (w, h)) in enumerate(zip(anchors, sizes, strict=True)):
        others = [b for j, b in enumerate(obstacles) if j != i]
        best, best_key = None, None
        for cx, cy in _candidates(x, y, w, h):
            cx = min(max(cx, 0.0), max(width - w, 0.0))
            cy = min(max(cy, 0.0), max(height - h, 0.0))
            box = (cx, cy, cx + w, cy + h)
            key = (sum(_overlap(box, p) for p in placed), sum(_overlap(box, b) for b in others))
            if key == (0, 0):
                best = box
                break
            if best_key is None or key < best_key:
                best, best_key = box, key
        placed.append(best)
    return placed
