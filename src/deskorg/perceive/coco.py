"""Instance masks from any detector, read from the COCO results format.

Mask R-CNN / Detectron2 (``coco_instances_results.json``), YOLO-seg exports
and MMDetection write a JSON list of detections::

    [{"image_id": 1, "category_id": 44, "score": 0.97,
      "segmentation": {"size": [750, 1000], "counts": "Yk`02..."}}, ...]

``segmentation`` is either polygons (a list of flat ``[x1, y1, x2, y2, ...]``
lists in pixels) or run-length encoded (RLE): ``counts`` a list of run lengths
(uncompressed) or COCO's compressed string, column-major, starting with a run
of zeros.  A COCO *dataset* file (a dict with ``annotations``, ``images`` and
``categories``) is read too, and its category names name the objects.  The
RLE codec is implemented here with numpy: no pycocotools needed.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ..core.reading import load_json, plain_int, read_text
from ..errors import (
    DetectionError,  # noqa: F401  (re-exported: defined in deskorg.errors)
    InputError,
)

#: the most detections one photo may have (each is decoded into a photo-sized mask)
MAX_DETECTIONS = 1_000


@dataclass(frozen=True)
class Detection:
    """One instance: ``index`` in the file, boolean ``mask`` (image-sized), score and category."""

    index: int
    mask: np.ndarray
    score: float | None = None
    category_id: int | None = None
    category: str | None = None


def rle_decode_counts(s: str) -> list[int]:
    """COCO's compressed RLE string -> run lengths (the inverse of :func:`rle_encode_counts`).

    Each run is a signed number in 5-bit groups (6th bit = more to come,
    offset by 48 into printable ASCII); from the third run on it is stored as
    the difference to the run two before.
    """
    counts: list[int] = []
    p = 0
    while p < len(s):
        x, k, more = 0, 0, True
        while more:
            if p >= len(s):
                raise InputError(f"compressed RLE ends inside a number at character {p}")
            c = ord(s[p]) - 48
            if not 0 <= c < 64:
                raise InputError(f"compressed RLE has character {s[p]!r} at {p}, outside '0'..'o'")
            x |= (c & 0x1F) << (5 * k)
            more = bool(c & 0x20)
            p += 1
            k += 1
            if not more and (c & 0x10):
                x |= -1 << (5 * k)
        if len(counts) > 2:
            x += counts[-2]
        counts.append(x)
    return counts


def rle_encode_counts(counts: list[int]) -> str:
    """Run lengths -> COCO's compressed RLE string."""
    out = []
    for i, cnt in enumerate(counts):
        x = int(cnt) - (int(counts[i - 2]) if i > 2 else 0)
        more = True
        while more:
            c = x & 0x1F
            x >>= 5
            more = (x != -1) if (c & 0x10) else (x != 0)
            if more:
                c |= 0x20
            out.append(chr(c + 48))
    return "".join(out)


def mask_to_counts(mask: np.ndarray) -> list[int]:
    """A boolean mask -> uncompressed COCO run lengths (column-major, zeros first)."""
    flat = np.asarray(mask, dtype=bool).ravel(order="F")
    change = np.flatnonzero(np.diff(flat.astype(np.int8))) + 1
    edges = np.concatenate([[0], change, [flat.size]])
    runs = np.diff(edges).tolist()
    if flat.size and flat[0]:
        runs = [0] + runs
    return [int(r) for r in runs]


def encode_rle(mask: np.ndarray, compressed: bool = True) -> dict:
    """A boolean mask as a COCO RLE ``{"size": [h, w], "counts": ...}`` (for tools that write masks)."""
    h, w = mask.shape
    counts = mask_to_counts(mask)
    return {"size": [int(h), int(w)], "counts": rle_encode_counts(counts) if compressed else counts}


def decode_rle(rle: dict) -> np.ndarray:
    """A COCO RLE dict -> boolean mask of shape ``size`` ([h, w]); raises ``ValueError`` if inconsistent."""
    h, w = (int(v) for v in rle["size"])
    counts = rle["counts"]
    if isinstance(counts, (bytes, bytearray)):
        counts = counts.decode("ascii")
    runs = rle_decode_counts(counts) if isinstance(counts, str) else [int(c) for c in counts]
    if any(r < 0 for r in runs):
        raise InputError("RLE has a negative run length")
    total = sum(runs)
    if total != h * w:
        raise InputError(f"RLE run lengths sum to {total}, expected height x width = {h} x {w} = {h * w}")
    values = np.zeros(len(runs), dtype=bool)
    values[1::2] = True
    flat = np.repeat(values, runs)
    return flat.reshape((h, w), order="F")


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _polygon_mask(polys: list, hw: tuple[int, int]) -> np.ndarray:
    h, w = hw
    m = np.zeros((h, w), np.uint8)
    pts = [np.round(np.asarray(p, float).reshape(-1, 2) * 16).astype(np.int32) for p in polys]
    cv2.fillPoly(m, pts, 1, cv2.LINE_8, shift=4)
    return m.astype(bool)


