"""Photometric-stereo normals and albedo (CALIBRATION.md §4), always in linear light.

Robust variants (``robust``):

``none``
    Lambertian least squares on every sample (one pseudo-inverse for all pixels).
``trim``
    Per pixel, drop the 10 % darkest and 10 % brightest samples, least squares on the rest.
``mu-sigma``
    Start from the plain fit; label as shadow the samples with ``Y < μ − kσ``,
    ``k = 2(n·z) − 1`` from the current normal (Righetto's rule, §4.2), drop attached
    shadows (``n·l < cos 85°``) and clipped samples (any channel ≥ 0.98 of full scale), then the
    positive residual outliers (``r > 3·MAD``, specular highlights); re-solve, 3 iterations,
    keeping at least 6 samples per pixel.
"""

from __future__ import annotations

import time

import numpy as np

from rtiacq import __version__
from rtiacq.core.colour import srgb_to_linear
from rtiacq.core.errors import FitError
from rtiacq.fit._poly import band_rows
from rtiacq.fit.base import Model
from rtiacq.fit.conditioning import check_design
from rtiacq.fit.lights import FitLights, Stack, interp_grid_rows, prepared_bands
from rtiacq.fit.sinks import ArraySink

ROBUST = ("none", "trim", "mu-sigma")
TRIM_LOW = 0.10
TRIM_HIGH = 0.10
CLIP_LINEAR = float(srgb_to_linear(np.float64(0.98)))
MIN_SAMPLES = 6


