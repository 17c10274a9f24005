"""sRGB ↔ linear light, the exact IEC 61966-2-1 piecewise curve."""

from __future__ import annotations

import numpy as np

#: Breakpoints and constants of IEC 61966-2-1.
SRGB_DECODE_BREAK = 0.04045
SRGB_ENCODE_BREAK = 0.0031308


def _as_float(x: np.ndarray | float) -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype in (np.float32, np.float64):
        return arr
    return arr.astype(np.float64)


def srgb_to_linear(x: np.ndarray | float) -> np.ndarray:
    """Decode sRGB-encoded values to linear light.

    Parameters
    ----------
    x : array_like
        Encoded values in [0, 1] (any shape). float32 and float64 keep their dtype; other
        input is computed in float64.

    Returns
    -------
    ndarray
        Linear values, same shape: ``x / 12.92`` for ``x <= 0.04045``, else
        ``((x + 0.055) / 1.055) ** 2.4``.
    """
    a = _as_float(x)
    dt = a.dtype
    lo = a / dt.type(12.92)
    hi = np.power((np.maximum(a, dt.type(SRGB_DECODE_BREAK)) + dt.type(0.055)) / dt.type(1.055),
                  dt.type(2.4))
    return np.where(a <= dt.type(SRGB_DECODE_BREAK), lo, hi).astype(dt, copy=False)


def linear_to_srgb(x: np.ndarray | float) -> np.ndarray:
    """Encode linear light with the sRGB curve.

    Parameters
    ----------
    x : array_like
        Linear values in [0, 1] (any shape); dtype rule as :func:`srgb_to_linear`.

    Returns
    -------
    ndarray
        Encoded values: ``12.92 x`` for ``x <= 0.0031308``, else ``1.055 x**(1/2.4) - 0.055``.
    """
    a = _as_float(x)
    dt = a.dtype
    lo = a * dt.type(12.92)
    hi = dt.type(1.055) * np.power(np.maximum(a, dt.type(SRGB_ENCODE_BREAK)),
                                   dt.type(1.0 / 2.4)) - dt.type(0.055)
    return np.where(a <= dt.type(SRGB_ENCODE_BREAK), lo, hi).astype(dt, copy=False)
