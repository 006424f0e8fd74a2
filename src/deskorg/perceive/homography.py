"""From image pixels to the desk frame: the desk's four corners, a homography and a top-down view.

Corners are given (or found) in the order **near-left, near-right, far-right,
far-left**: "near" is the edge where the person sits, "left" their left.  The
homography maps them to ``(-W/2, -D/2), (W/2, -D/2), (W/2, D/2), (-W/2, D/2)``
of the desk frame (origin at the desk centre, +x right, +y away from the
person; docs/format.md).  Everything downstream works in a rectified top-down
image of the desk whose pixels map to desk metres by a fixed scale, so that
a disc looks like a disc whatever the camera's tilt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..core.domain import Desk
from ..core.reading import number_text_problem
from ..errors import CornerError, PerceptionError  # noqa: F401  (re-exported: defined in deskorg.errors)

CORNER_ORDER = ("near-left", "near-right", "far-right", "far-left")


def parse_corners(text: str) -> np.ndarray:
    """Parse ``"x,y;x,y;x,y;x,y"`` (pixels, near-left first) into a (4, 2) float array."""
    parts = [p.strip() for p in str(text).strip().split(";") if p.strip()]
    if len(parts) != 4:
        raise CornerError(f"desk corners {text!r}: {len(parts)} points, expected 4 as "
                          "'x,y;x,y;x,y;x,y' (near-left, near-right, far-right, far-left)")
    pts = []
    for name, p in zip(CORNER_ORDER, parts):
        xy = p.split(",")
        try:
            # float() reads 6_2 as 62 and Arabic-Indic digits as ASCII ones: a typo must not move a corner
            pt = (float(xy[0]), float(xy[1])) if len(xy) == 2 and not number_text_problem(p) else None
        except ValueError:
            pt = None
        if pt is None:
            raise CornerError(f"desk corners {text!r}: {name} corner {p!r} is not 'x,y' in pixels")
        pts.append(pt)
    return check_corners(np.array(pts, dtype=float))


def _cross(o, a, b) -> float:
    return float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))


def check_corners(corners, image_shape: tuple[int, ...] | None = None, source: str = "desk corners") -> np.ndarray:
    """Validate four corners (pixels): finite, a convex quadrilateral, in order, inside the image.

    In image coordinates (y down) the order near-left, near-right, far-right,
    far-left turns counter-clockwise on screen for a camera looking down; the
    mirror order is rejected because no overhead camera produces it.  Returns
    the corners as a (4, 2) float array; raises :class:`CornerError`.
    """
    c = np.asarray(corners, dtype=float)
    if c.shape != (4, 2) or not np.all(np.isfinite(c)):
        raise CornerError(f"{source} {np.asarray(corners).tolist()}: expected 4 finite (x, y) points")
    shown = ";".join(f"{x:g},{y:g}" for x, y in c)
    turns = [_cross(c[i], c[(i + 1) % 4], c[(i + 2) % 4]) for i in range(4)]
    area = 0.5 * sum(c[i, 0] * c[(i + 1) % 4, 1] - c[(i + 1) % 4, 0] * c[i, 1] for i in range(4))
    if abs(area) < 1.0 or not (all(t > 0 for t in turns) or all(t < 0 for t in turns)):
        raise CornerError(f"{source} {shown!r} are not a convex quadrilateral; expected the corners in the "
                          "order near-left, near-right, far-right, far-left")
    # With y pointing down, the screen-counter-clockwise order has a negative shoelace sum.
    if area > 0:
        raise CornerError(f"{source} {shown!r} run clockwise on screen (a mirror image); expected near-left, "
                          "near-right, far-right, far-left, e.g. bottom-left, bottom-right, top-right, top-left")
    if image_shape is not None:
        h, w = image_shape[:2]
        tol = 2.0
        for name, (x, y) in zip(CORNER_ORDER, c):
            if not (-tol <= x <= w - 1 + tol and -tol <= y <= h - 1 + tol):
                raise CornerError(f"{source}: {name} corner ({x:g}, {y:g}) is outside the {w}x{h} image")
    return c


#: the largest rectified view made (a 4 x 2 m desk at 500 px/m is 2,000,000 pixels)
MAX_VIEW_PIXELS = 50_000_000


@dataclass(frozen=True)
class DeskView:
    """The desk's geometry in one photo.

    ``to_desk`` maps image pixels to desk metres; ``to_top`` maps image pixels
    to the pixels of the rectified top-down view (``size`` = (width, height)
    pixels at ``px_per_m``), whose row 0 is the desk's far edge.
    """

    corners: np.ndarray
    desk: Desk
    px_per_m: float
    to_desk: np.ndarray
    to_top: np.ndarray
    size: tuple[int, int]

    def top_to_desk(self, pts) -> np.ndarray:
        """Top-down view pixels (x, y) -> desk metres (x right, y away from the person)."""
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        x = p[:, 0] / self.px_per_m - self.desk.width / 2
        y = self.desk.depth / 2 - p[:, 1] / self.px_per_m
        return np.stack([x, y], axis=1)

    def image_to_desk(self, pts) -> np.ndarray:
        """Image pixels -> desk metres through the homography."""
        p = np.asarray(pts, dtype=float).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(p, self.to_desk).reshape(-1, 2)

    def desk_to_image(self, pts) -> np.ndarray:
        """Desk metres -> image pixels."""
        p = np.asarray(pts, dtype=float).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(p, np.linalg.inv(self.to_desk)).reshape(-1, 2)

    def rectify(self, image: np.ndarray, interpolation: int = cv2.INTER_LINEAR, mask: bool = False) -> np.ndarray:
        """The top-down view of the desk: of the photo, or of a mask (``mask=True``: zero outside the photo)."""
        border = cv2.BORDER_CONSTANT if mask else cv2.BORDER_REPLICATE
        return cv2.warpPerspective(image, self.to_top, self.size, flags=interpolation, borderMode=border,
                                   borderValue=0)


def desk_view(corners, desk: Desk, px_per_m: float = 500.0, *, image_shape=None) -> DeskView:
    """The homographies for a desk whose corners (near-left first, pixels) are ``corners``."""
    if not (px_per_m > 0 and np.isfinite(px_per_m)):
        raise PerceptionError(f"px_per_m {px_per_m!r} is not a positive number")
    wm, dm = desk.width * px_per_m, desk.depth * px_per_m
    if not (math.isfinite(wm) and math.isfinite(dm)) or wm * dm > MAX_VIEW_PIXELS:
        # a desk size in centimetres (160x90) would ask for a 3.6-gigapixel view and run out of memory
        raise PerceptionError(f"desk {desk.width:g} x {desk.depth:g} m at {px_per_m:g} px/m needs a "
                              f"{wm:.3g} x {dm:.3g} pixel top-down view, more than {MAX_VIEW_PIXELS:,} pixels; "
                              "is the desk size in metres (e.g. 1.6x0.9)?")
    c = check_corners(corners, image_shape)
    hw, hd = desk.width / 2, desk.depth / 2
    metres = np.array([(-hw, -hd), (hw, -hd), (hw, hd), (-hw, hd)], dtype=np.float32)
    # Exact scale: the view's pixel (u, v) is desk point (u / px_per_m - W/2, D/2 - v / px_per_m).
    wm, dm = desk.width * px_per_m, desk.depth * px_per_m
    w_px, h_px = int(math.ceil(wm - 1e-6)), int(math.ceil(dm - 1e-6))
    top = np.array([(0, dm), (wm, dm), (wm, 0), (0, 0)], dtype=np.float32)
    to_desk = cv2.getPerspectiveTransform(c.astype(np.float32), metres)
    to_top = cv2.getPerspectiveTransform(c.astype(np.float32), top)
    return DeskView(corners=c, desk=desk, px_per_m=float(px_per_m), to_desk=to_desk, to_top=to_top,
                    size=(w_px, h_px))


def order_corners(quad) -> np.ndarray:
    """Four corners of a convex quadrilateral in any order -> near-left, near-right, far-right, far-left.

    Assumes the person sits at the bottom of the photo: the near edge is the
    edge whose midpoint is lowest in the image.
    """
    q = np.asarray(quad, dtype=float).reshape(4, 2)
    centre = q.mean(axis=0)
    # Screen-counter-clockwise = decreasing atan2 angle when y points down.
    ang = np.arctan2(q[:, 1] - centre[1], q[:, 0] - centre[0])
    q = q[np.argsort(-ang)]
    return _near_left_first(q)


def _near_left_first(q: np.ndarray) -> np.ndarray:
    """Rotate a screen-counter-clockwise cycle so that the near edge's left end comes first."""
    mids_y = [(q[i, 1] + q[(i + 1) % 4, 1]) / 2 for i in range(4)]
    i = int(np.argmax(mids_y))  # edge q[i] -> q[i+1] is the near edge
    a, b = q[i], q[(i + 1) % 4]
    first = i if a[0] <= b[0] else (i + 1) % 4
    out = np.roll(q, -first, axis=0)
    if _cross(out[0], out[1], out[2]) > 0:  # wrong turning sense: reverse keeping out[0] first
        out = np.vstack([out[:1], out[1:][::-1]])
    return out


