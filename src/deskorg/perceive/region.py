"""The desk among other surfaces: which large region of a photo is the desk.

Where no desk outline is found (:func:`~deskorg.perceive.homography.locate_desk` takes the photo's frame),
the frame may hold a wall, a floor or a chair beside the desk.  :func:`desk_region` splits a small copy of
the photo into large regions of one colour (k-means in CIELAB after a blur that smooths wood grain away,
clusters closer than ``MERGE_DELTA`` merged, regions that meet without an edge merged too (one surface cut in
two by shading: :func:`_shading_merged`), then connected pieces) and chooses the one that best explains
a support surface: the region whose convex hull it fills, together with the compact things lying inside
that hull (objects), the most.  Its score is

    share of the frame covered by (region + compact pieces inside its hull)  x  fill of the hull by them

so a wall above the desk (no objects, but a clean hull) loses to a desk of about its size holding
objects, a floor wrapped round the desk loses (its hull holds the desk: not a compact piece), and a chair
loses by size.  A dark desk under a lamp, cut by k-means into a lighter and a darker region each smaller
than a white sheet on it (whose print counts as its objects), is one region again by the shading merge, so
the sheet is not taken for the desk.  The chosen hull bounds where objects may be; the region's own pixels
start the desk's colour model.  Where the desk fills the frame, :func:`object_regions` says which large
regions lie in a detected object's box (a white sheet at the centre of a dark desk, which would otherwise
pass for the desk's dominant colour): the desk's colours are learnt outside them.  Every threshold was
chosen on drawn photos of desks among other surfaces
(:func:`~deskorg.perceive.synth.synth_room_photo`) and the 8 ``train`` photos (the shading merge's on all
28), never on held-out ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["DeskRegion", "desk_region", "object_regions"]

#: the long side (pixels) of the copy the regions are found on: surfaces need no more
REGION_SIDE = 160
#: k-means clusters, and clusters whose centres are closer than MERGE_DELTA CIELAB units merge
CLUSTERS, MERGE_DELTA = 6, 14.0
#: two regions meeting along at least MIN_BORDER small pixels merge where the colour's gradient along their
#: border is under STEP_SHARE of the distance between their colours (no edge between them: one surface, shaded)
MIN_BORDER, STEP_SHARE = 20, 0.1
#: ... counting only the border's pixels over THIRD_CLEAR small pixels from any third region (where the blur
#: rings a bright thing on a dark desk with in-between colours, the ring's edge is the thing's, not the shades')
THIRD_CLEAR = 3
#: a region smaller than this share of the frame is not a desk candidate
MIN_REGION = 0.1
#: a piece inside a region's hull counts as an object (compact, on the desk) when smaller than this share
#: of the frame
MAX_OBJECT = 0.12
#: ... and one at least MIN_OBJECT of the frame counts towards the region's objects (each OBJECT_WEIGHT, at
#: most MAX_COUNT of them): a desk holds things, a wall or a floor seldom does
MIN_OBJECT, OBJECT_WEIGHT, MAX_COUNT = 0.001, 0.5, 6
#: small pixels (of REGION_SIDE) the hull is drawn in by
HULL_MARGIN = 2
#: a hull covering more of the frame than this is the whole frame: the desk fills the photo, nothing changes
FILLS_FRAME = 0.9
#: a region with at least BOXED of its pixels inside one detected object's box (a box covering under BOX_MAX
#: of the frame) is that object (a white sheet on a dark desk), not the desk
BOXED, BOX_MAX = 0.8, 0.5


@dataclass(frozen=True)
class DeskRegion:
    """The desk's region in a photo: ``hull`` (bool, the photo's size: where objects may lie), ``surface``
    (bool: the desk-coloured pixels), the share of the frame the hull covers and the chosen score."""

    hull: np.ndarray
    surface: np.ndarray
    share: float
    score: float


def _transitive_groups(n: int, joined) -> np.ndarray:
    """Each of ``n`` items' group (int array: the index of its group's root): items ``i < j`` for which
    ``joined(i, j)`` holds are one group, and so on transitively (union-find)."""
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            i = parent[i]
        return i

    for i in range(n):
        for j in range(i + 1, n):
            if joined(i, j):
                parent[root(j)] = root(i)
    return np.array([root(i) for i in range(n)], int)


def merged_clusters(centres: np.ndarray, delta: float, weight=(1.0, 1.0, 1.0)) -> np.ndarray:
    """Each cluster's group (int array, one per row of ``centres``): clusters whose centres are closer than
    ``delta`` after scaling each channel by ``weight`` are one group, and so on transitively."""
    wt = np.asarray(weight, np.float32)
    return _transitive_groups(len(centres), lambda i, j: np.linalg.norm((centres[i] - centres[j]) * wt) < delta)


def _regions(lab: np.ndarray) -> np.ndarray:
    """A label map (int32) of large one-colour regions of a small blurred CIELAB image."""
    h, w = lab.shape[:2]
    px = lab.reshape(-1, 3).astype(np.float32)
    cv2.setRNGSeed(0)
    _, lab_ids, centres = cv2.kmeans(px, CLUSTERS, None, (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 20, 0.5),
                                     2, cv2.KMEANS_PP_CENTERS)
    # merge near clusters (grain, shading)
    ids = merged_clusters(centres, MERGE_DELTA).astype(np.uint8)[lab_ids.ravel()].reshape(h, w)
    return _shading_merged(cv2.medianBlur(ids, 5), lab)


def _shading_merged(ids: np.ndarray, lab: np.ndarray) -> np.ndarray:
    """``ids`` with the regions that meet without an edge made one: one surface cut in two by shading.

    Light falling off across a desk changes its colour slowly, with no edge, and k-means may cut it into a
    lighter and a darker region (a dark desk under a lamp: too far apart to merge by their colours, and
    lightness alone does not tell a shade from a darker desk on a lighter floor).  Where two surfaces meet
    (a desk and a wall, the floor, a sheet on the desk) the colour steps from one to the other within the
    blur's few pixels, so along their border the colour's gradient is a large share (0.16-0.44) of the
    distance between the regions' colours; along a shading ramp it is a small one (the change spread over
    ``1 / STEP_SHARE`` small pixels or more).  Regions whose border has no step (transitively) merge.  The
    border is read away from other regions (``THIRD_CLEAR``): where the blur leaves a ring of in-between
    colours round a white sheet on a dark desk, the ring takes the lighter shade's cluster, and its border
    with the darker shade is the sheet's edge (on pexels_669615 saved again as a JPEG, most of the border)."""
    gx = cv2.Sobel(lab, cv2.CV_32F, 1, 0, ksize=3) / 8
    gy = cv2.Sobel(lab, cv2.CV_32F, 0, 1, ksize=3) / 8
    grad = np.sqrt((gx ** 2 + gy ** 2).sum(axis=2))
    labels = [int(k) for k in np.unique(ids)]
    near = {k: cv2.dilate((ids == k).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0 for k in labels}
    colour = {k: np.median(lab[ids == k], axis=0) for k in labels}

    third = np.ones((2 * THIRD_CLEAR + 1, 2 * THIRD_CLEAR + 1), np.uint8)

    def joined(i: int, j: int) -> bool:
        a, b = labels[i], labels[j]
        border = near[a] & near[b]
        if THIRD_CLEAR > 0:
            # not where a third region is near: the blur leaves a ring of in-between colours round a bright
            # thing on a dark desk, of the lighter shade's colour, and its edge is the thing's, not the shades'
            border = border & (cv2.dilate(((ids != a) & (ids != b)).astype(np.uint8), third) == 0)
        return bool(border.sum() >= MIN_BORDER
                    and np.median(grad[border]) < STEP_SHARE * float(np.linalg.norm(colour[a] - colour[b])))

    groups = _transitive_groups(len(labels), joined)
    if (groups == np.arange(len(labels))).all():
        return ids
    lut = np.arange(256, dtype=np.uint8)
    for i, k in enumerate(labels):
        lut[k] = labels[groups[i]]
    return lut[ids]


def _boxed(boxes, s: float, shape) -> list[np.ndarray]:
    """The small copy's masks of the detected objects' ``boxes`` (photo pixels x0, y0, x1, y1, scaled by
    ``s``) that cover under ``BOX_MAX`` of it."""
    sh, sw = shape
    out = []
    for x0, y0, x1, y1 in boxes:
        m = np.zeros((sh, sw), bool)
        m[max(0, int(y0 * s)):max(0, int(np.ceil(y1 * s))), max(0, int(x0 * s)):max(0, int(np.ceil(x1 * s)))] = True
        if 0 < m.mean() < BOX_MAX:
            out.append(m)
    return out


def _large_regions(image: np.ndarray, objects=()):
    """The small copy's region labels and its regions of at least ``MIN_REGION`` of the frame:
    ``(ids, [(label, piece, mask uint8, lies in a box), ...])``, ``objects`` being detected objects' boxes
    in the photo's pixels (a region lies in one where ``BOXED`` of it does)."""
    h, w = image.shape[:2]
    s = REGION_SIDE / max(h, w)
    small = cv2.resize(image, (max(8, round(w * s)), max(8, round(h * s))), interpolation=cv2.INTER_AREA)
    sh, sw = small.shape[:2]
    boxed = _boxed(objects, sw / w, (sh, sw))
    small = cv2.GaussianBlur(small, (0, 0), 1.5)
    ids = _regions(cv2.cvtColor(small.astype(np.float32) / 255.0, cv2.COLOR_BGR2LAB))
    out = []
    for k in np.unique(ids):
        n, cc, st, _ = cv2.connectedComponentsWithStats((ids == k).astype(np.uint8), connectivity=4)
        for j in range(1, n):
            if st[j, cv2.CC_STAT_AREA] >= MIN_REGION * sh * sw:
                region = (cc == j).astype(np.uint8)
                out.append((k, j, region, any(b[region > 0].mean() >= BOXED for b in boxed)))
    return ids, out


def object_regions(image: np.ndarray, objects) -> np.ndarray | None:
    """The large one-colour regions of ``image`` (BGR) that lie in a detected object's box (``objects``:
    x0, y0, x1, y1, photo pixels): a white sheet at the centre of a dark desk (bool, the photo's size; drawn
    out by ``HULL_MARGIN`` small pixels), or ``None`` where there is none.  The desk's colours are not
    learnt from them."""
    h, w = image.shape[:2]
    ids, large = _large_regions(image, objects)
    inside = np.zeros(ids.shape, np.uint8)
    for _, _, region, in_box in large:
        if in_box:
            inside |= region
    if not inside.any():
        return None
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * HULL_MARGIN + 1, 2 * HULL_MARGIN + 1))
    return cv2.resize(cv2.dilate(inside, k).astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR) > 0.5


