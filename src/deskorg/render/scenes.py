"""Top-down pictures of scenes (matplotlib, headless).

:func:`draw_scene` draws one scene onto an axes so that other modules (reports,
the study app, robot plans) can reuse it; :func:`render_scene` and
:func:`render_compare` write PNG files atomically.

Every picture is drawn for reading: labels never overlap each other (each
name goes beside its object, with a thin leader line when it had to move
away; when the names do not fit, the objects get numbers and the figure a
table of them), labels are at least :data:`LABEL_PT` points and every box at
least :data:`MIN_MARKER_PX` pixels on its shorter side.  Figures are built on
matplotlib's object API (``Figure`` and an Agg canvas): no pyplot, no global
state.
"""

from __future__ import annotations

import io
import math
import os
from typing import Mapping, Sequence

from ..core.annotation import is_in
from ..core.domain import Scene
from ..core.files import atomic_write_bytes
from ..core.geometry import bounds
from ..errors import InputError
from ..experiments.palette import MODEL_COLOURS

#: fill colour per colour attribute (``other`` and unknown are grey)
FILL = {"red": "#d62728", "blue": "#1f77b4", "black": "#333333", "green": "#2ca02c",
        "yellow": "#f2c80f", "other": "#a0a0a0", None: "#d9d9d9"}

#: the resolution every PNG is written at (dots per inch)
DPI = 120
#: label font size in points (7 pt at 120 dpi: letters about 9 px tall)
LABEL_PT = 7
#: the smallest side a box is drawn with, as a fraction of the desk's width ...
MIN_DRAWN = 0.012
#: ... and in pixels of the written picture, whichever is larger (no box is a 1-px sliver)
MIN_MARKER_PX = 6
#: the farthest a name may move from its object, in label heights, before the picture numbers its objects
MAX_NAME_SHIFT = 4
_GID_LABEL, _GID_KEY, _GID_LEGEND = "deskorg-label", "deskorg-key", "deskorg-legend"


def _halo():
    import matplotlib.patheffects as pe

    # black labels with a white halo read on any fill and on the desk
    return [pe.withStroke(linewidth=2, foreground="white")]