def _quadrilaterals(image: np.ndarray, min_fraction: float, max_fraction: float,
                    uniform: float = 0.0) -> np.ndarray | None:
    """The largest convex quadrilateral region covering ``min_fraction`` .. ``max_fraction`` of the image.

    With ``uniform`` > 0, a region must also be mostly one colour: at least that share of its pixels
    within 15 CIELAB units of its median (a desk is; "everything but the calibration board" is not).
    """
    h, w = image.shape[:2]
    img = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    small = cv2.GaussianBlur(img, (5, 5), 0)
    lab = cv2.cvtColor(small, cv2.COLOR_BGR2LAB)
    binaries = []
    for ch in list(cv2.split(lab)) + list(cv2.split(small)):
        _, t = cv2.threshold(ch, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        binaries += [t, 255 - t]
    edges = cv2.Canny(cv2.cvtColor(small, cv2.COLOR_BGR2GRAY), 30, 90)
    edges = cv2.dilate(edges, np.ones((5, 5), np.uint8))
    binaries.append(255 - edges)
    best, best_area = None, 0.0
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9))
    for b in binaries:
        b = cv2.morphologyEx(b, cv2.MORPH_OPEN, kernel)
        contours, _ = cv2.findContours(b, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        for cnt in contours:
            area = cv2.contourArea(cnt)
            if area < min_fraction * h * w or area > max_fraction * h * w or area <= best_area:
                continue
            hull = cv2.convexHull(cnt)
            peri = cv2.arcLength(hull, True)
            for eps in (0.01, 0.02, 0.03, 0.05):
                approx = cv2.approxPolyDP(hull, eps * peri, True)
                if len(approx) == 4:
                    break
            if len(approx) != 4 or not cv2.isContourConvex(approx):
                continue
            # The region must fill its quadrilateral: a blob is not a desk.
            if area < 0.9 * cv2.contourArea(approx):
                continue
            if uniform > 0 and not _desk_like(lab, cnt, approx.reshape(4, 2).astype(float), uniform):
                continue
            best, best_area = approx.reshape(4, 2).astype(float), area
    return best


def _desk_like(lab8: np.ndarray, contour: np.ndarray, quad: np.ndarray, uniform: float) -> bool:
    """A region that can be a desk: mostly one colour (``uniform`` of its pixels within 15 CIELAB units of
    its median) and, past each of its edges that is not the photo's border, something else: not mostly
    within 25 units of that median (an edge inside a desk that fills the frame, where the shading
    changes, has more desk beyond it)."""
    h, w = lab8.shape[:2]
    scale = np.array([100 / 255, 1, 1], np.float32)
    m = np.zeros((h, w), np.uint8)
    cv2.drawContours(m, [contour], -1, 1, thickness=cv2.FILLED)
    px = lab8[m > 0][::7].astype(np.float32) * scale
    if len(px) == 0:
        return False
    med = np.median(px, axis=0)
    if float(np.mean(np.linalg.norm(px - med, axis=1) < 15)) < uniform:
        return False
    centre = quad.mean(axis=0)
    off = 0.03 * max(h, w)
    for i in range(4):
        a, b = quad[i], quad[(i + 1) % 4]
        mid = (a + b) / 2
        if min(mid[0], mid[1], w - 1 - mid[0], h - 1 - mid[1]) < 0.02 * max(h, w):
            continue  # an edge along the photo's border: the desk may go on past it
        normal = np.array([-(b - a)[1], (b - a)[0]], float)
        normal /= max(np.hypot(*normal), 1e-9)
        if np.dot(mid - centre, normal) < 0:
            normal = -normal
        t = np.linspace(0.15, 0.85, 15)[:, None]
        q = a + t * (b - a) + off * normal
        inside = (q[:, 0] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] >= 0) & (q[:, 1] <= h - 1)
        if inside.sum() < 5:
            continue
        q = q[inside].round().astype(int)
        beyond = lab8[q[:, 1], q[:, 0]].astype(np.float32) * scale
        if float(np.mean(np.linalg.norm(beyond - med, axis=1) < 25)) > 0.5:  # shading, not an edge
            return False
    return True


