"""The photo pipeline: from an overhead photo of a desk to a scene with colour, shape, size and positions.

Needs the ``vision`` extra (OpenCV), imported with this module (``import deskorg.perceive`` does not load it).

>>> from deskorg.perceive import perceive          # doctest: +SKIP
>>> scene = perceive("desk.jpg", Desk(1.6, 0.9))    # doctest: +SKIP

The pipeline: read the photo; the desk's corners (given, or found as the
largest convex quadrilateral) give a homography to the desk frame and a
rectified top-down view; objects come from the built-in segmenter (a plain
desk) or from an external detector's instance masks in the COCO results
format; the visual annotators name each object's colour, shape and size with
a confidence.  docs/perception.md documents every threshold.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..core.domain import Desk, DeskObject, Scene
from ..core.reading import read_bytes
from ..errors import ImageError  # noqa: F401  (re-exported: defined in deskorg.errors)
from . import annotators
from .annotators import LOW_CONFIDENCE, SIZE_THRESHOLD, Annotation
from .coco import Detection, load_detections
from .fuse import NOT_ON_DESK, FuseParams, ViewBox, box_in_view, edge_map, fuse
from .homography import (
    CornerError,
    DeskView,
    PerceptionError,
    check_corners,
    desk_view,
    find_desk_corners,
    locate_desk,
    parse_corners,
)
from .labels import place_labels
from .region import desk_region, object_regions
from .segment import SegmentParams, lab_float, segment_scored, segmentation

__all__ = [
    "LOW_CONFIDENCE",
    "SIZE_THRESHOLD",
    "Annotation",
    "CornerError",
    "Detection",
    "DETECTORS",
    "DeskView",
    "FuseParams",
    "ImageError",
    "PerceptionError",
    "SegmentParams",
    "check_corners",
    "desk_view",
    "find_desk_corners",
    "image_size",
    "locate_desk",
    "load_detections",
    "load_image",
    "overlay",
    "overlay_png",
    "parse_corners",
    "perceive",
    "view_resolution",
]

#: top-down view resolution at least: 2 mm per pixel, finer than a 1 m wide desk in a 1000 px photo
PX_PER_M = 500.0
#: the most pixels of a top-down view made at the photo's own resolution (a 12 MP photo of a 1.4 x 0.75 m desk
#: would give 6 MP, at 2 s on one core; a million keeps 1 mm per pixel on such a desk)
VIEW_PIXELS = 1_000_000


def view_resolution(corners: np.ndarray, desk: Desk) -> float:
    """Pixels per metre of the top-down view: the photo's own resolution over the desk, at least
    ``PX_PER_M`` and at most what keeps the view within ``VIEW_PIXELS``."""
    c = np.asarray(corners, float)
    area = 0.5 * abs(sum(c[i, 0] * c[(i + 1) % 4, 1] - c[(i + 1) % 4, 0] * c[i, 1] for i in range(4)))
    native = math.sqrt(area / (desk.width * desk.depth))
    return round(min(max(native, PX_PER_M), math.sqrt(VIEW_PIXELS / (desk.width * desk.depth))), 1)


#: the most pixels a photo may have (50 MP, a phone's largest setting; the top-down view needs far fewer),
#: checked from the file's header before decoding where the format allows (PNG, JPEG): a 1 MB PNG may claim 10^10
MAX_IMAGE_PIXELS = 50_000_000
#: the largest image file read
MAX_IMAGE_BYTES = 512 * 1024**2


def _image_read_error(problems) -> ImageError:
    return ImageError(str(problems[0]))


def image_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's IHDR or a JPEG's frame header, without decoding; ``None`` otherwise."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if data[:2] == b"\xff\xd8":
        i = 2
        while i + 4 <= len(data):
            if data[i] != 0xFF:
                return None
            marker = data[i + 1]
            if marker == 0xFF:  # fill byte
                i += 1
                continue
            if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
                i += 2
                continue
            seg = int.from_bytes(data[i + 2:i + 4], "big")
            if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                if i + 9 > len(data):
                    return None
                return int.from_bytes(data[i + 7:i + 9], "big"), int.from_bytes(data[i + 5:i + 7], "big")
            i += 2 + seg
    return None


def load_image(image: Any, source: str | None = None) -> tuple[np.ndarray, str]:
    """A photo as a BGR uint8 array and a name for messages; ``image`` is a path or an array."""
    if isinstance(image, np.ndarray):
        img, name = image, source or "<image>"
    else:
        data, name = read_bytes(image, "an image file (PNG, JPEG, ...)", _image_read_error, max_bytes=MAX_IMAGE_BYTES)
        name = source or name
        size = image_size(data)
        if size is not None and size[0] * size[1] > MAX_IMAGE_PIXELS:
            raise ImageError(f"{name}: its header says {size[0]} x {size[1]} pixels, more than the "
                             f"{MAX_IMAGE_PIXELS:,} a photo may have; expected a photo (resize it)")
        try:
            img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
        except cv2.error as e:  # e.g. OpenCV's own CV_IO_MAX_IMAGE_PIXELS limit, for formats not checked above
            raise ImageError(f"{name}: cannot be decoded ({str(e).strip().splitlines()[-1][:200]}); expected a "
                             f"photo of at most {MAX_IMAGE_PIXELS:,} pixels") from None
        if img is None:
            raise ImageError(f"{name}: not a readable image, expected PNG, JPEG, TIFF, BMP or WebP")
        if img.shape[0] * img.shape[1] > MAX_IMAGE_PIXELS:
            raise ImageError(f"{name}: {img.shape[1]} x {img.shape[0]} pixels, more than the "
                             f"{MAX_IMAGE_PIXELS:,} a photo may have; expected a photo (resize it)")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if img.ndim != 3 or img.shape[2] != 3 or min(img.shape[:2]) < 16:
        raise ImageError(f"{name}: image of shape {img.shape} is not a colour photo of at least 16x16 pixels")
    if img.dtype == np.uint16:
        img = (img / 257).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise ImageError(f"{name}: pixel type {img.dtype} is not supported, expected 8- or 16-bit")
    return img, name


def _footprint(mask: np.ndarray, view: DeskView) -> tuple[tuple[float, float], list, float, float]:
    """Centre, outline polygon (desk metres), area (m^2) and long-side angle (degrees from +x)."""
    m = mask.astype(np.uint8)
    mom = cv2.moments(m, binaryImage=True)
    cx, cy = mom["m10"] / mom["m00"], mom["m01"] / mom["m00"]
    centre = view.top_to_desk([(cx, cy)])[0]
    cs, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cnt = max(cs, key=cv2.contourArea)
    approx = cv2.approxPolyDP(cnt, 1.0, True).reshape(-1, 2)  # 2 mm at the default scale: no pixel staircase
    if len(approx) < 3:
        approx = cnt.reshape(-1, 2)
    poly = view.top_to_desk(approx)
    area = mom["m00"] / view.px_per_m ** 2
    (_, _), (rw, rh), ang = cv2.minAreaRect(cnt)
    ang = ang if rw >= rh else ang + 90.0
    # image rows run against desk +y, so angles flip sign
    angle = (-ang) % 180.0
    return (float(centre[0]), float(centre[1])), [(round(float(x), 4), round(float(y), 4)) for x, y in poly], \
        float(area), round(float(angle), 1)


def _object(i: int, mask: np.ndarray, view: DeskView, top: np.ndarray, lab: np.ndarray, name: str | None,
            size_threshold: float, extra: dict) -> DeskObject:
    (x, y), poly, area, angle = _footprint(mask, view)
    ann = {"color": annotators.colour(top, mask, view.px_per_m, lab), "shape": annotators.shape(mask),
           "size": annotators.size(area, size_threshold)}
    xs, ys = [p[0] for p in poly], [p[1] for p in poly]
    hw, hd = view.desk.width / 2, view.desk.depth / 2
    out_extra = dict(extra)
    out_extra["confidence"] = {k: a.confidence for k, a in ann.items()}
    out_extra["low_confidence"] = [k for k, a in ann.items() if a.low]
    out_extra["angle"] = angle
    out_extra["features"] = {**ann["color"].features, **ann["shape"].features, "area": round(area, 6)}
    return DeskObject(
        id=f"o{i}", name=name or f"object {i}", color=ann["color"].value, shape=ann["shape"].value,
        size=ann["size"].value, x=round(min(max(x, -hw), hw), 4), y=round(min(max(y, -hd), hd), 4),
        w=round(max(xs) - min(xs), 4), d=round(max(ys) - min(ys), 4), polygon=tuple(poly), extra=out_extra)


#: below this CIELAB chroma (99th percentile over the desk) a photo holds no colour to name
GRAY_CHROMA = 6.0
#: an object covering more of the desk than this is more likely clutter, glare or noise than one object
MAX_OBJECT_DESK_SHARE = 0.6


def _doubts(objects: list[DeskObject], top: np.ndarray, lab: np.ndarray, desk: Desk, name: str,
            notes: list[str] = ()) -> list[DeskObject]:
    """The objects, with colours dropped from a photo that has none, and a warning (``InputWarning``) for
    each reason to doubt what was found: a grayscale photo would otherwise be reported as confident
    blacks, and a photo of noise as one desk-sized "object"."""
    from dataclasses import replace

    from ..core.reading import Problem, warn

    doubts = list(notes)
    chroma = np.hypot(lab[..., 1], lab[..., 2])
    if objects and float(np.percentile(chroma, 99)) < GRAY_CHROMA:
        doubts.append("the photo has no colour (grayscale): object colours are left unknown")
        objects = [replace(o, color=None, extra={**o.extra, "confidence": {k: v for k, v in
                                                                           o.extra["confidence"].items()
                                                                           if k != "color"},
                                                 "low_confidence": [k for k in o.extra["low_confidence"]
                                                                    if k != "color"]})
                   for o in objects]
    for o in objects:
        share = (o.extra.get("features") or {}).get("area", 0.0) / (desk.width * desk.depth)
        if share > MAX_OBJECT_DESK_SHARE:
            doubts.append(f"object {o.id} covers {share:.0%} of the desk: the photo may not show the desk from "
                          "above (glare, clutter or noise?); check the overlay")
    warn([Problem(name, None, d) for d in doubts])
    return objects


#: the ``detector`` choices of :func:`perceive`
DETECTORS = ("auto", "nanodet", "builtin")
_NANODET: list = []  # the loaded detector, kept for the process (its graph takes a quarter second to load)


def _nanodet():
    from .detector import NanoDet

    if not _NANODET:
        det = NanoDet()
        det.model  # noqa: B018  (loads now: a missing or damaged file fails before any work)
        _NANODET.append(det)
    return _NANODET[0]


def _choose_detector(detector: str) -> tuple[str, str | None]:
    """``(the detector used, a note why it is not NanoDet)`` for ``perceive(detector=...)``: ``auto`` is NanoDet
    where its weights are found, else the built-in segmenter with a note; ``nanodet`` without them raises
    the detector's own error (how to install them)."""
    if detector == "builtin":
        return "builtin", None
    from ..errors import MissingExtraError
    from .detector import find_nanodet_weights

    try:
        find_nanodet_weights()
    except MissingExtraError as e:
        if detector == "nanodet":
            raise
        return "builtin", f"NanoDet's weights are not installed, so the built-in segmenter ran alone ({e.msg})"
    return "nanodet", None


