"""Reflective spheres: geometry in their crops, the analytic mirror point, the LED highlight.

Orthographic camera (view vector v = (0, 0, 1)). A sphere of radius r stands on the base
plane, its centre at height r. The highlight of LED i is the mirror reflection of the LED's
disc (``led_diameter_mm``; a disc facing the dome centre for near lights, a cone of angular
radius ``atan(a / R)`` for directional ones) computed on ``highlight_supersample²``
sub-samples per pixel, each sub-sample splatted with the pixel-integrated Gaussian PSF
(PSF ⊛ pixel box, exact by erf), so the rendered centroid is the spot's centroid.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import erf

from rtiacq.core.geometry import uv_to_xy, xy_to_uv
from simulators.scene.lights import Leds, light_at
from simulators.scene.materials import LIBRARY, Material

VIEW = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class SphereGeom:
    """One sphere and its pre-computed crop (everything per-frame shading needs).

    Attributes
    ----------
    center_px : (u, v); radius_px; kind ``"black"`` | ``"chrome"``.
    center_mm : (3,) sphere centre in scene mm (z = radius).
    box : (u0, v0, u1, v1) crop ``[v0:v1, u0:u1]`` of the frame.
    coverage : (h, w) float32 fraction of each pixel the sphere covers.
    normals : (h, w, 3) float32 mean unit normal of the covered sub-samples.
    points_mm : (h, w, 3) float32 mean surface point of the covered sub-samples.
    """

    center_px: tuple[float, float]
    radius_px: float
    kind: str
    center_mm: np.ndarray
    box: tuple[int, int, int, int]
    coverage: np.ndarray
    normals: np.ndarray
    points_mm: np.ndarray

    @property
    def material(self) -> Material:
        return LIBRARY[f"{self.kind}_sphere"]


def crop_bounds(cu: float, cv: float, reach_px: float, size_px: tuple[int, int],
                margin_px: int) -> tuple[int, int, int, int]:
    """Pixel bounds ``(u0, u1, v0, v1)`` (end exclusive) of a crop reaching ``reach_px``
    around ``(cu, cv)`` plus ``margin_px``, clipped to the frame."""
    w, h = size_px
    u0 = max(0, int(np.floor(cu - reach_px)) - margin_px)
    u1 = min(w, int(np.ceil(cu + reach_px)) + margin_px + 1)
    v0 = max(0, int(np.floor(cv - reach_px)) - margin_px)
    v1 = min(h, int(np.ceil(cv + reach_px)) + margin_px + 1)
    return u0, u1, v0, v1


def subsample_offsets(ss: int) -> np.ndarray:
    """Centres of ``ss`` sub-samples across one pixel, relative to its centre (px)."""
    return (np.arange(ss) + 0.5) / ss - 0.5


def subsample_grid(u0: int, u1: int, v0: int, v1: int, ss: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Pixel positions (u, v), each (h·ss, w·ss) float64, of the ``ss²`` sub-samples of every
    pixel of the box ``[v0:v1, u0:u1]``."""
    off = subsample_offsets(ss)
    su = (np.arange(u0, u1)[:, None] + off).ravel()
    sv = (np.arange(v0, v1)[:, None] + off).ravel()
    return np.meshgrid(su, sv)


