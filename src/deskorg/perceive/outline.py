"""Measures of a mask's outline shared by the segmenter's stages."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["solidity"]


def solidity(m: np.ndarray) -> float:
    """Area over the area of the convex hull of a mask's largest outline (1.0 for an empty mask)."""
    cs, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not cs:
        return 1.0
    c = max(cs, key=cv2.contourArea)
    return float(cv2.contourArea(c) / max(cv2.contourArea(cv2.convexHull(c)), 1e-9))
