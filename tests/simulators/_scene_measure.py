"""Measurements the scene tests share (kept apart from the renderer they check)."""

from __future__ import annotations

import numpy as np


def highlight_centroid(img: np.ndarray, guess_uv, *, half: int = 7) -> tuple[float, float]:
    """Intensity-weighted centroid of the pixels above a threshold over the dark sphere.

    The threshold is the window's median (the sphere body) plus 2 % of the peak above it.
    """
    lum = img.mean(axis=2).astype(np.float64)
    u0, v0 = int(round(guess_uv[0])) - half, int(round(guess_uv[1])) - half
    win = lum[v0:v0 + 2 * half + 1, u0:u0 + 2 * half + 1]
    bg = np.median(win)
    thr = bg + 0.02 * (win.max() - bg)
    wgt = np.where(win > thr, win - thr, 0.0)
    vv, uu = np.mgrid[0:win.shape[0], 0:win.shape[1]]
    s = wgt.sum()
    return u0 + float((wgt * uu).sum() / s), v0 + float((wgt * vv).sum() / s)