def _on_border(corners: np.ndarray, shape) -> list[int]:
    h, w = shape[:2]
    return [i for i, (x, y) in enumerate(corners) if min(x, y, w - 1 - x, h - 1 - y) < 3]


def find_desk_corners(image: np.ndarray, min_fraction: float = 0.15, source: str = "image") -> np.ndarray:
    """The desk's corners, found as the largest convex quadrilateral in view.

    Candidate regions come from Otsu thresholds of the lightness and of each
    colour channel and from closed Canny edges; each region's outer contour is
    simplified to a polygon and kept when it is a convex quadrilateral covering
    at least ``min_fraction`` of the image (and not the whole frame).  Returns
    the corners near-left first (the person at the bottom of the photo);
    raises :class:`CornerError` when no quadrilateral is found or one of its
    corners is on the photo's edge (:func:`locate_desk` bounds such a desk instead).
    """
    h, w = image.shape[:2]
    best = _quadrilaterals(image, min_fraction, 0.97)
    if best is None:
        raise CornerError(f"{source}: found no desk (no convex quadrilateral covering at least "
                          f"{min_fraction:.0%} of the image); give the corners with --desk-corners")
    corners = _refine(image, order_corners(best))
    # A desk cut off by the frame still looks like a quadrilateral, with corners on the border: refuse it.
    for i in _on_border(corners, image.shape):
        x, y = corners[i]
        raise CornerError(f"{source}: the desk's {CORNER_ORDER[i]} corner ({x:.0f}, {y:.0f}) is on the edge of "
                          "the photo, so the desk may be cut off; photograph the whole desk or give --desk-corners")
    return check_corners(corners, image.shape, source=f"{source}: detected corners")


