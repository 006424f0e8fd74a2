"""The built-in segmenter: objects on a plain desk, in the rectified top-down view.

The desk is modelled as a smooth field of its colour in CIELAB: a quadratic
surface in x, y fitted robustly to each of L*, a*, b* (pixels far from the
fit are left out and the fit repeated), so gradients, vignetting and a broad
glare belong to the desk.  A pixel is an object's when

* its chroma differs from the desk's: the a*b* distance is over ``chroma_delta`` (default 14), or
* it is much darker than the desk: L* below ``dark_ratio`` (default 0.55) of the desk's L* there
  (soft shadows darken by less, black objects by more), or
* it is brighter than the desk by over ``bright_delta`` (default 9) L* units (white objects;
  shadows never brighten).

The object mask is cleaned by an opening (4 mm) and a closing (``close``, 20 mm: a
highlight on a glossy dark object passes through the desk's lightness in a
ring that would otherwise cut a notch), holes (highlights,
printed labels) are filled, and connected components smaller than
``min_area`` m^2 (default 5 cm^2) are dropped.  Each outline is then moved to
half contrast between the desk and the object (:func:`refine`), so that
blurred edges do not inflate the area.  Objects that touch merge into
one component: for cluttered desks use an instance detector (COCO input).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class SegmentParams:
    """Thresholds of the built-in segmenter (see the module docstring)."""

    chroma_delta: float = 14.0
    dark_ratio: float = 0.55
    bright_delta: float = 9.0
    min_area: float = 0.0005
    close: float = 0.02  # metres: closes the desk-coloured ring round a highlight on a dark object
    border: float = 0.006  # metres along the desk's edge ignored (corner error leaves the floor there)


def lab_float(bgr: np.ndarray) -> np.ndarray:
    """BGR uint8 -> CIELAB float32 (L* 0-100, a*, b* about -128..127)."""
    return cv2.cvtColor(bgr.astype(np.float32) / 255.0, cv2.COLOR_BGR2LAB)


def _design(h: int, w: int, ys: np.ndarray, xs: np.ndarray) -> np.ndarray:
    u, v = xs / max(w - 1, 1) - 0.5, ys / max(h - 1, 1) - 0.5
    return np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=1)


def desk_model(lab: np.ndarray, iterations: int = 3, step: int = 4) -> np.ndarray:
    """The desk's colour field (same shape as ``lab``): a robust quadratic fit per channel."""
    h, w = lab.shape[:2]
    ys, xs = np.mgrid[0:h:step, 0:w:step]
    ys, xs = ys.ravel().astype(np.float64), xs.ravel().astype(np.float64)
    samples = lab[ys.astype(int), xs.astype(int)].astype(np.float64)
    a = _design(h, w, ys, xs)
    keep = np.ones(len(ys), bool)
    coef = None
    for _ in range(iterations):
        coef, *_ = np.linalg.lstsq(a[keep], samples[keep], rcond=None)
        res = samples - a @ coef
        # Robust scale per channel from the median absolute deviation of the kept pixels.
        mad = np.median(np.abs(res[keep]), axis=0) * 1.4826 + 1e-6
        keep = np.all(np.abs(res) < 3.0 * mad + np.array([2.0, 1.0, 1.0]), axis=1)
        if keep.sum() < 50:
            break
    u = (np.arange(w, dtype=np.float32) / max(w - 1, 1) - 0.5)[None, :, None]
    v = (np.arange(h, dtype=np.float32) / max(h - 1, 1) - 0.5)[:, None, None]
    c = coef.astype(np.float32)
    return c[0] + c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v + c[5] * v * v


def foreground(top_bgr: np.ndarray, px_per_m: float, params: SegmentParams = SegmentParams()) -> np.ndarray:
    """The object mask (uint8 0/255) of a rectified top-down desk image."""
    lab = lab_float(cv2.GaussianBlur(top_bgr, (3, 3), 0))
    return _foreground(lab, desk_model(lab), px_per_m, params)