#: a "dining table" detection scored TABLE_SCORE or more whose box covers TABLE_FILLS of the photo: the desk fills
#: the frame, and its region is not chosen among others (where a desk fills the frame under many things, a
#: closed laptop's lid, compact and holding a phone, outscored the desk: pexels_824197, table 0.46).  Chosen on
#: the train photos: 0.4 leaves unsplash_firmbee_gcsn (table 0.33, whose region keeps its arms and monitor out)
TABLE_SCORE, TABLE_FILLS = 0.4, 0.9


def _table_fills(boxes, shape) -> bool:
    """Whether the detector saw a table filling the photo (:data:`TABLE_SCORE`, :data:`TABLE_FILLS`)."""
    h, w = shape
    return any(d.label == "dining table" and d.score >= TABLE_SCORE
               and (d.box[2] - d.box[0]) * (d.box[3] - d.box[1]) >= TABLE_FILLS * w * h for d in boxes)


def _desk_and_view(img: np.ndarray, desk: Desk, corners, name: str, px_per_m: float | None,
                   search_region: bool = True, boxes=()):
    """The desk in the photo and its top-down view: ``(how, notes, view, top, lab, region)``.  ``corners``
    ``None``: found (:func:`locate_desk`); where the frame may hold a wall, a floor or a chair beside the
    desk (``search_region``), its region is chosen among them (``region``: rectified ``(hull, surface)``
    masks, else ``None``), unless the detector's ``boxes`` (:class:`~deskorg.perceive.detector.BoxDetection`)
    hold a table filling the photo (:func:`_table_fills`); where the desk fills the frame, the large regions of
    the desk objects they box are left out of its colours."""
    how, notes = "given", []
    found = corners is None
    if found:
        corners, how, notes = locate_desk(img, source=name)
    px_per_m_given = px_per_m
    if px_per_m is None:
        px_per_m = view_resolution(corners, desk)
    view = desk_view(corners, desk, px_per_m, image_shape=img.shape)
    top = view.rectify(img)
    lab = lab_float(top)
    region = None
    if found and how in ("frame", "bounded") and search_region and not _table_fills(boxes, img.shape[:2]):
        # the frame may hold a wall, a floor or a chair beside the desk: find the desk's region among them.
        # A quadrilateral cut by the photo's edge that holds under half of that region is another surface
        # (a plain wall is as uniform as a desk): the frame and the region replace it.
        r = desk_region(img)
        if r is not None and how == "bounded":
            quad = np.zeros(img.shape[:2], np.uint8)
            cv2.fillPoly(quad, [np.round(corners).astype(np.int32)], 1)
            if (quad[r.hull] > 0).mean() < 0.5:
                h, w = img.shape[:2]
                corners = np.array([(0, h - 1), (w - 1, h - 1), (w - 1, 0), (0, 0)], dtype=float)
                how, notes = "frame", []
                if px_per_m_given is None:
                    px_per_m = view_resolution(corners, desk)
                view = desk_view(corners, desk, px_per_m, image_shape=img.shape)
                top = view.rectify(img)
                lab = lab_float(top)
        if r is not None and how == "frame":
            region = tuple(view.rectify(q.astype(np.uint8) * 255, cv2.INTER_NEAREST, mask=True) > 127
                           for q in (r.hull, r.surface))
            notes.append(f"the desk was taken to be the region covering {r.share:.0%} of the photo (a wall, "
                         "floor or chair beside it is not searched for objects); give --desk-corners if it is not")
            how = "region"
    objects = [d.box for d in boxes if d.label not in NOT_ON_DESK]
    if found and how == "frame" and search_region and objects:
        # the desk fills the frame: its colours are not learnt from a detected object's large region (a
        # white sheet at the centre of a dark desk would pass for the desk's dominant colour)
        inside = object_regions(img, objects)
        if inside is not None:
            region = (None, view.rectify((~inside).astype(np.uint8) * 255, cv2.INTER_NEAREST, mask=True) > 127)
    return how, notes, view, top, lab, region


