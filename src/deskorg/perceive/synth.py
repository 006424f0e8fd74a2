"""Synthetic overhead photos of a desk with known objects: test data and demos for perception.

:func:`synth_photo` draws a textured desk under uneven light, objects of every
colour and shape at random positions and rotations with shading, highlights
and soft shadows, then views it through a random perspective (a tilted
camera), blurs it and adds sensor noise.  It returns the photo, the desk's
corners in it and the true scene (positions, footprints and attributes), so
that the whole perception pipeline can be scored against the truth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from ..core.domain import COLORS, SHAPES, Desk, DeskObject, Scene
from ..errors import InputError
from .annotators import (
    SIZE_THRESHOLD,  # the truth's sizes use the annotator's default threshold
)

#: albedo (B, G, R) per colour; "other" is drawn as one of several other hues
PALETTE = {
    "red": [(40, 35, 200), (60, 50, 185), (30, 20, 160)],
    "blue": [(190, 90, 30), (170, 70, 20), (210, 120, 50)],
    "black": [(30, 30, 30), (40, 38, 36), (22, 24, 28)],
    "green": [(60, 160, 40), (80, 140, 30), (50, 180, 90)],
    "yellow": [(40, 210, 235), (20, 200, 220), (60, 225, 240)],
    "other": [(160, 50, 130), (30, 130, 240), (235, 235, 235), (200, 120, 220)],  # purple, orange, white, pink
}
OTHER_NAMES = ("purple", "orange", "white", "pink")


@dataclass(frozen=True)
class SynthPhoto:
    """A synthetic photo: ``image`` (BGR uint8), the desk ``corners`` in it and the true ``scene``."""

    image: np.ndarray
    corners: np.ndarray
    scene: Scene


def _outline(shape: str, rng: np.random.Generator, kind_other: str | None = None) -> tuple[np.ndarray, str]:
    """An outline (N, 2) in metres centred on its centroid, and the variant drawn."""
    if shape == "cylinder":
        r = rng.uniform(0.028, 0.055)
        t = np.linspace(0, 2 * np.pi, 96, endpoint=False)
        return np.stack([r * np.cos(t), r * np.sin(t)], 1), "disc"
    if shape == "cube":
        s = rng.uniform(0.05, 0.1) / 2
        return np.array([(-s, -s), (s, -s), (s, s), (-s, s)]), "square"
    if shape == "rectangle":
        w = rng.uniform(0.035, 0.1)
        length = min(0.26, w * rng.uniform(1.7, 3.5))
        return np.array([(-length / 2, -w / 2), (length / 2, -w / 2), (length / 2, w / 2), (-length / 2, w / 2)]), "bar"
    kind = kind_other or rng.choice(["triangle", "ellipse", "ell"])
    if kind == "triangle":
        s = rng.uniform(0.08, 0.13)
        pts = np.array([(0, 0), (s, 0), (s / 2, s * math.sqrt(3) / 2)])
    elif kind == "ellipse":
        a = rng.uniform(0.05, 0.08)
        b = a / rng.uniform(1.8, 2.3)
        t = np.linspace(0, 2 * np.pi, 96, endpoint=False)
        pts = np.stack([a * np.cos(t), b * np.sin(t)], 1)
    else:  # an L-shaped block
        s, t_ = rng.uniform(0.08, 0.13), rng.uniform(0.035, 0.05)
        pts = np.array([(0, 0), (s, 0), (s, t_), (t_, t_), (t_, s), (0, s)])
    return pts - _centroid(pts), str(kind)


def _centroid(pts: np.ndarray) -> np.ndarray:
    x, y = pts[:, 0], pts[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = cr.sum() / 2
    return np.array([((x + xn) * cr).sum() / (6 * a), ((y + yn) * cr).sum() / (6 * a)])


def _area(pts: np.ndarray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return abs(float((x * np.roll(y, -1) - np.roll(x, -1) * y).sum())) / 2


def _layout(n: int, desk: Desk, rng: np.random.Generator, shapes, colors):
    """Non-overlapping objects with a gap, away from the desk's edges and from the quadrant axes."""
    objs = []
    for i in range(n):
        shape, color = shapes[i], colors[i]
        for _ in range(400):
            pts, variant = _outline(shape, rng)
            a = _area(pts)
            if abs(math.log(a / SIZE_THRESHOLD)) < math.log(1.2):
                continue  # keep the true size clear of the threshold
            ang = rng.uniform(0, np.pi)
            rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
            local = pts @ rot.T
            rad = float(np.max(np.hypot(local[:, 0], local[:, 1])))
            if rad + 0.03 >= min(desk.width, desk.depth) / 2:
                continue  # this outline does not fit on the desk at all
            x = rng.uniform(-desk.width / 2 + rad + 0.03, desk.width / 2 - rad - 0.03)
            y = rng.uniform(-desk.depth / 2 + rad + 0.03, desk.depth / 2 - rad - 0.03)
            if abs(x) < 0.03 or abs(y) < 0.03:
                continue  # quadrant of a centre on an axis is a coin toss at 1 cm accuracy
            if all(math.hypot(x - ox, y - oy) > rad + orad + 0.04 for ox, oy, orad, *_ in objs):
                objs.append((x, y, rad, local + (x, y), shape, color, variant, a))
                break
        else:
            raise InputError(f"n_objects {n}: could not place that many objects apart on a {desk.width:g} x "
                             f"{desk.depth:g} m desk; expected fewer objects or a larger desk")
    return objs


