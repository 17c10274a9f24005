"""The rim of a glossy sphere seen against a brighter background (CALIBRATION.md §1a).

A glossy sphere mirrors its surroundings with Schlick's Fresnel weight
``F = F0 + (1 − F0)(1 − cos θ)^5``, which tends to 1 at the silhouette, where the view ray
grazes the surface and its reflection sees the background right beside the sphere. Across
the rim the silhouette image is then continuous: from the body's level ``a`` it ramps up
over the last few per cent of the radius to the background's level ``b`` — no step. The
steepest edge of that profile lies inside the silhouette (about 0.9 % of the radius for a
sharp image: −0.44 px on a 50 px radius, −3 px on the marble's 321 px), which tilts every
light by up to a degree.

Along each ray the profile is fitted by least squares with the blurred model

    I(ρ) = G_σ ∗ [ρ < r: a + (b − a)·S(ρ/r);  ρ ≥ r: b],   S(u) = (1 − √(1 − u²))^5

(``a``, ``b`` linear per ray, ``r`` per ray, σ shared), and compared with a blurred step
(``S = 0``). Tying the ramp's amplitude to ``b − a`` makes the edge all but independent of
the blur σ, which a free amplitude would trade against it. Where the step fits better (a
matte rim, the simulator's default spheres) or the background is not brighter than the
body, the rim stays the steepest edge. Beyond a blur of about a tenth of the radius the two
profiles cannot be told apart (r 20 px, σ 2 px: residual ratios of 1.05 for both); the
Fresnel fit of a step then reads +0.3 px, the steepest edge of such a narrow ramp −0.05 px.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage, optimize

from calibration.circle import CircleFit, fit_circle, ray_grid, ray_profiles

SIGMA_RANGE_PX = (0.3, 6.0)
FINE_PX = 0.05
STEP_PX = 0.25


@dataclass(frozen=True)
class RimModel:
    """Which profile explains a rim better: ``"fresnel"`` (the ramp above) or ``"edge"``
    (a blurred step, whose position is the steepest edge). ``residual_ratio`` is the
    Fresnel model's residual over the step's (median over rays); ``sigma_px`` the blur of
    the better model; ``contrast`` the background's level over the body's."""

    model: str
    residual_ratio: float
    sigma_px: float
    contrast: float


def _fresnel_ramp(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return (1.0 - np.sqrt(1.0 - u * u)) ** 5


def _bases(rho: np.ndarray, radii: np.ndarray, sigma_px: float, fresnel: bool) -> np.ndarray:
    """(n_radii, n_rho, 2) orthonormal bases of the blurred model per candidate radius:
    column 0 the body's level, column 1 the background's. The profile is computed once, at
    the middle radius, and shifted to the others (over ±2.5 % of the radius the ramp's
    width changes by a few hundredths of a pixel)."""
    r0 = float(radii[len(radii) // 2])
    pad = 4.0 * sigma_px + 1.0
    lo = rho[0] - (radii[-1] - r0) - pad
    x = np.arange(lo, rho[-1] + (r0 - radii[0]) + pad + FINE_PX / 2, FINE_PX)
    inside = (x < r0).astype(np.float64)
    ramp = inside * _fresnel_ramp(x / r0) if fresnel else 0.0
    body = ndimage.gaussian_filter1d(inside * (1.0 - ramp), sigma_px / FINE_PX,
                                     mode="nearest")
    at = np.round((rho[None, :] - (radii[:, None] - r0) - x[0]) / FINE_PX).astype(int)
    b = body[np.clip(at, 0, len(x) - 1)]
    q, _ = np.linalg.qr(np.stack([b, 1.0 - b], axis=-1))   # the columns sum to 1
    return q


def _sample(image: np.ndarray, center_px, ang: np.ndarray, base_px: np.ndarray,
            offsets_px: np.ndarray, exclude: np.ndarray | None) -> tuple:
    """Profiles (n_rays, n_offsets) along rays at angles ``ang`` from ``center_px``, at
    ``base_px + offsets_px`` from it, and which rays are usable: finite, and crossing no
    ``exclude`` pixel (clipped glints, other spheres)."""
    prof, uu, vv = ray_profiles(image, center_px, ang, base_px, offsets_px)
    keep = np.isfinite(prof).all(axis=1)
    if exclude is not None:
        h, w = exclude.shape
        iu = np.clip(np.round(uu).astype(int), 0, w - 1)
        iv = np.clip(np.round(vv).astype(int), 0, h - 1)
        keep &= ~exclude[iv, iu].any(axis=1)
    return prof, keep


def _residuals(prof: np.ndarray, rho: np.ndarray, radii: np.ndarray, sigma_px: float,
               fresnel: bool) -> np.ndarray:
    """(n_rays, n_radii) least-squares residual of each ray's profile per radius."""
    q = _bases(rho, radii, sigma_px, fresnel)
    n_radii, n_rho, _ = q.shape
    proj = prof @ q.transpose(1, 0, 2).reshape(n_rho, 2 * n_radii)
    proj = (proj * proj).reshape(len(prof), n_radii, 2).sum(axis=2)
    return np.maximum((prof * prof).sum(axis=1)[:, None] - proj, 0.0)