def new_figure(figsize: tuple[float, float]):
    """A matplotlib ``Figure`` on its own Agg canvas at :data:`DPI` (no pyplot, no global backend)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def _renderer(fig):
    canvas = fig.canvas
    if not hasattr(canvas, "get_renderer"):
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        canvas = FigureCanvasAgg(fig)
    return canvas.get_renderer()


class Labeller:
    """Places text boxes on a figure so that no two overlap.

    One per figure: every label, key number, quadrant number and legend placed through it is kept
    out of the others' boxes (pixel boxes from the renderer's own text extents).
    """

    def __init__(self, fig):
        self.fig = fig
        self.renderer = _renderer(fig)
        self.taken: list[tuple[float, float, float, float]] = []  # pixel boxes of placed text
        self.keys: dict[str, int] = {}  # label -> number, shared by every axes of the figure

    def extent(self, text: str, fontsize: float, weight: str = "normal") -> tuple[float, float]:
        """(width, height) in pixels of ``text`` at ``fontsize``."""
        from matplotlib.text import Text

        t = Text(0, 0, text, fontsize=fontsize, fontweight=weight, figure=self.fig)
        bb = t.get_window_extent(self.renderer)
        return bb.width, bb.height

    def free(self, box, inside=None) -> bool:
        x0, y0, x1, y1 = box
        if inside is not None and (x0 < inside[0] or y0 < inside[1] or x1 > inside[2] or y1 > inside[3]):
            return False
        return all(x1 <= a or x0 >= c or y1 <= b or y0 >= d for a, b, c, d in self.taken)

    def take(self, box) -> None:
        self.taken.append(tuple(box))


def _gap(a, b) -> float:
    """The distance in pixels between two boxes (0 when they touch or overlap)."""
    dx = max(a[0] - b[2], b[0] - a[2], 0.0)
    dy = max(a[1] - b[3], b[1] - a[3], 0.0)
    return math.hypot(dx, dy)


def _overlaps(box, boxes) -> bool:
    x0, y0, x1, y1 = box
    return any(not (x1 <= a or x0 >= c or y1 <= b or y0 >= d) for a, b, c, d in boxes)


def _candidates(obj_box, w: float, h: float, reach: float):
    """Label centres around ``obj_box`` (pixels): touching its sides first, then farther out in 16 directions."""
    ox0, oy0, ox1, oy1 = obj_box
    cx, cy = (ox0 + ox1) / 2, (oy0 + oy1) / 2
    pad = 2.0
    yield cx + (ox1 - ox0) / 2 + pad + w / 2, cy  # right
    yield cx - (ox1 - ox0) / 2 - pad - w / 2, cy  # left
    yield cx, cy + (oy1 - oy0) / 2 + pad + h / 2  # above
    yield cx, cy - (oy1 - oy0) / 2 - pad - h / 2  # below
    for sx in (1, -1):
        for sy in (1, -1):
            yield cx + sx * ((ox1 - ox0) / 2 + pad + w / 2), cy + sy * ((oy1 - oy0) / 2 + pad + h / 2)
    r = h
    while r <= reach:
        for k in range(16):
            a = 2 * math.pi * k / 16
            yield (cx + math.cos(a) * ((ox1 - ox0) / 2 + pad + w / 2 + r),
                   cy + math.sin(a) * ((oy1 - oy0) / 2 + pad + h / 2 + r))
        r += h / 2


def _place(lab: Labeller, items, fontsize: float, reach: float, inside, strict_only: bool):
    """Place each (text, object pixel box, boxes it may touch) of ``items``; the placements, or None.

    A placement is (text, centre x, centre y, object box, label box).  A strict place covers no other
    object and is nearer its own object than any other (objects IN one another excepted), so a reader
    cannot pin the label on the wrong object; other labels are always avoided.  With ``strict_only``
    a label that finds no strict place within ``reach`` pixels fails the whole call (and nothing is
    kept); otherwise the search relaxes, then goes on outward until a place is found.
    """
    placed = []
    for text, obj_box, kin in items:
        w, h = lab.extent(text, fontsize)
        w, h = w + 2, h + 1  # the halo
        others = [b for _, b, _ in items if b is not obj_box and b not in kin]
        spot = None
        for strict in ((True,) if strict_only else (True, False)):
            for x, y in _candidates(obj_box, w, h, reach if strict else max(reach, 40 * h)):
                box = (x - w / 2, y - h / 2, x + w / 2, y + h / 2)
                if not lab.free(box, inside):
                    continue
                if strict and (_overlaps(box, others) or any(_gap(box, b) < _gap(box, obj_box) + 2 for b in others)):
                    continue
                spot = (x, y, box)
                break
            if spot:
                break
        if spot is None:
            if strict_only:
                for p in placed:
                    lab.taken.remove(p[4])
                return None
            x, y = (obj_box[0] + obj_box[2]) / 2, (obj_box[1] + obj_box[3]) / 2
            spot = (x, y, (x - w / 2, y - h / 2, x + w / 2, y + h / 2))
        lab.take(spot[2])
        placed.append((text, spot[0], spot[1], obj_box, spot[2]))
    return placed


def _beside(label, obj) -> bool:
    """Whether a label box sits right beside its object's box, along one side (no leader line needed)."""
    side_by_side = label[1] < obj[3] and label[3] > obj[1] and _gap(label, obj) <= 3
    above_below = label[0] < obj[2] and label[2] > obj[0] and _gap(label, obj) <= 3
    return side_by_side or above_below