def perceive(image: Any, desk: Desk, corners=None, *, detections: Any = None, scene_id: str | None = None,
             px_per_m: float | None = None, size_threshold: float = SIZE_THRESHOLD, min_score: float = 0.5,
             categories: dict | None = None, image_id: Any = None, segment_params: SegmentParams = SegmentParams(),
             source: str | None = None, detector: str = "auto", fuse_params: FuseParams = FuseParams()) -> Scene:
    """One scene from an overhead photo of ``desk``.

    ``image``: a path or a BGR array.  ``corners``: the desk's corners in the
    photo (pixels, near-left, near-right, far-right, far-left; an array or
    ``"x,y;x,y;x,y;x,y"``), or ``None`` to find them.  ``detections``: ``None``
    for the built-in segmenter, or COCO instance masks (a path to a results
    JSON, or its parsed content; see :func:`load_detections`) with
    ``min_score``, ``categories`` and ``image_id`` choosing among them.
    Objects are ``o1, o2, ...`` (largest first for the segmenter, the file's
    order for detections) with colour, shape, size, centre, ``w x d`` box and
    outline polygon; ``extra`` holds per-attribute ``confidence`` and the
    ``low_confidence`` list.  Without ``corners`` the desk is found, or bounded
    by the photo's edges where it runs past them, or taken to fill the frame
    (:func:`locate_desk`), or, where the frame holds a wall, a floor or a chair beside it, chosen among
    them as a region (:func:`~deskorg.perceive.region.desk_region`; ``perception.desk`` is ``"region"``
    and only that region is searched); a warning says which.  ``px_per_m``: the top-down
    view's resolution, by default the photo's own (:func:`view_resolution`).
    ``detector`` (without ``detections``): ``"nanodet"`` runs the NanoDet detector on the photo and
    combines its boxes with the built-in segmenter's segments (:func:`~deskorg.perceive.fuse.fuse`, tuned
    by ``fuse_params``): a detection's class names its object; ``"builtin"`` the segmenter alone;
    ``"auto"`` (default) NanoDet where its weights are installed, else the segmenter with a note in
    ``perception.detector_note``.  Objects no detection named are ``object 1``, ...; the scene's
    ``perception.names`` says which came named; COCO detections with categories name theirs.  Every
    input is checked before any work; a bad one raises a :class:`PerceptionError`
    naming it.
    """
    if not (isinstance(size_threshold, (int, float)) and size_threshold > 0):
        raise PerceptionError(f"size threshold {size_threshold!r} is not a positive area in m^2")
    img, name = load_image(image, source)
    found = corners is None
    if isinstance(corners, str):
        corners = parse_corners(corners)
    if corners is not None:
        corners = check_corners(corners, img.shape)
    if detector not in DETECTORS:
        raise PerceptionError(f"detector {detector!r}: expected one of {', '.join(DETECTORS)}")
    dets: list[Detection] | None = None
    if detections is not None:
        dets = load_detections(detections, img.shape[:2], min_score=min_score, categories=categories,
                               image_id=image_id, image_name=os.path.basename(name))
    used, detector_note = _choose_detector(detector) if dets is None else ("coco", None)
    found_boxes = _nanodet().detect(img, min_score=fuse_params.min_score) if used == "nanodet" else []
    how, notes, view, top, lab, region = _desk_and_view(
        img, desk, corners, name, px_per_m, search_region=dets is None, boxes=found_boxes)
    px_per_m = view.px_per_m
    skipped: list[dict] = []
    items: list[tuple[np.ndarray, str | None, dict]] = []
    if used == "builtin":
        for m, score in segment_scored(top, px_per_m, segment_params, region):
            items.append((m, None, {"score": round(score, 4)}))
    elif used == "nanodet":
        seg = segmentation(top, px_per_m, segment_params, region)
        boxes = [ViewBox(box_in_view(d.box, view.to_top), d.score, d.label, d.class_id)
                 for d in found_boxes]
        for o in fuse(seg.objects, boxes, seg.foreground, px_per_m, fuse_params, edge_map(top, px_per_m),
                      region[0] if region is not None else None, seg.thin):
            items.append((o.mask, o.name, {**o.extra, "found_by": o.how}))
    else:
        min_px = segment_params.min_area * px_per_m ** 2
        for det in dets:
            warped = view.rectify(det.mask.astype(np.uint8) * 255, cv2.INTER_LINEAR, mask=True) > 127
            if warped.sum() < min_px:
                skipped.append({"detection": det.index, "reason": "not on the desk"})
                continue
            extra = {"detection": det.index}
            if det.score is not None:
                extra["score"] = round(det.score, 4)
            if det.category_id is not None:
                extra["category_id"] = det.category_id
            items.append((warped, det.category, extra))
    objects = [_object(i, m, view, top, lab, nm, size_threshold, ex) for i, (m, nm, ex) in enumerate(items, 1)]
    objects = _doubts(objects, top, lab, desk, name, notes)
    named = sum(nm is not None for _, nm, _ in items)
    info: dict[str, Any] = {
        "corners": [[round(float(x), 2), round(float(y), 2)] for x, y in view.corners],
        "corners_found": found, "desk": how, "px_per_m": px_per_m,
        "names": {"builtin": "none: the built-in segmenter names no object; the NanoDet detector or --detections "
                             "with categories does",
                  "nanodet": f"{named} of {len(items)} from NanoDet's COCO classes; the others no detection named",
                  "coco": "from the detections' categories where they have one"}[used],
        "detector": used, "size_threshold": size_threshold,
    }
    if detector_note:
        info["detector_note"] = detector_note
    if skipped:
        info["skipped"] = skipped
    sid = scene_id or (Path(name).stem if not isinstance(image, np.ndarray) else "photo")
    if not objects:
        raise PerceptionError(f"{name}: found no objects on the desk"
                              + (" (every detection was filtered out or off the desk)" if dets is not None else ""))
    return Scene(scene=sid, objects=tuple(objects), desk=desk, extra={"source": name, "perception": info})


