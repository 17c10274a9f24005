"""Circle fitting for sphere silhouettes (CALIBRATION.md §1a steps 3–5).

Algebraic (Kåsa) fit for a start, then a robust geometric Gauss–Newton fit with Huber
weights and outlier rejection. Points are pixel coordinates ``(u, v)``; all float64.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class CircleFit:
    """A fitted circle: centre (u, v) and radius in pixels, with its quality.

    ``rms_px`` is the RMS geometric residual of the inliers; ``center_sigma_px`` and
    ``radius_sigma_px`` the standard errors from the fit's covariance; ``inliers`` a
    boolean mask over the input points.
    """

    center_px: tuple[float, float]
    radius_px: float
    rms_px: float
    center_sigma_px: float
    radius_sigma_px: float
    n_points: int
    inliers: np.ndarray


def fit_circle_kasa(points_px: np.ndarray) -> tuple[float, float, float]:
    """Algebraic circle fit: minimise ``Σ (x² + y² + D x + E y + F)²``.

    Parameters
    ----------
    points_px : (K, 2) points, K ≥ 3.

    Returns
    -------
    (cu, cv, r) in pixels.
    """
    p = np.asarray(points_px, dtype=np.float64)
    mean = p.mean(axis=0)
    q = p - mean
    a = np.column_stack([q[:, 0], q[:, 1], np.ones(len(q))])
    b = -(q[:, 0] ** 2 + q[:, 1] ** 2)
    (d, e, f), *_ = np.linalg.lstsq(a, b, rcond=None)
    cu, cv = -d / 2.0, -e / 2.0
    r = float(np.sqrt(max(cu * cu + cv * cv - f, 0.0)))
    return float(cu + mean[0]), float(cv + mean[1]), r


def fit_circle(points_px: np.ndarray, *, huber_px: float = 0.5, reject_sigma: float = 3.0,
               iterations: int = 30) -> CircleFit:
    """Robust geometric circle fit.

    Gauss–Newton on ``ε_k = ‖p_k − c‖ − r`` with Huber weights (threshold ``huber_px``),
    then points beyond ``reject_sigma`` robust sigmas are dropped and the fit repeated.

    Parameters
    ----------
    points_px : (K, 2) edge points, K ≥ 3.

    Returns
    -------
    CircleFit
    """
    p = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
    if len(p) < 3:
        raise ValueError("need at least 3 points")
    cu, cv, r = fit_circle_kasa(p)
    inl = np.ones(len(p), bool)
    for _round in range(3):
        q = p[inl]
        x = np.array([cu, cv, r])
        for _ in range(iterations):
            d = q - x[:2]
            dist = np.hypot(d[:, 0], d[:, 1])
            dist = np.maximum(dist, 1e-9)
            res = dist - x[2]
            w = np.where(np.abs(res) <= huber_px, 1.0, huber_px / np.maximum(np.abs(res), 1e-12))
            jac = np.column_stack([-d[:, 0] / dist, -d[:, 1] / dist, -np.ones(len(q))])
            jw = jac * w[:, None]
            step = np.linalg.lstsq(jw.T @ jac, -(jw.T @ res), rcond=None)[0]
            x = x + step
            if np.abs(step).max() < 1e-7:
                break
        cu, cv, r = x
        res_all = np.hypot(p[:, 0] - cu, p[:, 1] - cv) - r
        mad = 1.4826 * np.median(np.abs(res_all[inl] - np.median(res_all[inl])))
        new = np.abs(res_all) <= max(reject_sigma * mad, 0.05)
        if new.sum() < 3 or np.array_equal(new, inl):
            break
        inl = new
    q = p[inl]
    d = q - np.array([cu, cv])
    dist = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
    res = dist - r
    k = len(q)
    rms = float(np.sqrt(np.mean(res ** 2)))
    jac = np.column_stack([-d[:, 0] / dist, -d[:, 1] / dist, -np.ones(k)])
    s2 = float(np.sum(res ** 2) / max(k - 3, 1))
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2
        csig = float(np.sqrt(max(cov[0, 0] + cov[1, 1], 0.0) / 2.0))
        rsig = float(np.sqrt(max(cov[2, 2], 0.0)))
    except np.linalg.LinAlgError:
        csig = rsig = float("inf")
    return CircleFit((float(cu), float(cv)), float(r), rms, csig, rsig, int(k), inl)


def ray_grid(n_rays: int, radius_px: float, angles_rad: np.ndarray | None = None,
             ray_radii_px: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(angles, radii) of the rays an edge search casts: ``angles_rad`` or ``n_rays`` even
    angles from +u (towards +v), each searched about ``ray_radii_px`` or ``radius_px``."""
    ang = (np.linspace(0.0, 2 * np.pi, n_rays, endpoint=False) if angles_rad is None
           else np.asarray(angles_rad, np.float64))
    base = (np.full(len(ang), float(radius_px)) if ray_radii_px is None
            else np.asarray(ray_radii_px, np.float64))
    return ang, base