def _draw_labels(ax, placed, gid: str, fontsize: float, always_lead=(), order=()) -> None:
    """Draw placed labels; a leader line joins each to its object unless it sits right beside it."""
    inv = ax.transData.inverted()
    for i, (text, x, y, obj_box, box) in enumerate(placed):
        dx, dy = inv.transform((x, y))
        lead = order[i].id in always_lead if order else False
        if lead or not _beside(box, obj_box):  # a leader line from the object's edge to the label
            ox, oy = (obj_box[0] + obj_box[2]) / 2, (obj_box[1] + obj_box[3]) / 2
            ex = min(max(x, obj_box[0]), obj_box[2])
            ey = min(max(y, obj_box[1]), obj_box[3])
            lx = min(max(ox, box[0]), box[2])
            ly = min(max(oy, box[1]), box[3])
            (a, b), (c, d) = inv.transform((ex, ey)), inv.transform((lx, ly))
            ax.plot([a, c], [b, d], color="#555555", lw=0.6, zorder=4, solid_capstyle="round")
        ax.text(dx, dy, text, ha="center", va="center", fontsize=fontsize, zorder=5, color="black",
                path_effects=_halo(), gid=gid, clip_on=False)


def draw_scene(ax, scene: Scene, title: str | None = None, *, labels: bool = True,
               labeller: Labeller | None = None) -> None:
    """Draw ``scene`` top-down on ``ax``: desk to scale, quadrants, footprints, names.

    Objects IN a container are drawn after (on top of) it.  Unplaced objects
    (no x/y and no polygon) are skipped; a polygon without x/y is drawn where it is.
    Names go beside their objects and never overlap (see the module docstring);
    when they do not fit, objects get numbers that ``labeller.keys`` maps to
    names (:func:`draw_key` writes that table).  Pass one ``labeller`` for every
    axes of a figure; draw the scene after the figure's layout is final.
    """
    from matplotlib.patches import Polygon as MplPolygon
    from matplotlib.patches import Rectangle

    lab = labeller or Labeller(ax.figure)
    hw, hd = scene.desk.width / 2, scene.desk.depth / 2
    ax.set_xlim(-hw * 1.03, hw * 1.03)
    ax.set_ylim(-hd * 1.06, hd * 1.06)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    ax.apply_aspect()  # the pixel scale below is the final one
    (px0, py0), (px1, _) = ax.transData.transform([(0, 0), (1, 0)])
    px_per_m = px1 - px0
    ax.add_patch(Rectangle((-hw, -hd), 2 * hw, 2 * hd, facecolor="#f3ead8", edgecolor="#8b6f47", lw=1.5))
    ax.axhline(0, color="#8b6f47", lw=0.8, ls="--")
    ax.axvline(0, color="#8b6f47", lw=0.8, ls="--")
    qsize = 11 if px_per_m * hw > 200 else 8
    for q, (qx, qy) in {1: (1, 1), 2: (-1, 1), 3: (-1, -1), 4: (1, -1)}.items():
        t = ax.text(qx * hw * 0.95, qy * hd * 0.9, str(q), ha="center", va="center", fontsize=qsize,
                    color="#8b6f47", alpha=0.7, fontweight="bold", gid="deskorg-quadrant")
        lab.take(tuple(t.get_window_extent(lab.renderer).extents))
    placed = [o for o in scene.objects if o.placed or o.polygon is not None]
    holder = {a.id: b for a in placed for b in placed if a.id != b.id and is_in(a, b)}
    inner = set(holder)
    min_side = max(MIN_DRAWN * scene.desk.width, MIN_MARKER_PX / px_per_m)
    boxes = []
    for o in sorted(placed, key=lambda o: o.id in inner):
        fill = FILL.get(o.color, FILL["other"])
        if o.polygon is not None:
            patch = MplPolygon(o.polygon, closed=True)
            x0, y0, x1, y1 = bounds(o)
        else:
            # a pen 5 mm wide would be a 2-pixel line: every box is at least min_side on each side
            w, d = max(o.w, min_side), max(o.d, min_side)
            x0, y0, x1, y1 = o.x - w / 2, o.y - d / 2, o.x + w / 2, o.y + d / 2
            patch = Rectangle((x0, y0), w, d)
        patch.set(facecolor=fill, edgecolor="black", lw=0.6, alpha=0.9, zorder=3 if o.id in inner else 2)
        if o.shape == "cylinder" and o.polygon is None:
            patch.set(joinstyle="round")
        ax.add_patch(patch)
        (a, b), (c, d) = ax.transData.transform([(x0, y0), (x1, y1)])
        boxes.append((o, (a, b, c, d)))
    if not labels or not boxes:
        return
    inside = tuple(ax.get_window_extent(lab.renderer).extents)
    # containers before what is IN them, the rest left to right
    order = sorted(boxes, key=lambda ob: (ob[0].id in inner, ob[1][0]))
    box_of = {o.id: b for o, b in boxes}
    kin = {o.id: [box_of[a] for a, c in holder.items() if c.id == o.id]
           + ([box_of[holder[o.id].id]] if o.id in holder else []) for o, _ in boxes}
    _, h = lab.extent("Ag", LABEL_PT)
    names = _place(lab, [(o.label, b, kin[o.id]) for o, b in order], LABEL_PT, MAX_NAME_SHIFT * h, inside,
                   strict_only=True)
    if names is not None:
        _draw_labels(ax, names, _GID_LABEL, LABEL_PT, always_lead=inner, order=[o for o, _ in order])
        return
    for o, _ in order:  # crowded: numbers here, names in the figure's table
        lab.keys.setdefault(o.label, len(lab.keys) + 1)
    nums = _place(lab, [(str(lab.keys[o.label]), b, kin[o.id]) for o, b in order], LABEL_PT, 3 * h, inside,
                  strict_only=False)
    _draw_labels(ax, nums, _GID_KEY, LABEL_PT, always_lead=inner, order=[o for o, _ in order])


