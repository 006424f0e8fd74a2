"""Top-down pictures of scenes (matplotlib, headless).

:func:`draw_scene` draws one scene onto an axes so that other modules (reports,
the study app, robot plans) can reuse it; :func:`render_scene` and
:func:`render_compare` write PNG files atomically.
"""

from __future__ import annotations

import io
import os
from typing import Sequence

import matplotlib

matplotlib.use("Agg")  # headless: never needs a display
import matplotlib.patheffects as pe  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from .core.annotation import is_in  # noqa: E402
from .core.domain import Scene  # noqa: E402
from .core.files import atomic_write_bytes  # noqa: E402
from .core.geometry import bounds, centre  # noqa: E402
from .errors import InputError  # noqa: E402

#: fill colour per colour attribute (``other`` and unknown are grey)
FILL = {"red": "#d62728", "blue": "#1f77b4", "black": "#333333", "green": "#2ca02c",
        "yellow": "#f2c80f", "other": "#a0a0a0", None: "#d9d9d9"}
# Labels are black with a white halo so that they read on any fill and on the desk.
_HALO = [pe.withStroke(linewidth=2, foreground="white")]


#: the smallest side a box is drawn with, as a fraction of the desk's width
MIN_DRAWN = 0.012


def _free_row(taken: list, cx: float, cy: float, width: float, ha: str, line_h: float) -> float:
    """A label height near ``cy`` whose box does not overlap the labels in ``taken`` (which it joins).

    Tries the height itself, then a line below, above, two below... (at most 8 tries; then the
    original height, so the work stays bounded on a crowded desk).
    """
    x0 = cx - width / 2 if ha == "center" else cx if ha == "left" else cx - width
    x1 = x0 + width
    for k in (0, -1, 1, -2, 2, -3, 3, -4):
        y = cy + k * line_h
        if all(x1 <= a or x0 >= b or abs(y - yy) >= line_h for a, b, yy in taken):
            taken.append((x0, x1, y))
            return y
    taken.append((x0, x1, cy))
    return cy


def draw_scene(ax, scene: Scene, title: str | None = None, labels: bool = True) -> None:
    """Draw ``scene`` top-down on ``ax``: desk to scale, quadrants, footprints, names.

    Objects IN a container are drawn after (on top of) it.  Unplaced objects
    (no x/y and no polygon) are skipped; a polygon without x/y is drawn where it is.
    """
    hw, hd = scene.desk.width / 2, scene.desk.depth / 2
    ax.add_patch(Rectangle((-hw, -hd), 2 * hw, 2 * hd, facecolor="#f3ead8", edgecolor="#8b6f47", lw=1.5))
    ax.axhline(0, color="#8b6f47", lw=0.8, ls="--")
    ax.axvline(0, color="#8b6f47", lw=0.8, ls="--")
    for q, (qx, qy) in {1: (1, 1), 2: (-1, 1), 3: (-1, -1), 4: (1, -1)}.items():
        ax.text(qx * hw * 0.93, qy * hd * 0.9, str(q), ha="center", va="center", fontsize=11,
                color="#8b6f47", alpha=0.7, fontweight="bold")
    placed = [o for o in scene.objects if o.placed or o.polygon is not None]
    holder = {a.id: b for a in placed for b in placed if a.id != b.id and is_in(a, b)}
    inner = set(holder)
    # what stands IN a container is labelled in a stack under it, so no label hides another
    stack = {oid: i for b in placed for i, oid in enumerate(a for a in holder if holder[a].id == b.id)}
    min_side = MIN_DRAWN * scene.desk.width
    # label extents in desk metres at the default figure size (6 in wide at 120 dpi, 6 pt text)
    char_w, line_h = 0.0058 * scene.desk.width, 0.028 * scene.desk.width / 1.6
    taken: list[tuple[float, float, float]] = []
    for o in sorted(placed, key=lambda o: o.id in inner):
        fill = FILL.get(o.color, FILL["other"])
        if o.polygon is not None:
            patch = MplPolygon(o.polygon, closed=True)
        else:
            # a pen 5 mm wide would be a 2-pixel line: draw every box at least MIN_DRAWN of the desk wide
            w, d = max(o.w, min_side), max(o.d, min_side)
            patch = Rectangle((o.x - w / 2, o.y - d / 2), w, d)
        patch.set(facecolor=fill, edgecolor="black", lw=0.6, alpha=0.9, zorder=3 if o.id in inner else 2)
        if o.shape == "cylinder" and o.polygon is None:
            patch.set(joinstyle="round")
        ax.add_patch(patch)
        if labels:
            cx, cy = centre(o)  # x, y, or the polygon's centroid (docs/format.md)
            if o.id in inner:
                cx, _ = centre(holder[o.id])
                cy = bounds(holder[o.id])[1] - 0.012 - 0.028 * stack[o.id]
            # near the desk's left or right edge, anchor the label on the inner side so it stays readable
            ha = "left" if cx < -0.7 * hw else "right" if cx > 0.7 * hw else "center"
            if ha != "center":
                x0, _, x1, _ = bounds(o)
                cx = max(x0, -hw) if ha == "left" else min(x1, hw)
            cy = _free_row(taken, cx, cy, len(o.label) * char_w, ha, line_h)
            ax.text(cx, cy, o.label, ha=ha, va="center",
                    fontsize=6, zorder=4, color="black", path_effects=_HALO, clip_on=False)
    ax.set_xlim(-hw * 1.03, hw * 1.03)
    ax.set_ylim(-hd * 1.06, hd * 1.06)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def scene_png(scene: Scene, title: str | None = None) -> bytes:
    """One scene as PNG bytes."""
    aspect = scene.desk.depth / scene.desk.width
    fig, ax = plt.subplots(figsize=(6, 6 * aspect + 0.4))
    draw_scene(ax, scene, title if title is not None else scene.scene)
    return _png(fig)