def ray_profiles(image: np.ndarray, center_px, angles_rad: np.ndarray, base_px: np.ndarray,
                 offsets_px: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``image`` sampled bilinearly (edges replicated) along rays from ``center_px`` at
    ``angles_rad``, at ``base_px + offsets_px`` from it: (n_rays, n_offsets) profiles and
    the sample positions u, v (same shape)."""
    rr = np.asarray(base_px, np.float64)[:, None] + np.asarray(offsets_px)[None, :]
    uu = center_px[0] + np.cos(angles_rad)[:, None] * rr
    vv = center_px[1] + np.sin(angles_rad)[:, None] * rr
    prof = ndimage.map_coordinates(np.asarray(image, np.float64), [vv.ravel(), uu.ravel()],
                                   order=1, mode="nearest").reshape(rr.shape)
    return prof, uu, vv


def outline_at(outline_px: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    """A rim's distance from its centre at ``angles_rad``, from ``outline_px`` (K,) sampled
    at K even angles from +u (towards +v): periodic linear interpolation."""
    k = len(outline_px)
    return np.interp(np.mod(angles_rad, 2 * np.pi), np.arange(k + 1) * (2 * np.pi / k),
                     np.append(outline_px, outline_px[0]))


def radial_edge_points(image: np.ndarray, center_px, radius_px: float, *, n_rays: int = 180,
                       search: float = 0.15, step_px: float = 0.25, exclude=None,
                       angles_rad: np.ndarray | None = None,
                       ray_radii_px: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Sub-pixel edge points along rays cast from a rough centre.

    On each ray the profile of ``image`` is sampled bilinearly over
    ``radius·(1 ± search)``; the edge is the position of maximum ``|d/dρ|`` refined with a
    3-point parabola (§1a step 3). The rays leave at ``angles_rad`` (default ``n_rays``
    evenly spread); with ``ray_radii_px`` (one per ray: an expected rim that is not a
    circle) ray k is searched over ``ray_radii_px[k] ± search·radius``.

    Parameters
    ----------
    image : (H, W) float image (e.g. log of a stack statistic).
    center_px : rough centre (u, v) in the image's pixel coordinates.
    radius_px : rough radius.
    exclude : optional (H, W) bool mask; rays whose edge falls on it are dropped.

    Returns
    -------
    points : (K, 2) edge points (u, v); strength : (K,) |gradient| at each point.
    """
    ang, base = ray_grid(n_rays, radius_px, angles_rad, ray_radii_px)
    offsets = np.arange(-radius_px * search, radius_px * search + step_px, step_px)
    rho = base[:, None] + offsets[None, :]
    cu, cv = float(center_px[0]), float(center_px[1])
    prof, _uu, _vv = ray_profiles(image, (cu, cv), ang, base, offsets)
    prof = ndimage.gaussian_filter1d(prof, sigma=max(0.5 / step_px, 1.0), axis=1)
    g = np.abs(np.gradient(prof, step_px, axis=1))
    g[:, :2] = 0
    g[:, -2:] = 0
    k = np.argmax(g, axis=1)
    idx = np.arange(len(ang))
    gm, g0, gp = g[idx, k - 1], g[idx, k], g[idx, np.minimum(k + 1, rho.shape[1] - 1)]
    den = gm - 2 * g0 + gp
    delta = np.where(np.abs(den) > 1e-12, 0.5 * (gm - gp) / np.where(den == 0, 1, den), 0.0)
    delta = np.clip(delta, -0.5, 0.5)
    rr = rho[idx, k] + delta * step_px
    pts = np.column_stack([cu + np.cos(ang) * rr, cv + np.sin(ang) * rr])
    strength = g0
    # a maximum on the first or last sample left is the window's end, not an edge (the
    # profile still rises there: the edge lies outside the window)
    keep = (k > 2) & (k < rho.shape[1] - 3)
    if exclude is not None:
        iu = np.clip(np.round(pts[:, 0]).astype(int), 0, exclude.shape[1] - 1)
        iv = np.clip(np.round(pts[:, 1]).astype(int), 0, exclude.shape[0] - 1)
        keep &= ~exclude[iv, iu]
    return pts[keep], strength[keep]