def synth_photo(n_objects: int = 8, seed: int = 0, *, desk: Desk = Desk(1.6, 0.9), width: int = 1000,
                height: int = 750, perspective: float = 1.0, noise: float = 3.0, blur: float = 1.0,
                shadows: bool = True, desk_color: tuple[int, int, int] | None = None) -> SynthPhoto:
    """A photo-like overhead image of ``n_objects`` random objects on ``desk``.

    Colours and shapes cycle through every value of the domains (shuffled) so
    that every class appears; ``perspective`` scales how far the desk's far
    edge is foreshortened (0 = a camera straight above); ``desk_color`` (B, G, R)
    replaces the light wood tones drawn at random.  Reproducible from ``seed``.
    """
    rng = np.random.default_rng(seed)
    shapes = [SHAPES[i % len(SHAPES)] for i in rng.permutation(n_objects)]
    colors = [COLORS[i % len(COLORS)] for i in rng.permutation(n_objects)]
    objs = _layout(n_objects, desk, rng, shapes, colors)

    ppm = 1000.0  # the canvas is drawn finer than the photo and then viewed through the camera
    cw, ch = int(round(desk.width * ppm)), int(round(desk.depth * ppm))
    yy, xx = np.mgrid[0:ch, 0:cw].astype(np.float32)
    # Desk albedo: light wood with grain (stripes along x, wobbling) and fine noise.
    base = np.array(desk_color if desk_color is not None else
                    rng.choice([(120, 150, 175), (150, 160, 165), (110, 135, 160)]), np.float32)
    wobble = 6 * np.sin(xx / rng.uniform(90, 160) + rng.uniform(0, 6)) + 3 * np.sin(xx / 37.0)
    grain = 0.04 * np.sin((yy + wobble) / rng.uniform(5, 9)) + 0.02 * np.sin((yy + 2 * wobble) / 2.3)
    fine = cv2.GaussianBlur(rng.normal(0, 0.03, (ch, cw)).astype(np.float32), (0, 0), 2)
    albedo = base[None, None, :] * (1 + grain + fine)[..., None]

    to_px = lambda p: np.stack([(p[:, 0] + desk.width / 2) * ppm, (desk.depth / 2 - p[:, 1]) * ppm], 1)
    masks = []
    lit = np.zeros((ch, cw), np.float32)  # per-object highlights
    for x, y, rad, poly, shape, color, variant, _ in objs:
        m = np.zeros((ch, cw), np.uint8)
        cv2.fillPoly(m, [np.round(to_px(poly) * 16).astype(np.int32)], 255, cv2.LINE_AA, shift=4)
        masks.append(m)
        # work in the object's bounding window only: the rest of the canvas is untouched
        cx, cy = to_px(np.array([[x, y]]))[0]
        r = int(rad * ppm) + 3
        x0, x1, y0, y1 = max(0, int(cx) - r), min(cw, int(cx) + r + 1), max(0, int(cy) - r), min(ch, int(cy) + r + 1)
        win = (slice(y0, y1), slice(x0, x1))
        mf = m[win].astype(np.float32)[..., None] / 255
        wy, wx = yy[win], xx[win]
        tint = np.array(PALETTE[color][rng.integers(len(PALETTE[color]))], np.float32)
        tint = np.clip(tint * rng.uniform(0.9, 1.1) * rng.uniform(0.97, 1.03, 3), 0, 255)
        # shading across the object: a linear ramp in a random direction
        th = rng.uniform(0, 2 * np.pi)
        ramp = 1 + 0.15 * ((wx - cx) * math.cos(th) + (wy - cy) * math.sin(th)) / (rad * ppm)
        obj = tint[None, None, :] * ramp[..., None]
        albedo[win] = albedo[win] * (1 - mf) + obj * mf
        if rng.random() < 0.6:  # a specular highlight: a small soft bright spot
            r_spot = min(rad, 0.035) * ppm  # a reflection of the lamp: its size does not grow with the object
            hx, hy = cx + rng.uniform(-0.3, 0.3) * r_spot, cy + rng.uniform(-0.3, 0.3) * r_spot
            spot = np.exp(-((wx - hx) ** 2 + (wy - hy) ** 2) / (2 * (0.18 * r_spot) ** 2))
            lit[win] += 0.7 * spot * mf[..., 0]

    # Light: a broad gradient and vignette, soft shadows cast by the objects onto the desk.
    gx, gy = rng.uniform(-0.25, 0.25, 2)
    illum = 1.0 + gx * (xx / cw - 0.5) + gy * (yy / ch - 0.5)
    illum *= 1 - 0.25 * (((xx / cw - 0.5) ** 2 + (yy / ch - 0.5) ** 2) / 0.5)
    if shadows and masks:
        allm = np.max(masks, axis=0).astype(np.float32) / 255
        dx, dy = rng.uniform(-15, 15, 2)
        shifted = cv2.warpAffine(allm, np.float32([[1, 0, dx], [0, 1, dy]]), (cw, ch))
        soft = cv2.GaussianBlur(shifted, (0, 0), 9)
        illum *= 1 - 0.3 * soft * (1 - allm)
    canvas = albedo * illum[..., None]
    canvas = canvas + (255 - canvas) * np.clip(lit, 0, 1)[..., None]
    canvas = np.clip(canvas, 0, 255).astype(np.uint8)

    # The camera: the desk's canvas seen through a random perspective inside a floor.
    floor = np.array(rng.choice([(60, 55, 50), (45, 50, 60), (80, 70, 75)]), np.float32)
    floor_img = floor[None, None, :] * (1 + cv2.GaussianBlur(rng.normal(0, 0.15, (height, width)).astype(np.float32),
                                                             (0, 0), 3))[..., None]
    img = np.clip(floor_img, 0, 255).astype(np.uint8)
    mx, inset = 0.07 * width, perspective * rng.uniform(0.08, 0.14) * width
    j = lambda s: rng.uniform(-s, s)
    # the desk fits the frame at its aspect ratio: near edge at the bottom, far edge higher and narrower
    near_y, far_y = height - 0.07 * height + j(8), 0.12 * height + j(10)
    corners = np.array([
        (mx + j(15), near_y + j(6)),
        (width - mx + j(15), near_y + j(6)),
        (width - mx - inset + j(15), far_y + j(6)),
        (mx + inset + j(15), far_y + j(6)),
    ], dtype=np.float64)
    src = np.float32([(0, ch), (cw, ch), (cw, 0), (0, 0)])
    hmg = cv2.getPerspectiveTransform(src, corners.astype(np.float32))
    soft_canvas = cv2.GaussianBlur(canvas, (0, 0), 0.8)  # anti-alias before the camera downsamples
    warped = cv2.warpPerspective(soft_canvas, hmg, (width, height), flags=cv2.INTER_AREA)
    cover = cv2.warpPerspective(np.full((ch, cw), 255, np.uint8), hmg, (width, height), flags=cv2.INTER_LINEAR)
    a = (cover.astype(np.float32) / 255)[..., None]
    img = (warped * a + img * (1 - a))
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    img = img + rng.normal(0, noise, img.shape)
    img = np.clip(img, 0, 255).astype(np.uint8)

    objects = []
    for i, (x, y, rad, poly, shape, color, variant, area) in enumerate(objs, start=1):
        xs, ys = poly[:, 0], poly[:, 1]
        objects.append(DeskObject(
            id=f"o{i}", name=f"{color} {variant}", color=color, shape=shape,
            size="large" if area >= SIZE_THRESHOLD else "small",
            x=float(x), y=float(y), w=float(xs.max() - xs.min()), d=float(ys.max() - ys.min()),
            polygon=tuple((float(px), float(py)) for px, py in poly),
            extra={"variant": variant, "area": area}))
    scene = Scene(scene=f"synth-{seed}", objects=tuple(objects), desk=desk)
    return SynthPhoto(image=img, corners=corners, scene=scene)