#: outline colour (B, G, R) per colour attribute in the overlay
_DRAW = {"red": (40, 40, 220), "blue": (220, 120, 30), "black": (20, 20, 20), "green": (40, 170, 40),
         "yellow": (0, 215, 255), "other": (200, 60, 200)}


#: leader line from an object to its label where the label had to move (orange: not an attribute colour)
_LEADER = (0, 140, 255)


def overlay(image: Any, scene: Scene) -> np.ndarray:
    """The photo with the desk outline, each object's outline and its id and attributes drawn on.

    Labels do not hide each other (:func:`~deskorg.perceive.labels.place_labels`): one that does not
    fit on its object moves beside it, with a leader line.  Low-confidence attributes are marked with
    ``?``; the scene must come from
    :func:`perceive` (its ``perception.corners`` place the desk in the photo).
    """
    img, _ = load_image(image)
    img = img.copy()
    try:
        corners = np.asarray(scene.extra["perception"]["corners"], float)
    except (KeyError, TypeError):
        raise PerceptionError(f"scene {scene.scene}: no perception.corners; expected a scene from perceive()") from None
    view = desk_view(corners, scene.desk, PX_PER_M)
    thick = max(1, round(img.shape[1] / 500))
    cv2.polylines(img, [np.round(corners).astype(np.int32)], True, (0, 255, 255), thick, cv2.LINE_AA)
    font = cv2.FONT_HERSHEY_SIMPLEX
    scale = img.shape[1] / 1600
    drawn, anchors, sizes, areas, extents = [], [], [], [], []
    for o in scene.objects:
        if o.polygon is None:
            continue
        pts = view.desk_to_image(o.polygon)
        cv2.polylines(img, [np.round(pts).astype(np.int32)], True, _DRAW.get(o.color, (255, 255, 255)),
                      thick + 1, cv2.LINE_AA)
        low = set(o.extra.get("low_confidence") or ())
        named = o.name and not o.name.startswith("object ")  # a detector's name is shown beside the id
        words = [f"{o.id} {o.name}" if named else o.id] + [f"{getattr(o, a)}{'?' if a in low else ''}"
                                                           for a in ("color", "shape", "size")]
        lines = (words[0], " ".join(words[1:]))
        dims = [cv2.getTextSize(t, font, scale, 1) for t in lines]
        line_h = max(th + base for (_, th), base in dims) + 4
        drawn.append((lines, dims, line_h, view.desk_to_image([(o.x, o.y)])[0]))
        anchors.append(tuple(drawn[-1][3]))
        sizes.append((max(tw for (tw, _), _ in dims) + 6, 2 * line_h + 2))
        areas.append(o.w * o.d)
        (bx0, by0), (bx1, by1) = pts.min(axis=0), pts.max(axis=0)
        extents.append((float(bx0), float(by0), float(bx1), float(by1)))
    # Small objects first: their labels have the least room, and a large object's label can move further.
    order = sorted(range(len(drawn)), key=lambda i: areas[i])
    boxes = place_labels([anchors[i] for i in order], [sizes[i] for i in order], img.shape[1], img.shape[0],
                         [extents[i] for i in order])
    for i, (x0, y0, x1, y1) in zip(order, boxes):  # leader lines first: no later line crosses a label
        ax, ay = drawn[i][3]
        if not (x0 <= ax <= x1 and y0 <= ay <= y1):  # moved off its object: a leader line says whose it is
            cv2.line(img, (int(ax), int(ay)), (int(min(max(ax, x0), x1)), int(min(max(ay, y0), y1))),
                     _LEADER, max(1, thick), cv2.LINE_AA)
    for i, (x0, y0, x1, y1) in zip(order, boxes):
        lines, dims, line_h, _ = drawn[i]
        cx = (x0 + x1) / 2
        # a white label box reads on any desk and any object
        cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), (255, 255, 255), cv2.FILLED)
        cv2.rectangle(img, (int(x0), int(y0)), (int(x1), int(y1)), (90, 90, 90), 1)
        for k, (text, ((tw, th), base)) in enumerate(zip(lines, dims)):
            org = (int(cx - tw / 2), int(y0 + 2 + k * line_h + th + 2))
            cv2.putText(img, text, org, font, scale, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def overlay_png(image: Any, scene: Scene) -> bytes:
    """:func:`overlay` encoded as PNG bytes (write them with :func:`deskorg.core.files.atomic_write_bytes`)."""
    ok, buf = cv2.imencode(".png", overlay(image, scene))
    if not ok:  # pragma: no cover - OpenCV always encodes 8-bit BGR
        raise PerceptionError("could not encode the overlay as PNG")
    return buf.tobytes()
