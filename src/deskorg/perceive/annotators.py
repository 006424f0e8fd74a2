"""Visual annotators: colour, shape and size of one object from its mask in the top-down view.

Each annotator returns an :class:`Annotation` (value, confidence in [0.5, 1]
or [0, 1], and the measurements it decided on).  A value whose confidence is
below ``LOW_CONFIDENCE`` (0.75) is flagged in the scene (``low_confidence``).
The thresholds are module constants, documented in docs/perception.md.

Colour (CIELAB, D65, L* 0-100): each pixel of the mask, shrunk by 2 mm so
that blurred edges do not mix in the desk, votes for a colour; specular
highlights (L* more than ``HIGHLIGHT_DELTA`` above the object's median and
nearly grey) do not vote.  A pixel is

* achromatic when its chroma C* = sqrt(a*^2 + b*^2) is below ``ACHROMATIC_CHROMA`` (15) or it is
  very dark (L* < ``VERY_DARK``, 12, where hue is noise): **black** when L* < ``BLACK_L`` (35),
  else **other** (grey, white);
* otherwise named by its hue angle h = atan2(b*, a*) in degrees, which shading leaves nearly
  unchanged: ``HUE_BINS`` -- red 10-48, other (orange) 48-78, yellow 78-115, green 115-200,
  other (cyan) 200-255, blue 255-310, other (purple, magenta, pink) 310-10.

The object's colour is the majority vote; confidence is the winning share of the votes.

Shape (top-down footprint, metric after rectification): with A the mask's area,
``disc_fill`` = A / area of the minimum enclosing circle, ``rect_fill`` =
A / area of the minimum-area rectangle and ``aspect`` = that rectangle's long
side / short side:

* disc_fill >= ``DISC_FILL`` (0.85) -> **cylinder** (a disc seen from above);
* else rect_fill >= ``RECT_FILL`` (0.88): aspect < ``SQUARE_ASPECT`` (1.3) -> **cube**, else **rectangle**;
* else **other** (triangles, ellipses, L-shapes, ...).

Confidence is 0.5 + 0.5 * min(1, smallest margin to a threshold that decided, in units of
``SHAPE_SCALES``): 1 when every feature is well clear of its threshold, 0.5 on a threshold.

Size: the footprint area against ``size_threshold`` (default ``SIZE_THRESHOLD`` = 0.006 m^2,
60 cm^2: a can or a cube is small, a mug, a stapler or a notebook large): **large** when
A >= threshold.  Confidence 0.5 + 0.5 * min(1, |ln(A / threshold)| / ln 1.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import InputError
from .confidence import LOW_CONFIDENCE
from .segment import lab_float

ACHROMATIC_CHROMA = 15.0
VERY_DARK = 12.0
BLACK_L = 35.0
HIGHLIGHT_DELTA = 20.0
#: (start, end, colour) in degrees of CIELAB hue; the last bin wraps through 0
HUE_BINS: tuple[tuple[float, float, str], ...] = (
    (10, 48, "red"), (48, 78, "other"), (78, 115, "yellow"), (115, 200, "green"),
    (200, 255, "other"), (255, 310, "blue"), (310, 370, "other"),
)

DISC_FILL = 0.85
RECT_FILL = 0.88
SQUARE_ASPECT = 1.3
#: how far past a threshold (in the feature's units) counts as fully confident
SHAPE_SCALES = {"disc_fill": 0.08, "rect_fill": 0.06, "aspect": 0.2}

SIZE_THRESHOLD = 0.006


@dataclass(frozen=True)
class Annotation:
    """One annotator's answer: ``value``, ``confidence`` and the ``features`` it used."""

    value: str
    confidence: float
    features: dict = field(default_factory=dict)

    @property
    def low(self) -> bool:
        return self.confidence < LOW_CONFIDENCE


def _hue_colour(h: np.ndarray) -> np.ndarray:
    out = np.full(h.shape, "other", dtype=object)
    hh = np.where(h < HUE_BINS[0][0], h + 360, h)
    for lo, hi, name in HUE_BINS:
        out[(hh >= lo) & (hh < hi)] = name
    return out