@dataclass(frozen=True)
class RoomPhoto:
    """A drawn photo of a desk among other surfaces: ``image`` (BGR uint8), the desk's ``corners`` in it
    (they may lie outside the frame: the desk runs past the photo there), the true ``scene``, each true
    object's ``boxes`` in the photo ([x, y, w, h] pixels, in the scene's order; objects the chair hides
    are left out of both) and the share of the frame the desk covers (``desk_share``)."""

    image: np.ndarray
    corners: np.ndarray
    scene: Scene
    boxes: tuple[tuple[float, float, float, float], ...]
    desk_share: float
    hidden: tuple[tuple[float, float, float, float], ...] = ()  # boxes of objects cut by the frame or the chair


#: (B, G, R) of the surfaces round a desk: walls (plain, often light), floors and chairs
WALLS = ((205, 210, 215), (170, 190, 200), (225, 225, 222), (150, 160, 150), (120, 140, 170))
FLOORS = ((60, 55, 50), (90, 110, 130), (140, 140, 135), (45, 60, 85), (170, 175, 180))
CHAIRS = ((35, 35, 38), (60, 45, 40), (40, 40, 120), (110, 80, 50))
#: desk tops: light and dark wood, grey and white laminate (B, G, R)
DESKS = ((120, 150, 175), (70, 100, 140), (150, 160, 165), (110, 135, 160), (200, 205, 205), (60, 80, 105))


