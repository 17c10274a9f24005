"""Per-pixel statistics over a stack of frames (axis 0): the median and other quantiles
that show a sphere's silhouette and the highlight trails free of single frames' glints."""

from __future__ import annotations

import numpy as np


def stack_median(stack: np.ndarray, *, rows: int = 64) -> np.ndarray:
    """Per-pixel median over axis 0 of an (N, H, W) stack, in row bands (float32)."""
    n, h, w = stack.shape
    out = np.empty((h, w), np.float32)
    k = n // 2
    for v0 in range(0, h, rows):
        band = np.ascontiguousarray(stack[:, v0:v0 + rows].reshape(n, -1).T, dtype=np.float32)
        part = np.partition(band, (k - 1, k) if n % 2 == 0 else k, axis=1)
        med = part[:, k] if n % 2 else 0.5 * (part[:, k - 1] + part[:, k])
        out[v0:v0 + rows] = med.reshape(-1, w)
    return out


def stack_quantile(stack: np.ndarray, q: float) -> np.ndarray:
    """Per-pixel ``q``-quantile over axis 0 of an (N, H, W) stack, interpolated linearly
    between ranks as ``np.percentile`` does (float32)."""
    n = stack.shape[0]
    x = q * (n - 1)
    lo, hi = int(np.floor(x)), int(np.ceil(x))
    part = np.partition(np.asarray(stack, np.float32), (lo, hi), axis=0)
    return (part[lo] + (x - lo) * (part[hi] - part[lo])).astype(np.float32)