def crop_means(inside: np.ndarray, normals: np.ndarray, ss: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel of a sub-sampled crop: the covered fraction (h, w) and the mean unit normal
    (h, w, 3) of the covered sub-samples (``(0, 0, 1)`` where none is); float64.

    ``inside`` (h·ss, w·ss) bool; ``normals`` (h·ss, w·ss, 3), zero outside.
    """
    hh, ww = inside.shape[0] // ss, inside.shape[1] // ss
    cov = inside.reshape(hh, ss, ww, ss).mean(axis=(1, 3))
    nsum = normals.reshape(hh, ss, ww, ss, 3).sum(axis=(1, 3))
    norm = np.linalg.norm(nsum, axis=-1, keepdims=True)
    nmean = np.where(norm > 0, nsum / np.maximum(norm, 1e-300), np.array([0.0, 0.0, 1.0]))
    return cov, nmean


def make_sphere(center_px: tuple[float, float], radius_px: float, kind: str, *,
                size_px: tuple[int, int], mm_per_px: float, supersample: int,
                margin_px: int) -> SphereGeom:
    """Pre-compute a sphere's crop at ``supersample²`` sub-samples per pixel."""
    cu, cv = center_px
    u0, u1, v0, v1 = crop_bounds(cu, cv, radius_px, size_px, margin_px)
    ss = int(supersample)
    gu, gv = subsample_grid(u0, u1, v0, v1, ss)                         # (h·ss, w·ss)
    du, dv = (gu - cu) / radius_px, (gv - cv) / radius_px
    rho2 = du * du + dv * dv
    inside = rho2 < 1.0
    nz = np.sqrt(np.maximum(1.0 - rho2, 0.0))
    n = np.stack([du, -dv, nz], axis=-1) * inside[..., None]
    cov, nmean = crop_means(inside, n, ss)
    xc, yc = uv_to_xy(cu, cv, size_px, mm_per_px=mm_per_px)
    r_mm = radius_px * mm_per_px
    c_mm = np.array([float(xc), float(yc), r_mm])
    pts = c_mm + r_mm * nmean
    return SphereGeom((float(cu), float(cv)), float(radius_px), kind, c_mm, (u0, v0, u1, v1),
                      cov.astype(np.float32), nmean.astype(np.float32), pts.astype(np.float32))


def sphere_pixels(sph: SphereGeom, uu: np.ndarray, vv: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pixel-centre hits of a sphere (orthographic view) at pixel positions (uu, vv):
    (inside mask, surface points (..., 3) mm, unit normals (..., 3)), float64."""
    du = (uu - sph.center_px[0]) / sph.radius_px
    dv = (vv - sph.center_px[1]) / sph.radius_px
    inside = du * du + dv * dv < 1.0
    nz = np.sqrt(np.maximum(1 - du * du - dv * dv, 0))
    ns = np.stack([du, -dv, nz], axis=-1)
    return inside, sph.center_mm + sph.center_mm[2] * ns, ns


def mirror_normal(leds: Leds, i: int, centre_mm: np.ndarray, radius_mm: float, *,
                  eye_mm: np.ndarray | None = None, max_iter: int = 500
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The mirror normal of LED i's centre on a sphere and the direction to the LED there.

    ``h = normalize(l(p) + v(p))`` at ``p = c + r h``, iterated to convergence
    (|Δh| < 1e-14, at most ``max_iter`` steps) where the light (near LEDs) or the view (a
    pinhole at ``eye_mm``; None: orthographic, v = (0, 0, 1)) depends on the point.
    Returns (h, l) (3,) float64.
    """
    def toward(target, p):
        return (target - p) / np.linalg.norm(target - p)

    pos = leds.positions_mm[i] if leds.near else None
    ldir = leds.directions[i].copy()
    vdir = VIEW if eye_mm is None else toward(eye_mm, centre_mm)
    h = (ldir + vdir) / np.linalg.norm(ldir + vdir)
    if pos is None and eye_mm is None:
        return h, ldir
    for _ in range(max_iter):
        p = centre_mm + radius_mm * h
        if pos is not None:
            ldir = toward(pos, p)
        if eye_mm is not None:
            vdir = toward(eye_mm, p)
        h_new = (ldir + vdir) / np.linalg.norm(ldir + vdir)
        done = np.abs(h_new - h).max() < 1e-14
        h = h_new
        if done:
            break
    if pos is not None:
        ldir = toward(pos, centre_mm + radius_mm * h)
    return h, ldir


def mirror_point(sph: SphereGeom, leds: Leds, i: int, *, mm_per_px: float
                 ) -> tuple[tuple[float, float], np.ndarray, np.ndarray]:
    """Analytic mirror point of LED i's centre on a sphere (orthographic view).

    The mirror normal is the half vector ``h = normalize(l + v)`` (:func:`mirror_normal`).

    Returns
    -------
    (u, v) : pixel position of the mirror point, ``c + r (h_x, −h_y)``.
    direction : (3,) unit vector from the mirror point to the LED centre.
    normal : (3,) the mirror normal h.
    """
    h, ldir = mirror_normal(leds, i, sph.center_mm, sph.radius_px * mm_per_px, max_iter=200)
    u = sph.center_px[0] + sph.radius_px * h[0]
    v = sph.center_px[1] - sph.radius_px * h[1]
    return (float(u), float(v)), ldir, h


def pixel_kernel(x: np.ndarray, sigma_px: float) -> np.ndarray:
    """1-D Gaussian PSF (σ px) integrated over a unit pixel, at offsets x (px)."""
    if sigma_px <= 0:
        return ((x > -0.5) & (x <= 0.5)).astype(np.float64)
    s = sigma_px * np.sqrt(2.0)
    return 0.5 * (erf((x + 0.5) / s) - erf((x - 0.5) / s))


def _schlick(f0: np.ndarray, cos_t: np.ndarray) -> np.ndarray:
    return f0 + (1.0 - f0) * (1.0 - np.clip(cos_t, 0, 1))[..., None] ** 5


def led_half_angle(leds: Leds, i: int, centre_mm: np.ndarray) -> float:
    """Angular radius (rad) of LED i's disc seen from a sphere centred at ``centre_mm``
    (directional lights: from the nominal dome radius)."""
    a = leds.led_diameter_mm / 2
    dist = (float(np.linalg.norm(leds.positions_mm[i] - centre_mm)) if leds.near
            else leds.radius_mm)
    return np.arctan2(a, max(dist - a, a))


def led_hits(leds: Leds, i: int, refl: np.ndarray, half_angle: float, *,
             points_mm: np.ndarray | None = None) -> np.ndarray:
    """(S,) bool: which reflected rays ``refl`` (S, 3) see LED i's disc.

    Near lights: the ray from ``points_mm`` (S, 3) meets the disc (facing the dome centre);
    directional: the ray lies within ``half_angle`` of the LED direction.
    """
    if not leds.near:
        return refl @ leds.directions[i] >= np.cos(half_angle)
    a = leds.led_diameter_mm / 2
    pos = leds.positions_mm[i]
    axis = -pos / np.linalg.norm(pos)
    denom = refl @ axis
    t = ((pos - points_mm) @ axis) / np.where(np.abs(denom) > 1e-12, denom, np.nan)
    q = points_mm + t[:, None] * refl - pos
    return (t > 0) & (np.einsum("ij,ij->i", q, q) <= a * a)


def render_highlight(sph: SphereGeom, leds: Leds, i: int, *, mm_per_px: float,
                     supersample: int, psf_px: float, offset_px: tuple[float, float] = (0, 0)
                     ) -> tuple[np.ndarray, tuple[int, int]] | None:
    """The LED disc's mirror reflection, blurred and pixel-integrated.

    ``offset_px`` moves it by (du, dv) px exactly (frame drift), without resampling.

    Returns
    -------
    (patch, (u0, v0)) : float64 (h, w, 3) linear radiance to add to the frame at
        ``[v0:v0+h, u0:u0+w]`` (may reach outside the frame; the caller clips), or None
        when the LED is below the horizon.
    """
    if leds.directions[i][2] <= 0:
        return None
    (um, vm), _, _ = mirror_point(sph, leds, i, mm_per_px=mm_per_px)
    alpha = led_half_angle(leds, i, sph.center_mm)
    r = sph.radius_px
    spot = int(np.ceil(r * alpha * 1.2)) + 1
    ss = int(supersample)
    iu, iv = int(np.rint(um)), int(np.rint(vm))
    gu, gv = subsample_grid(iu - spot, iu + spot + 1, iv - spot, iv + spot + 1, ss)
    du = (gu - sph.center_px[0]) / r
    dv = (gv - sph.center_px[1]) / r
    rho2 = du * du + dv * dv
    keep = rho2 < 1.0
    du, dv, gu, gv = du[keep], dv[keep], gu[keep], gv[keep]
    nz = np.sqrt(1.0 - du * du - dv * dv)
    n = np.stack([du, -dv, nz], axis=-1)
    refl = 2.0 * nz[:, None] * n - VIEW                     # mirror of v about n
    p = sph.center_mm + (r * mm_per_px) * n if leds.near else None
    hit = led_hits(leds, i, refl, alpha, points_mm=p)
    if not hit.any():
        return None
    mat = sph.material
    weight = (_schlick(mat.f0_rgb, nz[hit]) * leds.radiance(i) * leds.rgb[i]) / (ss * ss)
    return splat(gu[hit], gv[hit], weight, psf_px, offset_px)


def splat(hu: np.ndarray, hv: np.ndarray, weight: np.ndarray, psf_px: float,
          offset_px: tuple[float, float] = (0, 0)) -> tuple[np.ndarray, tuple[int, int]]:
    """Sum sub-samples at (hu + du, hv + dv) with weights (S, 3) through PSF ⊛ pixel box.

    Returns the (h, w, 3) float64 patch and its top-left pixel (u0, v0).
    """
    hu = hu + float(offset_px[0])
    hv = hv + float(offset_px[1])
    margin = int(np.ceil(4 * psf_px)) + 1
    pu = np.arange(int(np.floor(hu.min())) - margin, int(np.ceil(hu.max())) + margin + 1)
    pv = np.arange(int(np.floor(hv.min())) - margin, int(np.ceil(hv.max())) + margin + 1)
    ku = pixel_kernel(pu[:, None] - hu[None, :], psf_px)    # (w, S)
    kv = pixel_kernel(pv[:, None] - hv[None, :], psf_px)    # (h, S)
    patch = np.einsum("hs,ws,sc->hwc", kv, ku, weight, optimize=True)
    return patch, (int(pu[0]), int(pv[0]))


def shade_body(sph: SphereGeom, leds: Leds, i: int, ambient: float) -> np.ndarray:
    """Diffuse shading of a sphere crop: premultiplied radiance (h, w, 3) float32."""
    mat = sph.material
    ldir, k = light_at(leds, i, sph.points_mm)
    ndl = np.einsum("...k,...k->...", sph.normals, ldir.astype(np.float32))
    diff = (k * np.maximum(ndl, 0))[..., None] * leds.rgb[i].astype(np.float32)
    body = (diff + np.float32(ambient)) * mat.diffuse_rgb.astype(np.float32)
    return body * sph.coverage[..., None]


def reflect_plane(sph: SphereGeom, plane: np.ndarray, *, size_px: tuple[int, int],
                  mm_per_px: float, eye_mm: np.ndarray | None = None) -> np.ndarray:
    """The base plane mirrored by the sphere, premultiplied by coverage.

    A view ray reflected at normal n leaves along ``r = 2 (n·v) n − v`` (``v`` the unit
    vector to the camera: ``(0, 0, 1)`` for the orthographic view, towards ``eye_mm`` for a
    pinhole); where it points down it meets the plane z = 0, whose radiance is read from
    ``plane`` (the frame before the spheres are painted, bilinear, edges replicated; a point
    of z = 0 has the same pixel in both cameras), and weighted by Schlick's Fresnel term of
    ``n·v``, which tends to 1 at the silhouette. Rays that point up see the dark dome (the
    LEDs are the highlights, rendered apart).

    Returns
    -------
    (h, w, 3) float32 linear radiance over the sphere's crop.
    """
    n = sph.normals.astype(np.float64)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    if eye_mm is None:
        v = np.zeros_like(n)
        v[..., 2] = 1.0
    else:
        v = np.asarray(eye_mm, np.float64) - sph.points_mm.astype(np.float64)
        v /= np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)
    ndv = np.clip(np.einsum("...k,...k->...", n, v), 0.0, 1.0)
    refl = 2.0 * ndv[..., None] * n - v
    down = (refl[..., 2] < -1e-6) & (length[..., 0] > 0)
    out = np.zeros(n.shape[:2] + (3,), np.float32)
    if not down.any():
        return out
    r = refl[down]
    p = sph.points_mm[down].astype(np.float64)
    t = -p[:, 2] / r[:, 2]
    hx, hy = p[:, 0] + t * r[:, 0], p[:, 1] + t * r[:, 1]
    hu, hv = xy_to_uv(hx, hy, size_px, mm_per_px=mm_per_px)
    rad = np.stack([cv2.remap(plane[..., c], hu.astype(np.float32)[:, None],
                              hv.astype(np.float32)[:, None], cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REPLICATE)[:, 0] for c in range(3)], -1)
    f = _schlick(sph.material.f0_rgb, ndv[down])
    out[down] = (f * rad).astype(np.float32)
    return out * sph.coverage[..., None]