def _window(radius_px: float, half_px: float | None) -> tuple[np.ndarray, np.ndarray]:
    half = max(6.0, 0.05 * radius_px) if half_px is None else float(half_px)
    rho = np.arange(radius_px - half, radius_px + half + STEP_PX / 2, STEP_PX)
    radii = np.arange(radius_px - half / 2, radius_px + half / 2 + 1e-9, STEP_PX)
    return rho, radii


def _best_sigma(prof, rho, radii, fresnel: bool,
                sigmas=None) -> tuple[float, float, np.ndarray]:
    """(score, σ, residuals) at the blur that minimises the median over rays of each
    ray's best residual: bounded search over ``SIGMA_RANGE_PX`` unless ``sigmas`` lists
    the blurs to try."""
    def score(s: float) -> tuple[float, np.ndarray]:
        res = _residuals(prof, rho, radii, s, fresnel)
        return float(np.median(_ray_minima(res)[2])), res

    if sigmas is not None:
        best = min(((*score(s), s) for s in sigmas), key=lambda t: t[0])
        return best[0], float(best[2]), best[1]
    lo, hi = np.log(SIGMA_RANGE_PX[0]), np.log(SIGMA_RANGE_PX[1])
    opt = optimize.minimize_scalar(lambda t: score(float(np.exp(t)))[0], bounds=(lo, hi),
                                   method="bounded", options={"xatol": 0.02})
    sigma = float(np.exp(opt.x))
    sc, res = score(sigma)
    return sc, sigma, res


def rim_model(image: np.ndarray, center_px, radius_px: float, *, n_rays: int = 120,
              ratio: float = 1.0, min_contrast: float = 1.5,
              exclude: np.ndarray | None = None) -> RimModel:
    """Whether the rim of a sphere centred at ``center_px`` (the image's pixels) with
    radius ``radius_px`` is a Fresnel ramp into a brighter background: its model's residual
    at most ``ratio`` times the step's, with the background at least ``min_contrast`` times
    the body's level (else the step, unfitted: a dark or a brighter-than-background body
    has no ramp to fit)."""
    rho, radii = _window(radius_px, None)
    prof, keep = _sample(image, center_px, *ray_grid(n_rays, radius_px), rho - radius_px,
                         exclude)
    prof = prof[keep]
    if len(prof) < n_rays // 2:
        return RimModel("edge", float("nan"), float("nan"), float("nan"))
    body = float(np.median(prof[:, :3]))
    back = float(np.median(prof[:, -3:]))
    contrast = back / body if body > 0 else float("inf")
    if contrast < min_contrast:
        return RimModel("edge", float("nan"), float("nan"), contrast)
    f_score, f_sigma, _ = _best_sigma(prof, rho, radii, True)
    s_score, s_sigma, _ = _best_sigma(prof, rho, radii, False)
    rel = f_score / s_score if s_score > 0 else float("inf")
    if rel <= ratio:
        return RimModel("fresnel", rel, f_sigma, contrast)
    return RimModel("edge", rel, s_sigma, contrast)