def desk_region(image: np.ndarray) -> DeskRegion | None:
    """The region of ``image`` (BGR) that is the desk, or ``None`` where the desk fills the frame (its hull
    would cover over ``FILLS_FRAME`` of it) or no region is large enough."""
    h, w = image.shape[:2]
    ids, large = _large_regions(image)
    sh, sw = ids.shape
    total = float(sh * sw)
    candidates = []
    for k, j, region, _ in large:
        cs, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        hull = np.zeros((sh, sw), np.uint8)
        cv2.fillPoly(hull, [cv2.convexHull(np.vstack(cs))], 1)
        candidates.append((k, j, region, hull))
    if candidates:
        # the largest surface in view reaching across the photo: the desk fills it (a laptop, a plank's
        # shade or a strip of wall in view does not make it smaller)
        largest = max(candidates, key=lambda c: int(c[2].sum()))
        if largest[3].mean() > FILLS_FRAME:
            return None
    best = None
    for k, j, region, hull in candidates:
        rest = (hull > 0) & (region == 0)
        m, pc, pst, _ = cv2.connectedComponentsWithStats(rest.astype(np.uint8), connectivity=8)
        # a piece of the hull touching the photo's edge is not wholly in view: a chair, the floor in a
        # notch, a desk the photo cuts off; it is neither an object nor where objects are looked for
        edge = np.zeros(m, bool)
        edge[1:] = ((pst[1:, cv2.CC_STAT_LEFT] == 0) | (pst[1:, cv2.CC_STAT_TOP] == 0)
                    | (pst[1:, cv2.CC_STAT_LEFT] + pst[1:, cv2.CC_STAT_WIDTH] == sw)
                    | (pst[1:, cv2.CC_STAT_TOP] + pst[1:, cv2.CC_STAT_HEIGHT] == sh))
        sizes = pst[1:, cv2.CC_STAT_AREA]
        small = sizes[~edge[1:] & (sizes <= MAX_OBJECT * total)]
        count = int(np.sum(small >= MIN_OBJECT * total))
        explained = float(region.sum() + small.sum())
        score = explained / total * explained / max(float(hull.sum()), 1.0) * (1 + OBJECT_WEIGHT * min(count, MAX_COUNT))
        if best is None or score > best[0]:
            best = (score, hull & ~edge[pc], region, float(hull.mean()))
    if best is None:
        return None
    score, hull, region, spans = best
    if spans > FILLS_FRAME:  # the chosen region spans the photo: the desk fills it
        return None
    share = float(hull.mean())  # the hull's share, without the pieces cut off
    # the desk's own edge (a bevel, a blend with the wall) and the blocky outline of the small copy are not
    # objects: the hull is drawn in by HULL_MARGIN small pixels, the surface likewise
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * HULL_MARGIN + 1, 2 * HULL_MARGIN + 1))
    up = lambda m: cv2.resize(cv2.erode(m.astype(np.float32), k), (w, h), interpolation=cv2.INTER_LINEAR) > 0.5  # noqa: E731
    return DeskRegion(hull=up(hull), surface=up(region), share=share, score=score)
