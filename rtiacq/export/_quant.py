"""8-bit quantisation of coefficient planes, as the viewer formats store them.

Three rules exist (FORMATS.md §2.5, §3.2, §4.3); each is a pair of functions here so a writer
and its reader use the same arithmetic:

- web (Relight/OpenLIME): per plane ``v = (b/255 - bias)·scale`` on the 0–1 scale;
- ``.rti`` (universal RTI): per term ``v = b/255·scale + bias``;
- ``.ptm``: per coefficient ``a = (b - bias)·scale`` with an integer bias 0–255, 0–255 scale.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np


def row_bands(height: int, values_per_row: int, *, budget_mb: float = 64.0):
    """Row slices of at most ``budget_mb`` of float64 values (``values_per_row`` per row)."""
    step = max(1, int(budget_mb * 2**20 / (8.0 * max(1, values_per_row))))
    for v0 in range(0, height, step):
        yield slice(v0, min(height, v0 + step))


def printed(values) -> np.ndarray:
    """``values`` as ``%.9g`` text prints them (what a reader of a text header parses back)."""
    return np.array([float(f"{v:.9g}") for v in np.asarray(values, np.float64).reshape(-1)])


def banded_min_max(values: Callable[[slice], np.ndarray], bands: Iterable[slice],
                   n: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact per-column (lo, hi) of ``values(r).reshape(-1, n)`` over the row slices ``bands``.

    ``values`` maps a row slice to float values (..., n); returns float64 (n,), ``hi > lo``.
    """
    lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
    for r in bands:
        v = values(r).reshape(-1, n)
        lo, hi = np.minimum(lo, v.min(axis=0)), np.maximum(hi, v.max(axis=0))
    return lo, np.maximum(hi, lo + 1e-6)


def value_range(values: np.ndarray, *, quantile: float = 1.0, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Per-plane (lo, hi) of ``values`` along all axes except ``axis``.

    Parameters
    ----------
    values : ndarray (..., P)
        Coefficients; the planes are along ``axis``.
    quantile : float
        Fraction of values kept inside the range, 1.0 = exact min/max; Relight uses 0.995
        (the 0.25 % and 99.75 % quantiles).

    Returns
    -------
    lo, hi : ndarray (P,) float64, ``hi > lo`` always.
    """
    v = np.moveaxis(np.asarray(values, dtype=np.float64), axis, -1).reshape(-1, values.shape[axis])
    if quantile >= 1.0:
        lo, hi = v.min(axis=0), v.max(axis=0)
    else:
        q = (1.0 - quantile) / 2.0
        lo, hi = np.quantile(v, [q, 1.0 - q], axis=0)
    hi = np.maximum(hi, lo + 1e-6)
    return lo, hi


def quantise_web(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Web-format planes: bytes and the ``scale``/``bias`` that decode them (§4.3).

    Parameters
    ----------
    values : ndarray (H, W, P) float, 0–1 scale.
    lo, hi : ndarray (P,) range kept (values outside are clipped).

    Returns
    -------
    bytes_ : uint8 (H, W, P); scale : float64 (P,) ``= hi - lo``; bias : float64 (P,) ``= -lo/(hi-lo)``.
    """
    scale = hi - lo
    bias = -lo / scale
    b = np.rint((np.asarray(values, dtype=np.float64) - lo) / scale * 255.0)
    return np.clip(b, 0, 255).astype(np.uint8), scale, bias


def dequantise_web(bytes_: np.ndarray, scale: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """OpenLIME's ``(b/255 - bias)·scale`` per plane; float32 (H, W, P) on the 0–1 scale."""
    s = np.asarray(scale, dtype=np.float64)
    o = np.asarray(bias, dtype=np.float64)
    return ((bytes_.astype(np.float64) / 255.0 - o) * s).astype(np.float32)


def quantise_rti(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``.rti`` terms: bytes, ``scale = hi - lo`` and ``bias = lo`` (§3.2); values (..., T)."""
    scale = hi - lo
    b = np.rint((np.asarray(values, dtype=np.float64) - lo) / scale * 255.0)
    return np.clip(b, 0, 255).astype(np.uint8), scale, lo.copy()


def dequantise_rti(bytes_: np.ndarray, scale: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """RTIViewer's ``b/255·scale + bias``; float32 with the shape of ``bytes_``."""
    return (bytes_.astype(np.float64) / 255.0 * np.asarray(scale, np.float64)
            + np.asarray(bias, np.float64)).astype(np.float32)


def ptm_scale_bias(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``.ptm`` scale (float) and integer bias (0–255) that cover [lo, hi] (0–255 units).

    ``a = (b - bias)·scale`` must reach ``lo`` at ``b = 0`` and ``hi`` at ``b = 255``.
    """
    lo = np.asarray(lo, np.float64)
    hi = np.asarray(hi, np.float64)
    bias = np.zeros(lo.shape, dtype=np.int64)
    scale = np.zeros(lo.shape, dtype=np.float64)
    for i in range(lo.size):
        if lo[i] >= 0.0:
            bias[i], scale[i] = 0, hi[i] / 255.0
        elif hi[i] <= 0.0:
            bias[i], scale[i] = 255, -lo[i] / 255.0
        else:
            b = int(np.clip(np.rint(255.0 * -lo[i] / (hi[i] - lo[i])), 1, 254))
            bias[i] = b
            scale[i] = max(-lo[i] / b, hi[i] / (255 - b))
        scale[i] = max(scale[i], 1e-6)
    # the header is text: use the value as it will be printed and read back
    scale = np.array([float(f"{s * (1 + 1e-8):.9g}") for s in scale])
    return scale, bias


def quantise_ptm(values: np.ndarray, scale: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """``b = round(a/scale + bias)`` clipped to 0–255; values (..., 6) on the 0–255 scale."""
    b = np.rint(np.asarray(values, np.float64) / scale + bias)
    return np.clip(b, 0, 255).astype(np.uint8)


def dequantise_ptm(bytes_: np.ndarray, scale: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """``a = (b - bias)·scale`` (0–255 scale), float32 with the shape of ``bytes_``."""
    return ((bytes_.astype(np.float64) - np.asarray(bias, np.float64))
            * np.asarray(scale, np.float64)).astype(np.float32)