def _detection_error(problems) -> DetectionError:
    return DetectionError([str(p) for p in problems])


def _is_id(v) -> bool:
    """COCO ids are integers (some exporters write strings); a list, dict or bool is not one."""
    return isinstance(v, (int, str)) and not isinstance(v, bool)


def _read(source: Any) -> tuple[Any, str]:
    if isinstance(source, (str, os.PathLike)):
        text, name = read_text(source, "a COCO detections .json file", _detection_error)
        return load_json(text, name, _detection_error), name
    return source, "<detections>"


def read_categories(path: str | os.PathLike) -> dict[int | str, str]:
    """Category names from a COCO file with ``categories`` or a JSON object ``{"id": "name"}``.

    Raises :class:`DetectionError` naming the file and the entry for anything else (an id that is a list,
    a dict or a bool, a name that is not a string, a key that is not an integer).
    """
    name = str(path)
    text, name = read_text(path, "a COCO file with 'categories' or a JSON object of id -> name", _detection_error)
    data = load_json(text, name, _detection_error)
    out: dict[int | str, str] = {}
    if isinstance(data, dict) and isinstance(data.get("categories"), list):
        for i, c in enumerate(data["categories"]):
            if not isinstance(c, dict) or "id" not in c or "name" not in c:
                continue  # COCO allows other entries (supercategories); only id + name pairs name objects
            if not _is_id(c["id"]) or not isinstance(c["name"], str):
                raise DetectionError([f"{name}: categories[{i}] has id {json.dumps(c['id'])[:40]} and name "
                                      f"{json.dumps(c['name'])[:40]}, expected an integer id and a string name"])
            out[c["id"]] = c["name"]
        return out
    if isinstance(data, dict) and data:
        for k, v in data.items():
            if not isinstance(v, str) or plain_int(k.strip()) is None:
                raise DetectionError([f"{name}: entry {k!r}: {json.dumps(v)[:40]}, expected an integer id mapped "
                                      "to a name string, e.g. {\"44\": \"bottle\"}"])
            out[plain_int(k.strip())] = v
        return out
    raise DetectionError([f"{name}: expected a COCO file with 'categories' or a JSON object of id -> name"])


