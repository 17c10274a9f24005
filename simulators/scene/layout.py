"""Where things stand in the frame (INTERFACES.md §2).

The relief fills the centre; spheres stand at the corners, their centres inset 0.75
diameter from both edges, in the order top-left, bottom-right, top-right, bottom-left;
white patches sit at the four edge midpoints, or one strip runs along the bottom edge.
"""

from __future__ import annotations

import numpy as np

#: corner order of the spheres: (left?, top?) → TL, BR, TR, BL
SPHERE_CORNERS = ((0, 0), (1, 1), (1, 0), (0, 1))


def sphere_centres_px(size_px: tuple[int, int], diameter_px: float, count: int
                      ) -> list[tuple[float, float]]:
    """Centres (u, v) of ``count`` spheres; each centre is 0.75·diameter from two edges."""
    w, h = size_px
    inset = 0.75 * diameter_px
    out = []
    for right, bottom in SPHERE_CORNERS[:count]:
        u = (w - 1) - inset if right else inset
        v = (h - 1) - inset if bottom else inset
        out.append((float(u), float(v)))
    return out


def white_rects_px(size_px: tuple[int, int], kind: str) -> list[tuple[int, int, int, int]]:
    """White references as ``(u0, v0, w, h)`` pixel rectangles (``[]`` for ``"none"``)."""
    w, h = size_px
    f = min(w, h)
    side = max(6, int(round(0.06 * f)))
    gap = max(2, int(round(0.03 * f)))
    if kind == "patches":
        return [((w - side) // 2, gap, side, side),            # top
                (w - gap - side, (h - side) // 2, side, side),  # right
                ((w - side) // 2, h - gap - side, side, side),  # bottom
                (gap, (h - side) // 2, side, side)]            # left
    if kind == "strip":
        u0 = int(round(0.25 * w))
        return [(u0, h - gap - side, int(round(0.75 * w)) - u0, side)]
    return []


def rect_mask(size_px: tuple[int, int], rects: list[tuple[int, int, int, int]]) -> np.ndarray:
    """Boolean (H, W) mask of the union of rectangles."""
    w, h = size_px
    m = np.zeros((h, w), bool)
    for u0, v0, rw, rh in rects:
        m[v0:v0 + rh, u0:u0 + rw] = True
    return m