#: the side (pixels) the photo is shrunk to for finding the desk: its outline needs no more, and a 12 MP
#: photo would take seconds
LOCATE_SIDE = 1000
#: a quadrilateral smaller than this share of the photo is taken for an object on a desk that fills the frame
LOCATE_MIN_SHARE = 0.4
#: the share of a desk's pixels close to its median colour (see :func:`_quadrilaterals`)
LOCATE_UNIFORM = 0.85


def locate_desk(image: np.ndarray, source: str = "image") -> tuple[np.ndarray, str, list[str]]:
    """The desk in a photo as people take them: ``(corners, how, notes)``, never a failure.

    ``how`` is ``"found"`` (a convex quadrilateral covering at least
    ``LOCATE_MIN_SHARE`` of the photo, its corners inside it), ``"bounded"``
    (such a quadrilateral with corners on the photo's edge: the desk runs on
    past the photo there, and the part in view stands for the desk) or
    ``"frame"`` (no such quadrilateral: the desk fills the photo, or does not
    stand out from the floor, and the photo's frame bounds it).  ``notes`` say
    what was assumed, for a warning.  Corners are near-left first, pixels of
    ``image``; the search runs on a copy shrunk to ``LOCATE_SIDE`` pixels.
    """
    h, w = image.shape[:2]
    scale = min(1.0, LOCATE_SIDE / max(h, w))
    small = image if scale == 1.0 else cv2.resize(image, (max(16, round(w * scale)), max(16, round(h * scale))),
                                                  interpolation=cv2.INTER_AREA)
    best = _quadrilaterals(small, LOCATE_MIN_SHARE, 0.97, uniform=LOCATE_UNIFORM)
    frame = np.array([(0, h - 1), (w - 1, h - 1), (w - 1, 0), (0, 0)], dtype=float)
    if best is None:
        return frame, "frame", ["found no desk outline (the desk fills the photo, or does not stand out from the "
                                "floor): the photo's frame is taken as the desk; give --desk-corners if it is not"]
    corners = order_corners(best) / scale
    corners = _refine(image, corners) if scale == 1.0 else corners
    corners[:, 0] = np.clip(corners[:, 0], 0, w - 1)
    corners[:, 1] = np.clip(corners[:, 1], 0, h - 1)
    cut = _on_border(corners, image.shape)
    try:
        corners = check_corners(corners, image.shape, source=f"{source}: detected corners")
    except CornerError:
        return frame, "frame", ["the desk outline found is not a usable quadrilateral: the photo's frame is taken "
                                "as the desk; give --desk-corners if it is not"]
    if cut:
        names = ", ".join(CORNER_ORDER[i] for i in cut)
        return corners, "bounded", [f"the desk runs past the photo's edge at its {names} corner"
                                    f"{'s' if len(cut) > 1 else ''}: the part in view is taken as the whole desk "
                                    "(positions and sizes are scaled to --desk-size); give --desk-corners to place "
                                    "it exactly"]
    return corners, "found", []