def pixel_colours(lab_pixels: np.ndarray) -> np.ndarray:
    """Colour name per CIELAB pixel (N, 3) by the rules in the module docstring."""
    L, a, b = lab_pixels[:, 0], lab_pixels[:, 1], lab_pixels[:, 2]
    c = np.hypot(a, b)
    h = np.degrees(np.arctan2(b, a)) % 360
    names = _hue_colour(h)
    achro = (c < ACHROMATIC_CHROMA) | (L < VERY_DARK)
    names[achro] = np.where(L[achro] < BLACK_L, "black", "other")
    return names


def _shrink(mask: np.ndarray, px_per_m: float, metres: float = 0.002) -> np.ndarray:
    k = int(round(metres * px_per_m))
    if k < 1:
        return mask
    er = cv2.erode(mask.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1)))
    # keep at least some pixels for thin objects
    return er > 0 if er.sum() >= 20 else mask


def colour(top_bgr: np.ndarray, mask: np.ndarray, px_per_m: float, lab: np.ndarray | None = None) -> Annotation:
    """The colour of the object under ``mask`` in the top-down image (rules in the module docstring)."""
    inner = _shrink(mask, px_per_m)
    lab = lab_float(top_bgr) if lab is None else lab
    px = lab[inner]
    if len(px) == 0:
        return Annotation("other", 0.0, {"pixels": 0})
    L, c = px[:, 0], np.hypot(px[:, 1], px[:, 2])
    spec = (L > np.median(L) + HIGHLIGHT_DELTA) & (c < 2 * ACHROMATIC_CHROMA)
    if spec.mean() < 0.3:  # a white object is all "highlight": keep it
        px = px[~spec]
    names = pixel_colours(px)
    values, counts = np.unique(names, return_counts=True)
    i = int(np.argmax(counts))
    share = float(counts[i] / counts.sum())
    med = np.median(px, axis=0)
    feats = {"L": round(float(med[0]), 1), "chroma": round(float(np.hypot(med[1], med[2])), 1),
             "hue": round(float(np.degrees(np.arctan2(med[2], med[1])) % 360), 1), "pixels": int(len(px))}
    return Annotation(str(values[i]), round(share, 3), feats)


def _contour(mask: np.ndarray) -> np.ndarray:
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not cs:
        raise InputError("empty mask")
    return max(cs, key=cv2.contourArea)


def shape_features(mask: np.ndarray) -> dict:
    """disc_fill, rect_fill and aspect of the mask's outer contour (pixel units cancel)."""
    cnt = _contour(mask)
    area = max(cv2.contourArea(cnt), 1e-9)
    (_, _), r = cv2.minEnclosingCircle(cnt)
    (_, _), (rw, rh), _ = cv2.minAreaRect(cnt)
    long_, short = max(rw, rh), max(min(rw, rh), 1e-9)
    return {"disc_fill": round(area / (math.pi * r * r), 3), "rect_fill": round(area / max(rw * rh, 1e-9), 3),
            "aspect": round(long_ / short, 3)}


def shape(mask: np.ndarray) -> Annotation:
    """The shape class of a top-down mask (rules in the module docstring)."""
    f = shape_features(mask)
    s = SHAPE_SCALES
    m_disc = (f["disc_fill"] - DISC_FILL) / s["disc_fill"]
    m_rect = (f["rect_fill"] - RECT_FILL) / s["rect_fill"]
    m_asp = (f["aspect"] - SQUARE_ASPECT) / s["aspect"]
    if m_disc >= 0:
        value, margin = "cylinder", m_disc
    elif m_rect >= 0:
        value = "cube" if m_asp < 0 else "rectangle"
        margin = min(-m_disc, m_rect, abs(m_asp))
    else:
        value, margin = "other", min(-m_disc, -m_rect)
    return Annotation(value, round(0.5 + 0.5 * min(1.0, margin), 3), f)


def size(area_m2: float, threshold: float = SIZE_THRESHOLD) -> Annotation:
    """``large`` when the footprint area (m^2) is at least ``threshold``, else ``small``."""
    if not (threshold > 0):
        raise InputError(f"size threshold {threshold!r} is not a positive area in m^2")
    margin = abs(math.log(max(area_m2, 1e-12) / threshold)) / math.log(1.5)
    value = "large" if area_m2 >= threshold else "small"
    return Annotation(value, round(0.5 + 0.5 * min(1.0, margin), 3), {"area": round(area_m2, 6)})
