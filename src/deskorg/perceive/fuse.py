"""Detector boxes and the built-in segmenter's segments, combined into one set of objects.

A detector (NanoDet, :mod:`.detector`) knows *what* and roughly *where* but gives boxes; the segmenter
(:mod:`.segment`) gives exact footprints of whatever stands out from the desk but cannot tell touching
things apart, loses what looks like the desk (a silver laptop on a white desk) and names nothing.  Here,
in the rectified top-down view, each detection box (a quadrilateral there: the photo's box seen through
the homography) is set against the segments, most confident first:

* **ignored**: a detection of a class that is not a desk object (:data:`NOT_ON_DESK`: a person's hand and
  arm, the table itself, a chair, a monitor) changes nothing, nor does a box that runs to the view's edge
  with most of it outside the desk's region (``within``: a chair cut by the frame);
* **matched**: a segment whose bounding box overlaps the box (IoU at least ``match_iou``) is that
  detection's object; it takes the detection's name;
* **merged**: segments lying mostly inside the box (``inside`` of each, each covering ``absorb`` of it) whose
  union matches it better than any single one are one object, from ``merge_score`` (a laptop's keys and screen);
* **split**: a segment much larger than the box (the box holds under ``split_share`` of it) that fills
  most of the box (``split_fill``) is cut: the box's part becomes the detection's object, the rest stays
  (a mug pressed against a notebook of its colour); so is one only a little larger, whose box is too loose
  to match the detection's (IoU under ``match_iou``) while its part in the box matches it: a pen's end or a
  cable's stub fused to a cube comes off (as an object of its own where it is one);
* **added** / **grown**: a box no segment explains becomes an object by itself where it scores ``box_score``
  and ``edges`` of its pixels are edges (:func:`edge_map`; a cable's, running out of the box, do not count):
  its footprint is the box (a disc for a round class), with the one segment inside it that fills less than
  ``grow_fill`` of it (a white mug's coffee); a weaker box adds the segmenter's foreground in it (thin parts
  already removed) where that fills ``fill`` of it.

A box adds nothing where ``interior`` of what it holds beyond the objects found lies inside one of their convex
hulls (a second, looser box over glasses' lens: the desk seen through an object already found).  Segments no
detection touches stay as the segmenter made them (pens, cubes and sticky notes are not COCO classes), unnamed,
where at least ``keep_score`` of their pixels lie off the desk's own colour spread (their segment score): a
fainter one that nothing confirms is more likely a sheen or a shade of the desk than an object.  A name is the
detection's COCO class in desk words (:data:`DESK_NAMES`) where that class names a desk object and the
detection scores at least ``name_score``; other classes (an overhead pen seen as a "knife", a sheet as a
"refrigerator") place an object but do not name it.
Every threshold was chosen on the ``train`` photos of ``benchmarks/data/real-desks`` and the drawn
photos (docs/perception.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import InputError
from .detector import iou_matrix, nms
from .outline import solidity

__all__ = ["DESK_NAMES", "EDGE_BLUR", "EDGE_GRADIENT", "NOT_ON_DESK", "FuseParams", "FusedObject", "ViewBox", "box_in_view",
           "edge_map", "fuse"]

#: COCO classes that are not objects on a desk: what a detector sees around one (a hand and arm, the table, a
#: chair, a monitor, a sofa or bed beside it); their detections change nothing
NOT_ON_DESK = frozenset({"person", "dining table", "chair", "couch", "bed", "bench", "toilet", "tv", "sink",
                         "refrigerator", "oven", "microwave", "toaster"})
#: COCO classes that name desk objects, in the words deskorg's scenes use (the others stay COCO's own name
#: where listed as None: they are desk objects whose COCO name reads well)
DESK_NAMES = {
    "cup": "mug", "cell phone": "phone", "potted plant": "plant", "wine glass": "glass", "book": "book",
    "laptop": "laptop", "mouse": "mouse", "keyboard": "keyboard", "remote": "remote", "scissors": "scissors",
    "bottle": "bottle", "bowl": "bowl", "vase": "vase", "clock": "clock", "apple": "apple", "banana": "banana",
    "orange": "orange", "teddy bear": "teddy bear", "backpack": "backpack", "handbag": "handbag",
}


@dataclass(frozen=True)
class ViewBox:
    """A detection in the top-down view: ``quad`` its box's four corners there (pixels, 4 x 2), the
    detector's ``score``, COCO ``label`` and ``class_id``."""

    quad: np.ndarray
    score: float
    label: str
    class_id: int = -1


