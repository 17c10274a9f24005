"""Synthetic models for the export tests: smooth fields of plausible coefficients."""

from __future__ import annotations

import numpy as np

from rtiacq.core.dome import even_directions
from rtiacq.fit.base import Model
from rtiacq.fit.basis import octahedral_node_directions, rbf_sigma_from_density


def _field(rng: np.random.Generator, h: int, w: int, k: int, lo: float, hi: float,
           noise: float = 0.2) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w] / max(h, w)
    out = np.empty((h, w, k))
    for i in range(k):
        a, b, c = rng.uniform(1, 6, 3)
        out[..., i] = np.sin(a * xx + c) * np.cos(b * yy) + noise * rng.standard_normal((h, w))
    out = (out - out.min()) / (out.max() - out.min())
    return (lo + (hi - lo) * out).astype(np.float32)


def lights(n: int = 30) -> np.ndarray:
    return even_directions(n)


def make(model: str, *, size: tuple[int, int] = (40, 30), terms: int | None = None,
         fit_space: str = "srgb", seed: int = 1, planes: int = 7, noise: float = 0.2) -> Model:
    """A model of kind ``model`` (ptm, lptm, hsh, rbf, bilinear) of size (W, H)."""
    rng = np.random.default_rng(seed)
    W, H = size
    L = lights()
    if model == "ptm":
        c = _field(rng, H, W, 18, -0.4, 0.9, noise).reshape(H, W, 6, 3)
        return Model("ptm", {"terms": 6}, c, L, fit_space, size)
    if model == "lptm":
        c = _field(rng, H, W, 6, -0.3, 1.1, noise)[..., None]
        return Model("lptm", {"terms": 6}, c, L, fit_space, size,
                     chroma=_field(rng, H, W, 3, 0.05, 0.95, noise))
    if model == "hsh":
        t = terms or 9
        c = _field(rng, H, W, 3 * t, -0.5, 1.2, noise).reshape(H, W, t, 3)
        return Model("hsh", {"terms": t, "theta_clamp_rad": 0.01}, c, L, fit_space, size)
    if model in ("rbf", "bilinear"):
        if model == "rbf":
            D, params = len(L), {"sigma": rbf_sigma_from_density(L), "planes": planes}
        else:
            D, params = 64, {"grid": 8, "planes": planes}
            assert len(octahedral_node_directions(8)) == D
        basis = rng.standard_normal((planes, D, 3)).astype(np.float32)
        basis /= np.linalg.norm(basis.reshape(planes, -1), axis=1)[:, None, None]
        mean = rng.uniform(0.1, 0.8, (D, 3)).astype(np.float32)
        c = _field(rng, H, W, planes, -2.0, 2.0, noise)[..., None]
        return Model(model, params, c, L, fit_space, size, basis=basis, mean=mean)
    raise ValueError(model)
