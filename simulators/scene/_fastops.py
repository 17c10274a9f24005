"""Per-channel float32 arithmetic through OpenCV (SIMD, threaded): several times faster than
numpy's broadcasting over a trailing axis of 3. Results are the same IEEE float32 products."""

from __future__ import annotations

import cv2
import numpy as np


def times_map(rgb: np.ndarray, m: np.ndarray) -> np.ndarray:
    """(H, W, 3) · (H, W) → new (H, W, 3) float32."""
    m = np.ascontiguousarray(m, np.float32)
    return cv2.multiply(np.ascontiguousarray(rgb, np.float32), cv2.merge([m, m, m]))


def map_times_vec(m: np.ndarray, vec) -> np.ndarray:
    """(H, W) ⊗ (3,) → new (H, W, 3) float32."""
    m = np.ascontiguousarray(m, np.float32)
    return cv2.multiply(cv2.merge([m, m, m]), tuple(float(c) for c in vec) + (0.0,))


def scale_channels(rgb: np.ndarray, vec) -> np.ndarray:
    """(H, W, 3) · (3,) in place (``rgb`` must be contiguous float32); returns it."""
    cv2.multiply(rgb, tuple(float(c) for c in vec) + (0.0,), dst=rgb)
    return rgb