@dataclass(frozen=True)
class FusedObject:
    """One object: its ``mask`` in the top-down view, its ``name`` (``None``: no detection named it),
    ``how`` it came (``segment``, ``matched``, ``merged``, ``split``, ``added``) and ``extra`` (the
    segment's ``score``, the detection's ``detector_score`` and ``label``)."""

    mask: np.ndarray
    name: str | None
    how: str
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class FuseParams:
    """Thresholds of :func:`fuse` (see the module docstring)."""

    min_score: float = 0.25  # detections scored below are not used
    name_score: float = 0.4  # ... and name their object from this score on
    match_iou: float = 0.5  # a segment's box and the detection's overlap this much: the same object
    inside: float = 0.8  # a segment with this share of it inside a box may merge with others there
    split_share: float = 0.5  # a segment the box holds less than this share of ...
    split_fill: float = 0.6  # ... that fills this share of the box is split by it
    fill: float = 0.3  # an unexplained box becomes an object where the foreground fills this share of it
    box_score: float = 0.25  # ... or, for a detection scored this much, the box itself (a white keyboard) ...
    grow_fill: float = 0.3  # ... with the one segment inside it where that fills less of it than this
    edges: float = 0.12  # ... where this share of the box's pixels are edges (edge_map): plain desk is no object
    merge_score: float = 1.0  # a box joins two segments or more into one object from this score on (1: off, the
    # default: on drawn touching desks a box round two pens undid the split by shape; on the train photos it gained nothing)
    absorb: float = 0.1  # ... each inside it and covering this share of it (a smaller one is an object on it)
    min_area: float = 0.0005  # m^2: pieces smaller than this are no object (the segmenter's min_area)
    agnostic_iou: float = 0.6  # boxes of different classes overlapping more are one detection (the best)
    keep_score: float = 0.5  # a segment no detection touched is kept from this segment score on (the
    # share of its pixels outside the desk's colour spread; the segmenter keeps its own from min_score 0.25)
    interior: float = 0.3  # a box adds nothing where this share of what it holds beyond the objects found lies
    # inside one of their convex hulls (glasses' lenses, scissors' loops: a second box over a found object); 1: off

    def __post_init__(self) -> None:
        for name in ("min_score", "name_score", "match_iou", "inside", "split_share", "split_fill", "fill",
                     "box_score", "grow_fill", "edges", "merge_score", "absorb", "agnostic_iou", "interior",
                     "keep_score"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 <= v <= 1):
                raise InputError(f"FuseParams.{name} = {v!r}: expected a number in [0, 1]")
        if not (isinstance(self.min_area, (int, float)) and self.min_area >= 0):
            raise InputError(f"FuseParams.min_area = {self.min_area!r}: expected an area >= 0 in m^2")


#: an edge pixel: its lightness gradient, after a Gaussian blur of EDGE_BLUR metres, over EDGE_GRADIENT L* per mm
EDGE_BLUR, EDGE_GRADIENT = 0.0015, 1.0


