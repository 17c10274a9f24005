"""Find matte white references in the stack's mean image (``--white auto``).

A white target is the brightest matte thing in view, flat (little texture in the mean over
the lights, where shading has averaged out) and rectangular. The mean image is thresholded
half-way between its median and its bright end, and every connected component is kept that
is large enough, fills its bounding box, is not elongated beyond 12:1, covers under 15 % of
the frame, and is uniform inside (coefficient of variation under 8 %).
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["find_white_references"]


def find_white_references(mean_image: np.ndarray, *, min_side_px: int | None = None,
                          max_count: int = 8, exclude: np.ndarray | None = None
                          ) -> list[tuple[int, int, int, int]]:
    """White-reference rectangles ``(u0, v0, w, h)`` in pixels, largest first.

    Parameters
    ----------
    mean_image : (H, W) or (H, W, 3) float array
        Mean (or median) of the frames, linear.
    min_side_px : int, optional
        Smallest accepted side; default 3 % of the frame's short side (at least 6 px).
    max_count : int
        Most rectangles returned.
    exclude : (H, W) bool array, optional
        True where no white may be (spheres, the object if known).

    Returns
    -------
    list of (u0, v0, w, h)
        Shrunk by 1 px on each side (edges are blurred); empty when none is found.
    """
    a = np.asarray(mean_image, np.float32)
    y = a.mean(axis=2) if a.ndim == 3 else a
    h, w = y.shape
    if min_side_px is None:
        min_side_px = max(6, int(round(0.03 * min(w, h))))
    med = float(np.median(y))
    top = float(np.percentile(y, 99.5))
    if not top > med:
        return []
    mask = (y > 0.5 * (med + top)).astype(np.uint8)
    if exclude is not None:
        mask[np.asarray(exclude, bool)] = 0
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _c = cv2.connectedComponentsWithStats(mask, connectivity=4)
    found: list[tuple[int, tuple[int, int, int, int]]] = []
    for k in range(1, n):
        u0, v0, bw, bh, area = (int(x) for x in stats[k])
        if min(bw, bh) < min_side_px or area > 0.15 * w * h:
            continue
        if area < 0.85 * bw * bh or max(bw, bh) > 12 * min(bw, bh):
            continue
        inner = y[v0 + 1:v0 + bh - 1, u0 + 1:u0 + bw - 1]
        if inner.size == 0 or float(inner.std()) > 0.08 * float(inner.mean()):
            continue
        found.append((area, (u0 + 1, v0 + 1, bw - 2, bh - 2)))
    found.sort(key=lambda t: -t[0])
    return [r for _a, r in found[:max_count]]