def synth_room_photo(n_objects: int = 6, seed: int = 0, *, desk_share: float | None = None, width: int = 1000,
                     height: int = 750, noise: float = 3.0) -> RoomPhoto:
    """A photo of a desk that fills only part of the frame, beside a wall, a floor and a chair of other
    colours, with its near edge (and often a side) running past the photo: the case where the desk is not
    bounded by corners in view.  ``desk_share`` (0.1-0.9; default drawn in 0.25-0.6) is the share of the
    frame the desk covers.  Reproducible from ``seed``."""
    rng = np.random.default_rng(seed + 7919)
    share = float(rng.uniform(0.25, 0.6)) if desk_share is None else float(desk_share)
    if not 0.1 <= share <= 0.9:
        raise InputError(f"desk_share = {desk_share!r}: expected a share of the frame in 0.1..0.9")
    desk_bgr = DESKS[rng.integers(len(DESKS))]
    p = synth_photo(n_objects, seed, width=width, height=height, perspective=rng.uniform(0.0, 0.6),
                    noise=0.0, blur=0.0, desk_color=desk_bgr)
    # the room: a wall above, a floor below it, a chair at the near edge
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    wall, floor, chair = (np.array(c[rng.integers(len(c))], np.float32) for c in (WALLS, FLOORS, CHAIRS))
    wall_y = rng.uniform(0.15, 0.45) * height
    tex = cv2.GaussianBlur(rng.normal(0, 0.06, (height, width)).astype(np.float32), (0, 0), 2)
    room = np.where((yy < wall_y)[..., None], wall * (1 - 0.15 * yy / height)[..., None],
                    floor * (1 + tex)[..., None])
    # the desk: scaled so that it covers `share` of the frame, its far edge near the wall, the near edge past
    # the photo's bottom, shifted sideways (often past a side)
    quad = p.corners.astype(np.float64)
    area = cv2.contourArea(quad.astype(np.float32))
    k = math.sqrt(share * width * height / area)
    far_y = wall_y + rng.uniform(-0.05, 0.1) * height
    for _ in range(3):  # the frame cuts the desk: grow k until the part in view covers `share`
        top = quad[:, 1].min()
        dx = rng.uniform(-0.3, 0.3) * width
        a = np.array([[k, 0, width / 2 + dx - k * width / 2], [0, k, far_y - k * top]])
        corners = np.hstack([quad, np.ones((4, 1))]) @ a.T
        m = np.zeros((height, width), np.uint8)
        cv2.fillPoly(m, [np.round(corners).astype(np.int32)], 1)
        seen = m.mean()
        if seen >= 0.9 * share:
            break
        k *= math.sqrt(share / max(seen, 1e-3))
    warped = cv2.warpAffine(p.image, a, (width, height), flags=cv2.INTER_AREA if k < 1 else cv2.INTER_LINEAR)
    img = np.where(m[..., None] > 0, warped.astype(np.float32), room)
    # the chair: a dark rounded seat at the bottom edge, over the desk's near part or beside it
    cx, cy = rng.uniform(0.15, 0.85) * width, height * rng.uniform(0.95, 1.1)
    ax_, ay_ = rng.uniform(0.12, 0.2) * width, rng.uniform(0.12, 0.22) * height
    seat = (((xx - cx) / ax_) ** 2 + ((yy - cy) / ay_) ** 2) < 1
    img = np.where(seat[..., None], chair * (1 + tex)[..., None], img)
    img = cv2.GaussianBlur(img, (0, 0), 1.0) + rng.normal(0, noise, img.shape)
    img = np.clip(img, 0, 255).astype(np.uint8)
    # the truth, as seen: each object's box through the desk's homography, then the affine
    d = p.scene.desk
    hmg = cv2.getPerspectiveTransform(
        np.float32([(-d.width / 2, -d.depth / 2), (d.width / 2, -d.depth / 2), (d.width / 2, d.depth / 2),
                    (-d.width / 2, d.depth / 2)]), corners.astype(np.float32))
    objects, boxes, hidden = [], [], []
    for o in p.scene.objects:
        pts = cv2.perspectiveTransform(np.asarray(o.polygon, np.float32)[None], hmg)[0]
        x0, y0 = pts.min(axis=0)
        x1, y1 = pts.max(axis=0)
        ix = np.clip(np.round(pts).astype(int), 0, [width - 1, height - 1])
        if x0 < 0 or y0 < 0 or x1 > width - 1 or y1 > height - 1 or seat[ix[:, 1], ix[:, 0]].any():
            hidden.append((float(x0), float(y0), float(x1 - x0), float(y1 - y0)))
            continue  # cut by the frame or under the chair: not in view as a whole
        objects.append(o)
        boxes.append((float(x0), float(y0), float(x1 - x0), float(y1 - y0)))
    scene = Scene(scene=f"room-{seed}", objects=tuple(objects), desk=d)
    seen = float(np.mean((m > 0) & ~seat))
    return RoomPhoto(image=img, corners=corners, scene=scene, boxes=tuple(boxes), desk_share=seen,
                     hidden=tuple(hidden))