def _refine(image: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Sub-pixel corner positions: intersect lines fitted to each edge's strongest gradients."""
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    gray = cv2.GaussianBlur(gray, (5, 5), 0).astype(np.float32)
    gx, gy = cv2.Sobel(gray, cv2.CV_32F, 1, 0), cv2.Sobel(gray, cv2.CV_32F, 0, 1)
    mag = np.hypot(gx, gy)
    h, w = gray.shape
    lines = []
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        length = float(np.hypot(*(b - a)))
        if length < 20:
            return corners
        t = np.linspace(0.1, 0.9, max(10, int(length / 4)))
        normal = np.array([-(b - a)[1], (b - a)[0]]) / length
        pts, wts = [], []
        for s in t:
            p = a + s * (b - a)
            offs = np.arange(-6, 7)
            q = p[None, :] + offs[:, None] * normal[None, :]
            xi = np.clip(np.round(q[:, 0]).astype(int), 0, w - 1)
            yi = np.clip(np.round(q[:, 1]).astype(int), 0, h - 1)
            m = mag[yi, xi]
            k = int(np.argmax(m))
            if m[k] <= 0 or k in (0, len(offs) - 1):
                continue
            # parabola through the peak and its neighbours for the sub-pixel offset
            l, c, r = m[k - 1], m[k], m[k + 1]
            den = l - 2 * c + r
            sub = 0.5 * (l - r) / den if den != 0 else 0.0
            pts.append(p + (offs[k] + sub) * normal)
            wts.append(m[k])
        if len(pts) < 5:
            return corners
        pts = np.array(pts)
        vx, vy, x0, y0 = cv2.fitLine(pts.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        lines.append((np.array([x0, y0]), np.array([vx, vy])))
    out = []
    for i in range(4):
        (p1, d1), (p2, d2) = lines[(i - 1) % 4], lines[i]
        m = np.array([d1, -d2]).T
        if abs(np.linalg.det(m)) < 1e-9:
            return corners
        s = np.linalg.solve(m, p2 - p1)
        out.append(p1 + s[0] * d1)
    out = np.array(out)
    # Refinement only nudges; a big jump means an edge latched onto something else.
    if np.max(np.hypot(*(out - corners).T)) > 8:
        return corners
    return out