def load_detections(source: Any, image_hw: tuple[int, int], *, min_score: float = 0.5, categories: dict | None = None,
                    image_id: Any = None, image_name: str | None = None) -> list[Detection]:
    """The instance masks for one photo of size ``image_hw`` (height, width) from COCO results.

    ``source`` is a path or the parsed JSON (a results list, or a dataset dict
    with ``annotations``).  Every detection is checked first -- a segmentation
    that is neither polygons nor RLE, an RLE of another size than the photo, a
    polygon point outside it -- and all problems raise one
    :class:`DetectionError`.  Detections below ``min_score`` are dropped.
    When the file covers several images, ``image_id`` picks one, else the
    dataset's ``images`` entry whose ``file_name`` matches ``image_name``.
    ``categories`` maps category ids to names (overriding the file's).
    """
    data, name = _read(source)
    h, w = int(image_hw[0]), int(image_hw[1])
    cats: dict[int, str] = {}
    images: list = []
    if isinstance(data, dict):
        if not isinstance(data.get("annotations"), list):
            raise DetectionError([f"{name}: a JSON object without an 'annotations' list; expected COCO results "
                                  "(a list of detections) or a COCO dataset"])
        for c in data.get("categories") or []:
            if isinstance(c, dict) and "id" in c and isinstance(c.get("name"), str):
                if not _is_id(c["id"]):
                    raise DetectionError([f"{name}: category {c['name']!r} has id {json.dumps(c['id'])[:40]}, "
                                          "expected an integer id"])
                cats[c["id"]] = c["name"]
        images = [i for i in data.get("images") or [] if isinstance(i, dict)]
        anns = data["annotations"]
    elif isinstance(data, list):
        anns = data
    else:
        raise DetectionError([f"{name}: JSON {type(data).__name__}, expected a list of detections (COCO results)"])
    if categories:
        for k, v in categories.items():
            if not _is_id(k) or not isinstance(v, str):
                raise DetectionError([f"categories: {k!r} -> {v!r} is not an integer id mapped to a name"])
            cats[plain_int(k.strip()) if isinstance(k, str) and plain_int(k.strip()) is not None else k] = v

    problems: list[str] = []
    ids = []
    for i, a in enumerate(anns):
        if not isinstance(a, dict):
            problems.append(f"{name}: detection {i} is {json.dumps(a)[:40]}, expected a JSON object")
            continue
        if a.get("image_id") is not None and not _is_id(a["image_id"]):
            problems.append(f"{name}: detection {i}: image_id {json.dumps(a['image_id'])[:40]} is not an integer "
                            "or string id")
            continue
        ids.append(a.get("image_id"))
    chosen = image_id
    distinct = list(dict.fromkeys(ids))
    if chosen is None and len(distinct) > 1:
        match = [im.get("id") for im in images if image_name and
                 os.path.basename(str(im.get("file_name", ""))) == image_name]
        if len(match) == 1:
            chosen = match[0]
        else:
            shown = ", ".join(json.dumps(d) for d in distinct[:8]) + (" ..." if len(distinct) > 8 else "")
            raise DetectionError(problems + [f"{name}: detections for {len(distinct)} images (image_id {shown}); "
                                             "choose one with --image-id"])
    if chosen is not None and str(chosen) not in {str(d) for d in distinct}:
        raise DetectionError(problems + [f"{name}: no detection has image_id {chosen!r}; the file has "
                                         + ", ".join(json.dumps(d) for d in distinct[:8])])

    mine = [i for i, a in enumerate(anns) if isinstance(a, dict)
            and not (a.get("image_id") is not None and not _is_id(a["image_id"]))
            and not (chosen is not None and str(a.get("image_id")) != str(chosen))]
    if len(mine) > MAX_DETECTIONS:  # each becomes a photo-sized mask: bounded before any is decoded
        raise DetectionError(problems + [f"{name}: {len(mine):,} detections for one photo, expected at most "
                                         f"{MAX_DETECTIONS:,} (a desk holds far fewer objects)"])
    out: list[Detection] = []
    for i in mine:
        a = anns[i]
        # every field of every detection is checked, so that one run lists all that is wrong
        where = f"{name}: detection {i}"
        n_before = len(problems)
        score = a.get("score")
        if score is not None and not _is_num(score):
            problems.append(f"{where}: score {json.dumps(score)} is not a number, expected a confidence such as 0.9")
        cid = a.get("category_id")
        if cid is not None and (isinstance(cid, bool) or not isinstance(cid, (int, str))):
            problems.append(f"{where}: category_id {json.dumps(cid)} is not an integer or string id")
        mask, seg_problems = _mask(a.get("segmentation"), (h, w))
        problems += [f"{where}: segmentation {p}" for p in seg_problems]
        if len(problems) > n_before:
            continue
        if score is not None and score < min_score:
            continue
        out.append(Detection(index=i, mask=mask, score=None if score is None else float(score),
                             category_id=cid, category=cats.get(cid) if cid is not None else None))
    if problems:
        raise DetectionError(problems)
    return out


def _mask(seg: Any, hw: tuple[int, int]) -> tuple[np.ndarray | None, list[str]]:
    """The mask of a segmentation, or ``None`` and every problem found in it (each polygon is checked)."""
    h, w = hw
    if seg is None:
        return None, ["is missing; expected polygons or an RLE dict"]
    problems: list[str] = []
    if isinstance(seg, dict):
        size, counts = seg.get("size"), seg.get("counts")
        if not (isinstance(size, list) and len(size) == 2 and all(isinstance(v, int) and v > 0 for v in size)):
            problems.append(f"RLE size {json.dumps(size)} is not [height, width]")
        elif list(size) != [h, w]:
            problems.append(f"RLE size [{size[0]}, {size[1]}] (height, width) does not match the photo's "
                            f"[{h}, {w}]: the mask lies outside the image")
        if not (isinstance(counts, str) or (isinstance(counts, list) and all(
                isinstance(c, int) and not isinstance(c, bool) for c in counts))):
            problems.append("RLE counts is neither a compressed string nor a list of run lengths")
        if problems:
            return None, problems
        try:
            mask = decode_rle(seg)
        except ValueError as e:
            return None, [str(e)]
    elif isinstance(seg, list) and seg:
        polys = seg if all(isinstance(p, list) for p in seg) else [seg]
        for p in polys:
            if len(p) < 6 or len(p) % 2 or not all(_is_num(v) for v in p):
                problems.append(f"polygon {json.dumps(p)[:50]} is not a flat list of at least 3 x, y pairs")
                continue
            xy = np.asarray(p, float).reshape(-1, 2)
            bad = (xy[:, 0] < -1) | (xy[:, 0] > w) | (xy[:, 1] < -1) | (xy[:, 1] > h)
            if bad.any():
                x, y = xy[np.argmax(bad)]
                problems.append(f"polygon point ({x:g}, {y:g}) is outside the {w}x{h} photo"
                                + (f" (and {int(bad.sum()) - 1} more points)" if bad.sum() > 1 else ""))
        if problems:
            return None, problems
        mask = _polygon_mask(polys, hw)
    else:
        return None, [f"{json.dumps(seg)[:40]} is neither polygons nor an RLE dict"]
    if not mask.any():
        return None, ["is an empty mask"]
    return mask, []