@dataclass(frozen=True)
class TouchingPhoto:
    """A drawn top-down photo of objects of one colour pressed against each other: ``image`` (BGR uint8),
    the desk's ``corners`` (the frame), the ``desk`` and each object's box ``[x, y, w, h]`` in pixels."""

    image: np.ndarray
    corners: np.ndarray
    desk: Desk
    boxes: tuple[tuple[float, float, float, float], ...]


#: (B, G, R) of the pens and round things drawn by :func:`synth_touching_photo`
TOUCHING_COLOURS = ((35, 32, 30), (170, 80, 30), (40, 35, 190), (60, 150, 50))


def synth_touching_photo(seed: int = 0, *, width: int = 800, height: int = 500, noise: float = 2.5) -> TouchingPhoto:
    """A desk seen straight from above (1000 px/m) holding three groups of touching objects of one colour
    each: two pens in a V, a T or an X, two round things (a mug and a roll of tape) side by side a few
    millimetres apart, or a pen against the side of a box or a mug; under a light gradient, with soft shadows, wood grain and noise.  The case the split
    by shape (:mod:`deskorg.perceive.touching`) is for.  Reproducible from ``seed``."""
    rng = np.random.default_rng(seed + 104729)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    base = np.array(DESKS[rng.integers(len(DESKS))], np.float32)
    grain = 0.04 * np.sin((yy + 6 * np.sin(xx / rng.uniform(90, 160))) / rng.uniform(5, 9))
    img = base[None, None, :] * (1 + grain)[..., None]
    objects = np.zeros((height, width), np.uint8)
    boxes = []
    cells = [(int(width * (i + 0.5) / 3), int(height / 2)) for i in range(3)]
    for cx, cy in cells:
        colour = np.array(TOUCHING_COLOURS[rng.integers(len(TOUCHING_COLOURS))], np.float32)
        kind = rng.choice(["V", "T", "X", "discs", "against"])
        cx, cy = cx + int(rng.integers(-20, 21)), cy + int(rng.integers(-40, 41))
        parts = []
        if kind == "discs":
            r1, r2 = int(rng.integers(30, 46)), int(rng.integers(22, 34))
            t = rng.uniform(0, np.pi)
            gap = float(rng.uniform(1, 4))
            for (px, py, r) in ((cx, cy, r1), (cx + (r1 + r2 + gap) * math.cos(t), cy + (r1 + r2 + gap) * math.sin(t), r2)):
                m = np.zeros((height, width), np.uint8)
                cv2.circle(m, (int(round(px)), int(round(py))), r, 255, cv2.FILLED, cv2.LINE_AA)
                parts.append(m)
        elif kind == "against":  # a pen against the side of a box or a mug
            m = np.zeros((height, width), np.uint8)
            t = rng.uniform(0, 2 * np.pi)
            if rng.random() < 0.5:
                r = int(rng.integers(32, 46))
                cv2.circle(m, (cx, cy), r, 255, cv2.FILLED, cv2.LINE_AA)
                reach = r
            else:
                bw, bh = float(rng.uniform(60, 100)), float(rng.uniform(60, 100))
                box = cv2.boxPoints(((cx, cy), (bw, bh), float(np.degrees(t))))
                cv2.fillPoly(m, [np.round(box * 16).astype(np.int32)], 255, cv2.LINE_AA, shift=4)
                reach = bw / 2
            parts.append(m)
            length, w = float(rng.uniform(110, 150)), int(rng.integers(9, 13))
            d = np.array([math.cos(t), math.sin(t)])
            a2 = t + rng.uniform(-0.6, 0.6)
            p0 = np.array([cx, cy], float) + (reach + w / 2) * d
            q0 = p0 + length * np.array([math.cos(a2), math.sin(a2)])
            pen = np.zeros((height, width), np.uint8)
            cv2.line(pen, tuple(int(round(v)) for v in p0), tuple(int(round(v)) for v in q0), 255, w, cv2.LINE_AA)
            parts.append(pen)
        else:
            length, w = float(rng.uniform(120, 150)), int(rng.integers(9, 13))
            a1 = rng.uniform(0, np.pi)
            a2 = a1 + rng.choice([-1, 1]) * rng.uniform(np.radians(35), np.radians(90))
            d1, d2 = np.array([math.cos(a1), math.sin(a1)]), np.array([math.cos(a2), math.sin(a2)])
            c = np.array([cx, cy], float)
            if kind == "V":  # end to end
                segs = [(c, c + length * d1), (c, c + length * d2)]
            elif kind == "T":  # one's end on the other's side
                segs = [(c - length / 2 * d1, c + length / 2 * d1), (c + w / 2 * d2, c + length * d2)]
            else:  # one across the other
                segs = [(c - length / 2 * d1, c + length / 2 * d1), (c - length / 2 * d2, c + length / 2 * d2)]
            for p, q in segs:
                m = np.zeros((height, width), np.uint8)
                cv2.line(m, tuple(int(round(v)) for v in p), tuple(int(round(v)) for v in q), 255, w, cv2.LINE_AA)
                parts.append(m)
        for m in parts:
            ys, xs = np.nonzero(m > 127)
            boxes.append((float(xs.min()), float(ys.min()), float(xs.max() - xs.min() + 1), float(ys.max() - ys.min() + 1)))
            a = (m.astype(np.float32) / 255)[..., None]
            shade = colour * rng.uniform(0.9, 1.1)
            img = img * (1 - a) + shade[None, None, :] * a
            objects = np.maximum(objects, m)
    allm = objects.astype(np.float32) / 255
    dx, dy = rng.uniform(-8, 8, 2)
    soft = cv2.GaussianBlur(cv2.warpAffine(allm, np.float32([[1, 0, dx], [0, 1, dy]]), (width, height)), (0, 0), 6)
    gx, gy = rng.uniform(-0.2, 0.2, 2)
    illum = (1.0 + gx * (xx / width - 0.5) + gy * (yy / height - 0.5)) * (1 - 0.25 * soft * (1 - allm))
    img = cv2.GaussianBlur(img * illum[..., None], (0, 0), 0.8) + rng.normal(0, noise, img.shape)
    img = np.clip(img, 0, 255).astype(np.uint8)
    corners = np.array([(0, height - 1), (width - 1, height - 1), (width - 1, 0), (0, 0)], float)
    return TouchingPhoto(image=img, corners=corners, desk=Desk(width / 1000.0, height / 1000.0), boxes=tuple(boxes))