def _foreground(lab: np.ndarray, bg: np.ndarray, px_per_m: float, params: SegmentParams) -> np.ndarray:
    d_ab = np.hypot(lab[..., 1] - bg[..., 1], lab[..., 2] - bg[..., 2])
    fg = (d_ab > params.chroma_delta) | (lab[..., 0] < params.dark_ratio * bg[..., 0]) \
        | (lab[..., 0] > bg[..., 0] + params.bright_delta)
    mask = fg.astype(np.uint8) * 255
    b = int(round(params.border * px_per_m))
    if b > 0:
        mask[:b], mask[-b:], mask[:, :b], mask[:, -b:] = 0, 0, 0, 0
    k = max(3, int(round(0.004 * px_per_m)) | 1)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    k = max(3, int(round(params.close * px_per_m)) | 1)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    return mask


def _filled(mask: np.ndarray) -> np.ndarray:
    """The largest outer contour of a mask, filled."""
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = np.zeros(mask.shape, np.uint8)
    if cs:
        cv2.drawContours(out, [max(cs, key=cv2.contourArea)], -1, 1, thickness=cv2.FILLED)
    return out > 0


def refine(mask: np.ndarray, lab: np.ndarray, bg: np.ndarray, band_px: int = 3) -> np.ndarray:
    """Move a component's outline to where it is half-way between the desk's colour and the object's.

    The detection thresholds sit near the desk's colour, so a blurred edge is
    cut a pixel or two outside the object (areas come out ~10% too large).
    In a band of ``band_px`` around the outline, each pixel's colour is
    projected onto the line from the local desk colour to the object's median
    colour; the pixels past half-way belong to the object.  The core of the
    mask is kept as it is, so a highlight inside stays inside.
    """
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band_px + 1, 2 * band_px + 1))
    m8 = mask.astype(np.uint8)
    core = cv2.erode(m8, k) > 0
    if core.sum() < 10:
        return mask
    ys, xs = np.nonzero(cv2.dilate(m8, k))
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    win = (slice(y0, y1), slice(x0, x1))
    obj = np.median(lab[win][core[win]], axis=0)
    diff = lab[win] - bg[win]
    v = obj[None, None, :] - bg[win]
    s = np.sum(diff * v, axis=2) / np.maximum(np.sum(v * v, axis=2), 1e-6)
    band = (cv2.dilate(m8, k)[win] > 0) & ~core[win]
    new = np.zeros_like(mask)
    new[win] = core[win] | (band & (s >= 0.5))
    return _filled(new)


def components(mask: np.ndarray, px_per_m: float, params: SegmentParams = SegmentParams(),
               lab: np.ndarray | None = None, bg: np.ndarray | None = None) -> list[np.ndarray]:
    """One filled boolean mask per object (outer contours, holes filled), largest first.

    With the image's ``lab`` and the desk model ``bg``, outlines are refined to half contrast.
    """
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    min_px = params.min_area * px_per_m ** 2
    out = []
    for c in sorted(contours, key=cv2.contourArea, reverse=True):
        if cv2.contourArea(c) < min_px:
            continue
        m = np.zeros(mask.shape, np.uint8)
        cv2.drawContours(m, [c], -1, 255, thickness=cv2.FILLED)
        m = m > 0
        if lab is not None and bg is not None:
            m = refine(m, lab, bg)
        out.append(m)
    return out


def segment(top_bgr: np.ndarray, px_per_m: float, params: SegmentParams = SegmentParams()) -> list[np.ndarray]:
    """The objects on a plain desk: one boolean mask per object in the top-down view."""
    lab = lab_float(cv2.GaussianBlur(top_bgr, (3, 3), 0))
    bg = desk_model(lab)
    return components(_foreground(lab, bg, px_per_m, params), px_per_m, params, lab, bg)
