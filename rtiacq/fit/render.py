"""Evaluate a fitted :class:`~rtiacq.fit.base.Model` at a light direction (pure maths).

Returns values in the model's fit space on the 0–1 scale, unclipped; callers clip and encode.
"""

from __future__ import annotations

import numpy as np

from rtiacq.fit.base import Model
from rtiacq.fit.basis import (
    HSH_CLAMP_RELIGHT,
    bilinear_weights,
    hsh_basis,
    ptm_basis,
    rbf_weights_adaptive,
    rbf_weights_fixed,
)

RBF_MODES = ("fixed", "adaptive")


def light_weights(model: Model, light: np.ndarray, *, rbf: str | None = None) -> np.ndarray:
    """Weights of the stored planes or basis samples at one light (3,), float64.

    ptm/lptm/hsh: (K,) basis values; rbf: (N,) interpolation weights over the input lights
    (``rbf="fixed"`` Relight's Gaussian with ``params["sigma"]``, ``"adaptive"`` OpenLIME's,
    default ``params["interpolation"]``); bilinear: (R²,) grid weights.
    """
    d = np.asarray(light, dtype=np.float64)
    d = d / np.linalg.norm(d)
    p = model.params
    if model.model in ("ptm", "lptm"):
        return ptm_basis(d, int(p.get("terms", 6)))
    if model.model == "hsh":
        return hsh_basis(d, int(p.get("terms", 9)),
                         theta_clamp_rad=float(p.get("theta_clamp_rad", HSH_CLAMP_RELIGHT)))
    if model.model == "rbf":
        mode = rbf or p.get("interpolation", "fixed")
        if mode not in RBF_MODES:
            raise ValueError(f"rbf interpolation must be one of {RBF_MODES}")
        if mode == "adaptive":
            return rbf_weights_adaptive(d, model.lights)
        return rbf_weights_fixed(d, model.lights, float(p["sigma"]))
    if model.model == "bilinear":
        return bilinear_weights(d, int(p["grid"]))
    raise ValueError(f"no light weights for model {model.model}")


def render(model: Model, light: np.ndarray, *, rbf: str | None = None,
           rows: slice | None = None) -> np.ndarray:
    """Relight ``model`` at one unit light direction.

    Parameters
    ----------
    model : a fitted model.
    light : (3,) direction (normalised here).
    rbf : "fixed" or "adaptive" interpolation for rbf models (default: the model's).
    rows : optional row slice to render only part of the image.

    Returns
    -------
    (H, W, 3) float32 in the model's fit space (0–1 scale, not clipped).
    """
    sl = rows or slice(None)
    if model.model == "normals":
        d = np.asarray(light, np.float64)
        d = d / np.linalg.norm(d)
        shade = np.maximum(model.normals[sl].astype(np.float32) @ d.astype(np.float32), 0)
        return (model.albedo[sl] * shade[..., None]).astype(np.float32)
    w = light_weights(model, light, rbf=rbf)
    coeffs = model.coeffs[sl]
    if model.model in ("ptm", "hsh"):
        return np.matmul(w.astype(np.float32), coeffs)                 # (H, W, C)
    if model.model == "lptm":
        lum = coeffs[..., 0] @ w.astype(np.float32)
        return (model.chroma[sl] * lum[..., None]).astype(np.float32)
    if model.model in ("rbf", "bilinear"):
        b0 = w @ model.mean.astype(np.float64)                          # (3,)
        bm = np.tensordot(model.basis.astype(np.float64), w, axes=([1], [0]))  # (M, 3)
        out = coeffs[..., 0] @ bm.astype(np.float32)
        out += b0.astype(np.float32)
        return out
    raise ValueError(f"cannot render model {model.model}")


def to_srgb_display(model: Model, image: np.ndarray) -> np.ndarray:
    """Convert a render to sRGB-encoded display values in [0, 1] (float32)."""
    from rtiacq.core.colour import linear_to_srgb

    img = np.clip(image, 0.0, 1.0)
    if model.fit_space == "linear":
        img = linear_to_srgb(img)
    return img.astype(np.float32)