def edge_map(top_bgr: np.ndarray, px_per_m: float) -> np.ndarray:
    """The edge pixels (bool) of a top-down view: where lightness changes by over ``EDGE_GRADIENT`` L* per mm
    after a blur of ``EDGE_BLUR`` (sensor noise and the grain of a plain desk stay under it; keys, print, a
    laptop's or a phone's outline are over it)."""
    lab = cv2.cvtColor(top_bgr, cv2.COLOR_BGR2LAB)
    light = cv2.GaussianBlur(lab[..., 0].astype(np.float32) * (100.0 / 255.0), (0, 0), max(0.8, EDGE_BLUR * px_per_m))
    gx = cv2.Sobel(light, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(light, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    return np.hypot(gx, gy) * (px_per_m / 1000.0) > EDGE_GRADIENT


#: metres round a thin part (a cable) whose edges do not count as a box's evidence, and round another object
THIN_REACH, EDGE_CLEAR = 0.003, 0.004


def _runs_out(thin_cc: tuple[int, np.ndarray] | None, bm: np.ndarray, px_per_m: float) -> np.ndarray | None:
    """The pixels near thin parts (``thin_cc``: their connected components) that cross the outline of box
    ``bm``: a cable running through it to its device or off the desk (a keyboard's key gaps stay inside its
    box)."""
    if thin_cc is None:
        return None
    n, cc = thin_cc
    ring = bm & ~cv2.erode(bm.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    out_ids = np.unique(cc[cv2.dilate(ring.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)])
    out_ids = out_ids[out_ids > 0]
    if not len(out_ids):
        return None
    k = max(3, int(round(2 * THIN_REACH * px_per_m)) | 1)
    return cv2.dilate(np.isin(cc, out_ids).astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0


def box_in_view(box, to_view: np.ndarray) -> np.ndarray:
    """A box (x0, y0, x1, y1) of the photo's pixels as its four corners in a view, through the 3 x 3
    homography ``to_view``."""
    x0, y0, x1, y1 = (float(v) for v in box)
    p = np.array([[(x0, y0), (x1, y0), (x1, y1), (x0, y1)]], np.float64)
    return cv2.perspectiveTransform(p, np.asarray(to_view, np.float64))[0]


def _bbox(mask: np.ndarray) -> tuple[float, float, float, float]:
    ys, xs = np.nonzero(mask)
    return float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1)


def _iou(a, b) -> float:
    return float(iou_matrix(a, b)[0, 0])


def _box_mask(quad: np.ndarray, shape) -> np.ndarray:
    m = np.zeros(shape[:2], np.uint8)
    cv2.fillPoly(m, [np.round(np.asarray(quad)).astype(np.int32)], 1)
    return m > 0


def _at_frame(mask: np.ndarray, edge: int = 2) -> bool:
    """Whether ``mask`` reaches the view's edge (within ``edge`` pixels)."""
    return bool(mask[:edge].any() or mask[-edge:].any() or mask[:, :edge].any() or mask[:, -edge:].any())


def _largest(mask: np.ndarray, min_px: float) -> np.ndarray | None:
    """The largest connected piece of ``mask``, holes filled, or ``None`` when it is under ``min_px``."""
    n, cc, st, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n < 2:
        return None
    j = 1 + int(np.argmax(st[1:, cv2.CC_STAT_AREA]))
    if st[j, cv2.CC_STAT_AREA] < min_px:
        return None
    cs, _ = cv2.findContours((cc == j).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = np.zeros(mask.shape, np.uint8)
    cv2.drawContours(out, cs, -1, 1, thickness=cv2.FILLED)
    return out > 0


def _pieces(mask: np.ndarray, min_px: float) -> list[np.ndarray]:
    """The connected pieces of ``mask`` of at least ``min_px`` pixels, largest first."""
    n, cc, st, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    order = sorted(range(1, n), key=lambda j: -st[j, cv2.CC_STAT_AREA])
    return [cc == j for j in order if st[j, cv2.CC_STAT_AREA] >= min_px]


#: COCO classes seen from above as a disc: their footprint in a box is the ellipse the box holds
ROUND = frozenset({"cup", "bowl", "clock", "orange", "apple", "donut", "sports ball", "frisbee", "cake", "pizza"})


def _box_shape(box: ViewBox, shape) -> np.ndarray:
    """A detection's footprint from its box alone: the box (a quadrilateral in the view), or for a round
    class the ellipse inscribed in its bounding rectangle."""
    if box.label not in ROUND:
        return _box_mask(box.quad, shape)
    q = np.asarray(box.quad)
    (x0, y0), (x1, y1) = q.min(axis=0), q.max(axis=0)
    m = np.zeros(shape[:2], np.uint8)
    cv2.ellipse(m, (int(round((x0 + x1) / 2)), int(round((y0 + y1) / 2))),
                (max(1, int(round((x1 - x0) / 2))), max(1, int(round((y1 - y0) / 2)))), 0, 0, 360, 1, cv2.FILLED)
    return m > 0


#: classes an overhead pen is often taken for; they name an object only where its footprint is no straight
#: convex stroke (solidity under STROKE_SOLIDITY: scissors' handles are open, a pen is convex)
PEN_LOOKALIKES, STROKE_SOLIDITY = frozenset({"scissors"}), 0.8


def _name(box: ViewBox, mask: np.ndarray, params: FuseParams) -> str | None:
    """The desk word for the detection's class, where it scores at least ``name_score`` and the footprint
    ``mask`` does not contradict it."""
    if box.score < params.name_score or box.label not in DESK_NAMES:
        return None
    if box.label in PEN_LOOKALIKES and solidity(mask) >= STROKE_SOLIDITY:
        return None
    return DESK_NAMES[box.label]


def _in_a_hull(free: np.ndarray, masks: list[np.ndarray], share: float) -> bool:
    """Whether at least ``share`` of ``free``'s pixels lie inside the convex hull of one of ``masks``: the
    open inside of an object already found (glasses' lenses, scissors' loops), not an object of its own."""
    if share >= 1:
        return False  # off
    n = float(free.sum())
    if n == 0:
        return True  # the box holds nothing beyond them
    for m in masks:
        cs, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not cs:
            continue
        hull = np.zeros(m.shape, np.uint8)
        cv2.fillPoly(hull, [cv2.convexHull(np.vstack(cs))], 1)
        if float((free & (hull > 0)).sum()) >= share * n:
            return True
    return False


def _agnostic(boxes: list[ViewBox], iou: float) -> list[ViewBox]:
    """The boxes, best first, without those overlapping a better one by more than ``iou`` whatever their
    classes (a laptop seen as a laptop and as a book is one object)."""
    quads = [np.asarray(b.quad) for b in boxes]
    bbs = [(q[:, 0].min(), q[:, 1].min(), q[:, 0].max(), q[:, 1].max()) for q in quads]
    return [boxes[i] for i in nms(bbs, [b.score for b in boxes], iou)]


def fuse(segments: list[tuple[np.ndarray, float]], boxes: list[ViewBox], foreground: np.ndarray,
         px_per_m: float, params: FuseParams = FuseParams(), edges: np.ndarray | None = None,
         within: np.ndarray | None = None, thin: np.ndarray | None = None) -> list[FusedObject]:
    """The objects of one top-down view from the segmenter's ``segments`` (boolean masks with their
    scores), the detector's ``boxes`` (:class:`ViewBox`, in the same view) and the segmenter's
    ``foreground`` (boolean, what lies off the desk with thin parts removed); see the module docstring.
    ``edges`` (:func:`edge_map`): a box becomes an object by itself only where enough of it is edges
    (``params.edges``; not counting the edges of a ``thin`` part, what the segmenter dropped as thin, that runs
    out of the box: a cable); ``None`` skips that check.  ``within`` (boolean): the desk's region, where the desk was
    chosen among other surfaces; a box that runs to the view's edge with most of it outside the region (a
    chair, the floor) changes nothing.  Objects come largest first; segments no detection touched are kept
    as they are."""
    shape = foreground.shape[:2]
    for i, (m, _) in enumerate(segments):
        if m.shape[:2] != shape:
            raise InputError(f"segment {i}: mask of shape {m.shape[:2]}, expected the view's {shape}")
    min_px = params.min_area * px_per_m ** 2
    objs: list[FusedObject] = [FusedObject(m.astype(bool), None, "segment", {"score": round(float(s), 4)})
                               for m, s in segments]
    used = [False] * len(objs)  # a segment a detection has already claimed is not claimed again
    k = max(3, int(round(2 * EDGE_CLEAR * px_per_m)) | 1)
    clear_disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    thin_cc = cv2.connectedComponents(thin.astype(np.uint8), connectivity=8) if thin is not None and thin.any() else None
    usable = [b for b in boxes if b.score >= params.min_score and b.label not in NOT_ON_DESK]
    for b in _agnostic(usable, params.agnostic_iou):
        bm = _box_mask(b.quad, shape)
        if within is not None and _at_frame(bm) and (bm & within).sum() < 0.5 * bm.sum():
            continue  # mostly off the desk's region, where the photo's frame cuts it: a chair, the floor, a wall
        area = float(bm.sum())
        if area < min_px:
            continue
        q = np.asarray(b.quad)
        bb = (q[:, 0].min(), q[:, 1].min(), q[:, 0].max(), q[:, 1].max())
        det = {"detector_score": round(float(b.score), 4), "label": b.label}
        stats = []
        for i, o in enumerate(objs):
            inter = float((o.mask & bm).sum())
            if inter == 0:
                continue
            stats.append((i, inter / float(o.mask.sum()), inter / area, _iou(_bbox(o.mask), bb)))
        free = [s for s in stats if not used[s[0]]]
        best = max(free, key=lambda s: s[3], default=None)
        # segments lying inside the box that fill a fair share of it are parts of its object (a mug's coffee,
        # a laptop's keys); a small one is an object lying on or beside it (a pen on a keyboard) and stays
        inside = [s for s in free if s[1] >= params.inside and s[2] >= params.absorb]
        if len(inside) >= 2 and b.score >= params.merge_score:
            union = np.zeros(shape, bool)
            for i, *_ in inside:
                union |= objs[i].mask
            if _iou(_bbox(union), bb) > max(params.match_iou, best[3]):
                best = None  # the pieces together match the box better than any one: joined below
        if best is not None and best[3] >= params.match_iou:
            i = best[0]
            o = objs[i]
            name = _name(b, o.mask, params)
            objs[i] = FusedObject(o.mask, name if name is not None else o.name, "matched", {**o.extra, **det})
            used[i] = True
            continue
        # a segment that fills the box and runs well out of it is the box's object and more: much larger
        # (the box holds under split_share of it), another object pressed against it; a little larger (its
        # box too loose to match), a pen's end or a cable's stub fused to it
        big = [s for s in free if s[2] >= params.split_fill and (s[1] < params.split_share or s[3] < params.match_iou)]
        if big:
            i = max(big, key=lambda s: s[2])[0]
            o = objs[i]
            part = _largest(o.mask & bm, min_px)
            rest = _pieces(cv2.morphologyEx((o.mask & ~bm).astype(np.uint8), cv2.MORPH_OPEN,
                                            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))) > 0, min_px)
            much = next(s for s in big if s[0] == i)[1] < params.split_share
            if part is not None and (rest if much else _iou(_bbox(part), bb) >= params.match_iou):
                del objs[i], used[i]
                objs += [FusedObject(r, o.name, "segment", dict(o.extra)) for r in rest]
                used += [False] * len(rest)
                objs.append(FusedObject(part, _name(b, part, params), "split", {**o.extra, **det}))
                used.append(True)
                continue
        if len(inside) >= 2 and b.score < params.merge_score:
            continue
        union = np.zeros(shape, bool)
        for i, *_ in inside:
            union |= objs[i].mask
        others = np.zeros(shape, bool)
        for i, o in enumerate(objs):
            if not any(i == s[0] for s in inside):
                others |= o.mask
        fg = foreground & bm & ~others
        if _in_a_hull(bm & ~others, [objs[s[0]].mask for s in stats if not any(s[0] == t[0] for t in inside)],
                      params.interior):
            continue  # what the box holds beyond them lies within another object's outline: glasses' lenses
        edgy, share = True, None
        if edges is not None:
            cable = _runs_out(thin_cc, bm, px_per_m)
            # edges along another object's outline are that object's, not evidence of this one
            clear = cv2.dilate(others.astype(np.uint8), clear_disc) > 0
            counted = edges & bm & ~clear & (~cable if cable is not None else True)
            share = float(counted.sum()) / max(float((bm & ~others).sum()), 1.0)
            edgy = share >= params.edges
        part = len(inside) != 1 or inside[0][2] < params.grow_fill
        if b.score >= params.box_score and edgy and part:
            # a confident detection: its footprint is the box (a disc in it for a round thing) with the pieces
            # inside it; the segmenter may see only a part of it (a white keyboard on a white desk, a white
            # mug's coffee), though not a segment that already fills much of the box (the box is loose round it)
            mask = (_box_shape(b, shape) | union) & ~others
            det = {**det, "box": True, "edge_share": round(share, 3) if share is not None else None}
        elif len(inside) == 1:
            continue  # one segment inside a weak box (or one without edges): that segment is the object, as it is
        else:
            if float((fg | (union & bm)).sum()) < params.fill * area:
                continue
            mask = union | fg
        mask = _largest(mask, min_px)
        if mask is None or _iou(_bbox(mask), bb) < params.match_iou:
            continue
        for i, *_ in sorted(inside, reverse=True):
            del objs[i], used[i]
        how = "merged" if len(inside) > 1 else "grown" if inside else "added"
        objs.append(FusedObject(mask, _name(b, mask, params), how, det))
        used.append(True)
    # a segment no detection touched, with under keep_score of its pixels off the desk's own colour spread, is
    # more likely a patch of the desk (a dark surface's sheen, an object's reflection) than an object
    objs = [o for o in objs if o.how != "segment" or o.extra.get("score", 1.0) >= params.keep_score]
    return sorted(objs, key=lambda o: -int(o.mask.sum()))