def _solve(L: np.ndarray, Wt: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Weighted LS ``g`` per pixel. L (N, 3) or (N, P, 3); Wt, Y (N, P). Returns (P, 3)."""
    if L.ndim == 2:
        LL = (L[:, :, None] * L[:, None, :]).reshape(L.shape[0], 9)
        G = (LL.T @ Wt).T.reshape(-1, 3, 3)
        h = (L.T @ (Wt * Y)).T
    else:
        G = np.einsum("npi,np,npj->pij", L, Wt, L, optimize=True)
        h = np.einsum("npi,np->pi", L, Wt * Y, optimize=True)
    return _solve3(G, h)


def _solve3(G: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Batched symmetric 3×3 solve by the adjugate (P, 3, 3), (P, 3) → (P, 3); singular
    systems give 0."""
    a, b, c = G[:, 0, 0], G[:, 0, 1], G[:, 0, 2]
    d, e, f = G[:, 1, 1], G[:, 1, 2], G[:, 2, 2]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    D, E, F = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    scale = np.maximum(np.abs(G).max(axis=(1, 2)), 1e-300) ** 3
    ok = np.abs(det) > 1e-10 * scale
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    h0, h1, h2 = h[:, 0], h[:, 1], h[:, 2]
    return np.stack([(A * h0 + B * h1 + C * h2) * inv, (B * h0 + D * h1 + E * h2) * inv,
                     (C * h0 + E * h1 + F * h2) * inv], axis=1)


def _masked_median_abs(r: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Median of |r| over the kept samples of each pixel, r and keep (N, P) → (P,)."""
    a = np.where(keep, np.abs(r), np.inf)
    a.sort(axis=0)
    cnt = keep.sum(axis=0)
    idx = np.clip((cnt - 1) // 2, 0, a.shape[0] - 1)
    med = a[idx, np.arange(a.shape[1])]
    return np.where(cnt > 0, med, 0.0)


def _ndotl(L: np.ndarray, n: np.ndarray) -> np.ndarray:
    return L @ n.T if L.ndim == 2 else np.einsum("npi,pi->np", L, n)


def normals_band(X: np.ndarray, L: np.ndarray, *, robust: str = "mu-sigma"
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normals of one band.

    Parameters
    ----------
    X : (N, P, 3) float linear samples (intensity-corrected).
    L : (N, 3) or (N, P, 3) unit light directions.
    robust : one of :data:`ROBUST`.

    Returns
    -------
    normals (P, 3) float64 unit, albedo (P, 3) float64 linear, weights (N, P) used.
    """
    X = np.asarray(X, np.float64)
    Y = X.mean(axis=-1)
    n_l, P = Y.shape
    Wt = np.ones_like(Y)
    if robust == "trim":
        r = np.argsort(np.argsort(Y, axis=0), axis=0)
        lo, hi = int(round(TRIM_LOW * n_l)), int(round(TRIM_HIGH * n_l))
        Wt = ((r >= lo) & (r < n_l - hi)).astype(np.float64)
    g = _solve(L, Wt, Y)
    if robust == "mu-sigma":
        mu, sd = Y.mean(axis=0), Y.std(axis=0)
        clipped = X.max(axis=-1) >= CLIP_LINEAR
        for _ in range(3):
            n = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
            k = 2.0 * n[:, 2] - 1.0
            W1 = (Y >= mu - k * sd) & ~clipped & (_ndotl(L, n) > np.cos(np.radians(85)))
            few = W1.sum(axis=0) < MIN_SAMPLES
            W1[:, few] = Wt[:, few] > 0
            g1 = _solve(L, W1.astype(np.float64), Y)
            res = Y - np.sum((L if L.ndim == 3 else L[:, None, :]) * g1[None], axis=-1)
            mad = 1.4826 * _masked_median_abs(res, W1)
            W2 = W1 & ~(res > 3.0 * np.maximum(mad, 1e-6))
            few = W2.sum(axis=0) < MIN_SAMPLES
            W2[:, few] = W1[:, few]
            Wt = W2.astype(np.float64)
            g = _solve(L, Wt, Y)
    rho = np.linalg.norm(g, axis=1)
    n = np.where(rho[:, None] > 1e-12, g / np.maximum(rho[:, None], 1e-12), [0.0, 0.0, 1.0])
    s = np.clip(_ndotl(L, n), 0.0, None) * Wt                       # (N, P)
    den = np.maximum(np.sum(s * s, axis=0), 1e-12)
    albedo = np.einsum("np,npc->pc", s, X) / den[:, None]
    return n, albedo, Wt


def fit_normals(stack: Stack, lights: FitLights, *, robust: str = "mu-sigma",
                budget_mb: float = 128.0) -> Model:
    """Photometric stereo on the whole stack (linear light, grey = mean of RGB).

    Returns Model ``normals`` with normals (H, W, 3) float32 unit (x right, y up, z to the
    camera) and albedo (H, W, 3) float32 linear. Raises FitError for an unsupported light set
    (fewer than 3 lights, coplanar lights) or an unknown ``robust`` option.
    """
    if robust not in ROBUST:
        raise FitError(f"unknown robust option {robust!r}; choose one of {', '.join(ROBUST)}")
    t0 = time.perf_counter()
    cond = check_design("normals", lights.directions, lights.directions)
    W, H = (int(s) for s in stack.size_px)
    nsink, asink = ArraySink((H, W, 3)), ArraySink((H, W, 3))
    rows = band_rows(lights.n, W, budget_mb=budget_mb / 4)
    sq, cnt = 0.0, 0
    lf = lights.lightfield
    for v0, v1, X in prepared_bands(stack, lights, fit_space="linear", rows=rows):
        h = v1 - v0
        Xf = X.reshape(lights.n, h * W, 3)
        if lights.per_pixel:
            Lp = interp_grid_rows(lf.directions, lf.grid_u, lf.grid_v, v0, v1, W)
            Lp = Lp.reshape(lights.n, h * W, 3)
            Lp /= np.linalg.norm(Lp, axis=-1, keepdims=True)
        else:
            Lp = lights.directions
        n, alb, Wt = normals_band(Xf, Lp, robust=robust)
        nsink.write(v0, v1, n.reshape(h, W, 3).astype(np.float32))
        asink.write(v0, v1, alb.reshape(h, W, 3).astype(np.float32))
        pred = np.clip(_ndotl(Lp, n), 0, None)[..., None] * alb[None]
        r = (Xf - pred) * (Wt[..., None] > 0)
        sq += float(np.sum(r * r))
        cnt += int(np.count_nonzero(Wt)) * 3
    if cnt == 0:
        raise FitError("no usable samples for photometric stereo")
    return Model(model="normals", params={"robust": robust}, coeffs=None,
                 normals=nsink.result(), albedo=asink.result(), lights=lights.directions,
                 fit_space="linear", size_px=(W, H), residual_rms=float(np.sqrt(sq / cnt)),
                 conditioning=cond, per_pixel_lights=lights.per_pixel,
                 info={"lights": lights.describe(), "seconds": time.perf_counter() - t0,
                       "rtiacq_version": __version__})