def fresnel_edge_points(image: np.ndarray, center_px, radius_px: float, *,
                        n_rays: int = 360, angles_rad: np.ndarray | None = None,
                        ray_radii_px: np.ndarray | None = None,
                        sigma_px: float | None = None, half_px: float | None = None,
                        exclude: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """The silhouette's point on each ray under the Fresnel-ramp model (module docstring).

    Rays leave ``center_px`` at ``angles_rad`` (default ``n_rays`` evenly spread); each is
    searched within ±``half_px``/2 (default ±max(3 px, 2.5 % of ``radius_px``)) of its
    ``ray_radii_px`` (default ``radius_px``: a circle; an ellipse's rough rim for a
    pinhole camera's cone).

    Returns
    -------
    points : (K, 2) rim points (u, v) in the image's pixels; sigma_px : the blur used
    (the best in :data:`SIGMA_RANGE_PX` unless given).
    """
    ang, base = ray_grid(n_rays, radius_px, angles_rad, ray_radii_px)
    rho, radii = _window(radius_px, half_px)
    prof, keep = _sample(image, center_px, ang, base, rho - radius_px, exclude)
    sigmas = None if sigma_px is None else (sigma_px,)
    _score, sigma, res = _best_sigma(prof[keep], rho, radii, True, sigmas)
    k, delta, _least, inner = _ray_minima(res)
    r = base[keep] + (radii[k] - radius_px) + delta * STEP_PX
    a = ang[keep]
    pts = np.column_stack([center_px[0] + np.cos(a) * r, center_px[1] + np.sin(a) * r])
    return pts[inner], sigma


def fresnel_shifted_points(image: np.ndarray, center_px, radius_px: float,
                           points_px: np.ndarray, *, exclude: np.ndarray | None = None
                           ) -> np.ndarray | None:
    """Steepest-edge rim points moved out along their rays from ``center_px`` by one
    offset: the median over the rays of where :func:`fresnel_edge_points` puts the
    silhouette beyond them. None where fewer than half the rays are read.

    The model's offset is the same all round the rim; read ray by ray, a ramp whose end is
    not the brightness beside the sphere (it mirrors plane far off, or past the frame's
    edge) moves that side's reading, not the rim (sweep scene 2_36, a 45 px glossy sphere
    in a corner under a 105 mm lens: its cone's axis 0.2 px and half-angle 1.5 % off ray by
    ray, 0.05 px and 0.5 % so)."""
    c = np.asarray(center_px, np.float64)
    d = np.asarray(points_px, np.float64) - c
    rho, ang = np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0])
    found, _sigma = fresnel_edge_points(image, c, radius_px, angles_rad=ang,
                                        ray_radii_px=rho, exclude=exclude)
    if len(found) < len(d) // 2:
        return None
    f = found - c
    order = np.argsort(ang)
    beyond = np.hypot(f[:, 0], f[:, 1]) - np.interp(np.arctan2(f[:, 1], f[:, 0]), ang[order],
                                                    rho[order], period=2 * np.pi)
    return c + d * (1.0 + float(np.median(beyond)) / rho)[:, None]


def _ray_minima(res: np.ndarray) -> tuple[np.ndarray, ...]:
    """Each ray's least residual over the candidate radii, between the grid's nodes: the
    node k, the offset (in steps, |δ| ≤ 1), the value of the parabola through k − 1, k,
    k + 1 (the nodes alone would make the score jump with where the rim falls between
    them), and whether the least node is inside the grid (not at either end)."""
    at = np.argmin(res, axis=1)
    k = np.clip(at, 1, res.shape[1] - 2)
    i = np.arange(len(res))
    lo, mid, hi = res[i, k - 1], res[i, k], res[i, k + 1]
    den = lo - 2.0 * mid + hi
    safe = np.where(den > 0, den, 1.0)
    delta = np.clip(np.where(den > 0, 0.5 * (lo - hi) / safe, 0.0), -1.0, 1.0)
    least = np.where(den > 0, mid - (lo - hi) ** 2 / (8.0 * safe), mid)
    return (k, delta, np.maximum(np.minimum(least, mid), 0.0),
            (at > 0) & (at < res.shape[1] - 1))


def fresnel_rim(image: np.ndarray, center_px, radius_px: float, *, n_rays: int = 360,
                exclude: np.ndarray | None = None) -> CircleFit | None:
    """The circle through a rim image's Fresnel-ramp rim when that model explains the rim
    at least as well as a step (:func:`rim_model`), else None. Two rounds, the
    blur found in the first kept in the second."""
    if rim_model(image, center_px, radius_px, exclude=exclude).model != "fresnel":
        return None
    c, r, sigma, fit = np.asarray(center_px, np.float64), float(radius_px), None, None
    for _round in range(2):
        pts, sigma = fresnel_edge_points(image, c, r, n_rays=n_rays, sigma_px=sigma,
                                         exclude=exclude)
        if len(pts) < n_rays // 2:
            return None
        fit = fit_circle(pts, huber_px=0.5)
        c, r = np.array(fit.center_px), fit.radius_px
    return fit