def draw_key(fig, lab: Labeller) -> None:
    """The table of numbered objects (``lab.keys``) under everything drawn so far, in as many columns as fit."""
    if not lab.keys:
        return
    fig.canvas.draw()  # every artist's final extent
    entries = [f"{n}  {name}" for name, n in sorted(lab.keys.items(), key=lambda kv: kv[1])]
    widest = max(lab.extent(e, LABEL_PT)[0] for e in entries) + 12
    _, h = lab.extent("Ag", LABEL_PT)
    drawn = [a.get_window_extent(lab.renderer) for a in fig.get_children() if a.get_visible()]
    drawn += [t.get_window_extent(lab.renderer) for ax in fig.axes for t in ax.texts]
    bottom = min(b.y0 for b in drawn)
    left = min(b.x0 for b in drawn)
    width = max(b.x1 for b in drawn) - left
    ncol = max(1, int(width // widest))
    rows = -(-len(entries) // ncol)
    top = bottom - 0.6 * h
    head = fig.text(left / fig.bbox.width, top / fig.bbox.height, "objects:", fontsize=LABEL_PT,
                    fontweight="bold", va="top", ha="left", gid=_GID_LEGEND)
    top -= head.get_window_extent(lab.renderer).height + 0.3 * h
    for c in range(ncol):
        chunk = entries[c * rows:(c + 1) * rows]
        if chunk:
            t = fig.text((left + c * widest) / fig.bbox.width, top / fig.bbox.height, "\n".join(chunk),
                         fontsize=LABEL_PT, va="top", ha="left", linespacing=1.3, gid=_GID_LEGEND)
            lab.take(tuple(t.get_window_extent(lab.renderer).extents))


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight")
    return buf.getvalue()


def scene_figure(scene: Scene, title: str | None = None):
    """The figure :func:`scene_png` writes (for callers that add to it, and for tests)."""
    aspect = scene.desk.depth / scene.desk.width
    fig = new_figure((6, 6 * aspect + 0.4))
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.96 * 6 * aspect / (6 * aspect + 0.4)))
    lab = Labeller(fig)
    draw_scene(ax, scene, title if title is not None else scene.scene, labeller=lab)
    draw_key(fig, lab)
    return fig


def scene_png(scene: Scene, title: str | None = None) -> bytes:
    """One scene as PNG bytes."""
    return _png(scene_figure(scene, title))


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


#: the note a compare figure's row titled "random" carries unless the caller gives its own
RANDOM_NOTE = ("random: the study's baseline draws every relation at random, so its desks may overlap or put an "
               "object inside one that cannot hold it; no one would keep such a desk")


def compare_figure(rows: Sequence[tuple[str, Sequence[Scene]]], col_titles: Sequence[str] | None = None,
                   notes: Mapping[str, str] | None = None):
    """The figure :func:`compare_png` writes; ``notes`` maps a row title to a line drawn under that row (a row
    titled ``random`` gets :data:`RANDOM_NOTE` unless ``notes`` says otherwise)."""
    if not rows or not rows[0][1]:
        raise InputError("compare: expected at least one row with at least one scene")
    notes = {**{t: RANDOM_NOTE for t, _ in rows if t.lower() == "random"}, **(notes or {})}
    ncols = max(len(s) for _, s in rows)
    d0 = rows[0][1][0].desk
    panel_w = 3.4
    panel_h = panel_w * d0.depth / d0.width
    left, top, gap_w, gap_h, note_h = 0.35, 0.3, 0.15, 0.3, 0.22
    width = left + ncols * panel_w + (ncols - 1) * gap_w + 0.1
    height = top + len(rows) * panel_h + (len(rows) - 1) * gap_h + 0.1 + note_h * sum(t in notes for t, _ in rows)
    fig = new_figure((width, height))
    lab = Labeller(fig)
    below = height - top  # the top edge of the next row
    for r, (title, scenes) in enumerate(rows):
        y = below - panel_h
        for c in range(ncols):
            x = left + c * (panel_w + gap_w)
            ax = fig.add_axes((x / width, y / height, panel_w / width, panel_h / height))
            if c < len(scenes):
                head = (col_titles[c] if col_titles else scenes[c].scene) if r == 0 else None
                draw_scene(ax, scenes[c], head, labeller=lab)
            else:
                ax.axis("off")
            if c == 0:  # a row named after a model is labelled in its colour, as in every figure
                ax.set_ylabel(title, fontsize=10, rotation=90,
                              color=MODEL_COLOURS.get(title, "black"), fontweight="bold" if title in MODEL_COLOURS
                              else "normal")
        below = y - gap_h
        if title in notes:
            fig.text(left / width, (y - 0.06) / height, notes[title], fontsize=8, style="italic", va="top",
                     color="#444444")
            below -= note_h
    draw_key(fig, lab)
    return fig


def compare_png(rows: Sequence[tuple[str, Sequence[Scene]]], col_titles: Sequence[str] | None = None,
                notes: Mapping[str, str] | None = None) -> bytes:
    """A grid: one row per (title, scenes), scenes side by side, like the study's Truth/RF/Random figure
    (``notes`` as in :func:`compare_figure`)."""
    return _png(compare_figure(rows, col_titles, notes))


def render_compare(files: Sequence[tuple[str, Sequence[Scene]]], path: str | os.PathLike,
                   max_scenes: int = 5, notes: Mapping[str, str] | None = None) -> list[str]:
    """Draw the scenes that all ``files`` share (up to ``max_scenes``) in one grid; returns their ids.

    ``files`` is a list of (title, scenes).  Raises ``ValueError`` when the
    files have no scene id in common.
    """
    common = [s.scene for s in files[0][1]]
    for _, scenes in files[1:]:
        ids = {s.scene for s in scenes}
        common = [c for c in common if c in ids]
    if not common:
        raise InputError("compare: the files share no scene id, so nothing can be drawn side by side")
    chosen = common[:max_scenes]
    rows = [(title, [next(s for s in scenes if s.scene == sid) for sid in chosen]) for title, scenes in files]
    atomic_write_bytes(path, compare_png(rows, chosen, notes))
    return chosen