#: the longest file name stem :func:`safe_name` makes, in UTF-8 bytes (file systems allow 255)
MAX_NAME_BYTES = 100


def safe_name(scene_id: str) -> str:
    """A file name stem for a scene id, safe on every file system and distinct for distinct ids.

    An id of letters, digits, ``-``, ``_`` and ``.`` (not starting with ``.``) of at most
    :data:`MAX_NAME_BYTES` bytes is its own name; any other id becomes its safe characters (cut to fit)
    followed by ``~`` and a hash of the whole id, so that ``a/b``, ``a?b`` and ``a_b`` stay three files
    (a plain name never holds ``~``).
    """
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in scene_id)
    if safe == scene_id and not safe.startswith(".") and len(safe.encode("utf-8")) <= MAX_NAME_BYTES:
        return safe
    import hashlib

    digest = hashlib.sha256(scene_id.encode("utf-8", "surrogatepass")).hexdigest()[:12]
    stem = safe.lstrip(".").encode("utf-8")[:MAX_NAME_BYTES - 13].decode("utf-8", "ignore")
    return f"{stem}~{digest}"


def png_names(scenes: Sequence[Scene]) -> list[str]:
    """One ``NAME.png`` per scene (:func:`safe_name`); :class:`InputError` naming the ids when two scenes
    would be drawn into one file: the same id twice (from two files), or ids that differ only in case
    (``Desk1``, ``desk1``: one file on a case-insensitive file system)."""
    names, seen = [], {}
    for s in scenes:
        name = safe_name(s.scene) + ".png"
        if name.casefold() in seen:
            other = seen[name.casefold()]
            why = "appears twice" if other == s.scene else f"and scene {other!r} differ only in case"
            raise InputError(f"scene {s.scene!r} {why}: both would be drawn as {name}; expected distinct scene ids")
        seen[name.casefold()] = s.scene
        names.append(name)
    return names


def render_scene(scene: Scene, path: str | os.PathLike, title: str | None = None) -> None:
    """Write one scene's picture to ``path`` (PNG)."""
    atomic_write_bytes(path, scene_png(scene, title))


def compare_png(rows: Sequence[tuple[str, Sequence[Scene]]], col_titles: Sequence[str] | None = None) -> bytes:
    """A grid: one row per (title, scenes), scenes side by side, like the study's Truth/RF/Random figure."""
    if not rows or not rows[0][1]:
        raise ValueError("compare: expected at least one row with at least one scene")
    ncols = max(len(s) for _, s in rows)
    d0 = rows[0][1][0].desk
    fig, axes = plt.subplots(len(rows), ncols, squeeze=False,
                             figsize=(2.8 * ncols + 0.8, 2.8 * d0.depth / d0.width * len(rows) + 0.6))
    for r, (title, scenes) in enumerate(rows):
        for c in range(ncols):
            ax = axes[r][c]
            if c < len(scenes):
                head = (col_titles[c] if col_titles else scenes[c].scene) if r == 0 else None
                draw_scene(ax, scenes[c], head, labels=ncols <= 6)
            else:
                ax.axis("off")
        axes[r][0].set_ylabel(title, fontsize=10, rotation=90)
    fig.tight_layout()
    return _png(fig)


def render_compare(files: Sequence[tuple[str, Sequence[Scene]]], path: str | os.PathLike,
                   max_scenes: int = 5) -> list[str]:
    """Draw the scenes that all ``files`` share (up to ``max_scenes``) in one grid; returns their ids.

    ``files`` is a list of (title, scenes).  Raises ``ValueError`` when the
    files have no scene id in common.
    """
    common = [s.scene for s in files[0][1]]
    for _, scenes in files[1:]:
        ids = {s.scene for s in scenes}
        common = [c for c in common if c in ids]
    if not common:
        raise ValueError("compare: the files share no scene id, so nothing can be drawn side by side")
    chosen = common[:max_scenes]
    rows = [(title, [next(s for s in scenes if s.scene == sid) for sid in chosen]) for title, scenes in files]
    atomic_write_bytes(path, compare_png(rows, chosen))
    return chosen
