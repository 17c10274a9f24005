"""Bilinear fitter: per-pixel samples resampled onto an octahedral light grid, then PCA
(Relight ``bilinear``, ``mrgb``; CALIBRATION.md §5d)."""

from __future__ import annotations

import time

import numpy as np

from rtiacq import __version__
from rtiacq.core.errors import FitError
from rtiacq.fit._pca import fit_pca
from rtiacq.fit.base import Model
from rtiacq.fit.basis import bilinear_weights, octahedral_node_directions, rbf_sigma_from_density
from rtiacq.fit.conditioning import conditioning_of, cone_half_angle_deg
from rtiacq.fit.lights import FitLights, Stack
from rtiacq.fit.sinks import CoeffSink

DEFAULT_GRID = 8
DEFAULT_REGULARISATION = 0.1


def resampling_operator(lights: np.ndarray, resolution: int, *, sigma: float,
                        regularisation: float = DEFAULT_REGULARISATION) -> np.ndarray:
    """Relight's resampling map (R², N) from N samples to the octahedral grid nodes.

    ``x = (B + (AᵀA + kI)⁻¹ Aᵀ (I − A B)) b`` with A (N, R²) the bilinear weights of the lights,
    B (R², N) normalised Gaussian weights (width ``sigma``, < 0.005 dropped), entries with
    |w| ≤ 0.005 dropped (CALIBRATION.md §5d). float64.
    """
    L = np.asarray(lights, np.float64)
    R = int(resolution)
    A = bilinear_weights(L, R)                                     # (N, R²)
    nodes = octahedral_node_directions(R)                          # (R², 3)
    d2 = np.sum((nodes[:, None, :] - L[None]) ** 2, axis=-1)
    B = np.exp(-(d2 - d2.min(axis=1, keepdims=True)) / sigma ** 2)
    B /= B.sum(axis=1, keepdims=True)
    B = np.where(B < 0.005, 0.0, B)
    B /= B.sum(axis=1, keepdims=True)
    n = L.shape[0]
    M = A.T @ A + regularisation * np.eye(R * R)
    T = B + np.linalg.solve(M, A.T @ (np.eye(n) - A @ B))
    return np.where(np.abs(T) <= 0.005, 0.0, T)


def fit_bilinear(stack: Stack, lights: FitLights, *, grid: int = DEFAULT_GRID,
                 planes: int = 9, regularisation: float = DEFAULT_REGULARISATION,
                 sigma: float | None = None, fit_space: str = "srgb", seed: int = 0,
                 sink: CoeffSink | None = None, budget_mb: float = 256.0) -> Model:
    """Fit a bilinear model: R×R octahedral grid (3…20), ``planes`` PCA planes.

    Returns Model ``bilinear``: coeffs (H, W, planes, 1), basis (planes, R², 3), mean (R², 3).
    Per-pixel lights: the resampling map is computed at each light-field node and blended.
    """
    if not (3 <= grid <= 20):
        raise FitError(f"bilinear grid must be 3…20 nodes per side, got {grid}")
    t0 = time.perf_counter()
    L = lights.directions
    if lights.n < 4 or cone_half_angle_deg(L) < 5.0:
        raise FitError(f"bilinear needs at least 4 lights spread over more than 5°, got "
                       f"{lights.n} within {cone_half_angle_deg(L):.1f}°")
    width = float(sigma) if sigma is not None else rbf_sigma_from_density(L)
    T = resampling_operator(L, grid, sigma=width, regularisation=regularisation)
    A = bilinear_weights(L, grid)
    cond = conditioning_of(A.T @ A + regularisation * np.eye(grid * grid))
    fn = None
    if lights.per_pixel:
        def fn(d):
            return resampling_operator(d, grid, sigma=width, regularisation=regularisation)
    coeffs, basis, mean, rms, clip = fit_pca(
        stack, lights, planes=planes, fit_space=fit_space, resample=T, resample_fn=fn,
        seed=seed, sink=sink, budget_mb=budget_mb)
    return Model(model="bilinear", params={"planes": planes, "grid": grid, "sigma": width,
                                           "regularisation": regularisation,
                                           "colorspace": "mrgb"},
                 coeffs=coeffs, basis=basis, mean=mean, lights=L, fit_space=fit_space,
                 size_px=tuple(int(s) for s in stack.size_px), residual_rms=rms,
                 conditioning=cond, per_pixel_lights=lights.per_pixel,
                 info={"lights": lights.describe(), "clipped_values": clip.clipped,
                       "seconds": time.perf_counter() - t0, "rtiacq_version": __version__})
