"""The optional perspective camera (``--perspective FOCAL_MM``): rays, surface, spheres.

A pinhole at height ``D`` above the image centre looks straight down; ``D`` is chosen so
that the base plane is imaged at ``mm_per_px`` (``D = f · W · mm_per_px / sensor_mm``), so a
base-plane point appears exactly where the orthographic camera shows it and only raised
points move outward (by ``z / (D − z)`` of their distance from the centre). Each pixel's
ray is intersected with the analytic relief; spheres by ray–sphere intersection; the
mirror point satisfies ``h = normalize(l(P) + v(P))`` with both the light and the view
depending on the point, iterated to convergence.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rtiacq.core.geometry import uv_to_xy, xy_to_uv
from simulators.scene import heightfield
from simulators.scene.lights import Leds
from simulators.scene.spheres import (
    SphereGeom,
    _schlick,
    crop_bounds,
    crop_means,
    led_half_angle,
    led_hits,
    mirror_normal,
    splat,
    subsample_grid,
)


@dataclass(frozen=True)
class Pinhole:
    """The camera: ``distance_mm`` above the scene origin, ``focal_px`` in pixels."""

    focal_mm: float
    sensor_mm: float
    distance_mm: float
    focal_px: float
    size_px: tuple[int, int]
    mm_per_px: float

    @property
    def origin(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.distance_mm])

    def rays(self, u, v) -> np.ndarray:
        """Unit ray directions (..., 3) through pixel positions (u, v), toward the scene."""
        x, y = uv_to_xy(u, v, self.size_px, mm_per_px=self.mm_per_px)
        d = np.stack([x, y, np.full_like(x, -self.distance_mm)], axis=-1)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(self, p: np.ndarray) -> np.ndarray:
        """Pixel (u, v) (..., 2) of scene points p (..., 3) mm."""
        p = np.asarray(p, np.float64)
        s = self.distance_mm / (self.distance_mm - p[..., 2])
        return np.stack(xy_to_uv(p[..., 0] * s, p[..., 1] * s, self.size_px,
                                 mm_per_px=self.mm_per_px), axis=-1)


def make_pinhole(focal_mm: float, sensor_mm: float, size_px: tuple[int, int],
                 mm_per_px: float) -> Pinhole:
    w = size_px[0]
    return Pinhole(focal_mm, sensor_mm, focal_mm * w * mm_per_px / sensor_mm,
                   focal_mm / sensor_mm * w, tuple(size_px), mm_per_px)


def surface(cam: Pinhole, relief: heightfield.Relief, height_grid_mm: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where each pixel's ray meets the relief.

    Returns
    -------
    points_mm (H, W, 3), normals (H, W, 3), view (H, W, 3) unit vectors toward the camera,
    base_uv (H, W, 2) float32 — the surface point's position on the orthographic base grid.
    """
    w, h = cam.size_px
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    cu, cv = (w - 1) / 2, (h - 1) / 2
    dd = cam.distance_mm
    t = np.ones_like(uu)        # fraction of the way from the camera to the base-plane point
    hg = np.ascontiguousarray(height_grid_mm, np.float32)
    for _ in range(30):         # fixed point t = 1 − h(t·X0) / D (contraction: slope·r/D)
        bu = (cu + t * (uu - cu)).astype(np.float32)
        bv = (cv + t * (vv - cv)).astype(np.float32)
        hz = cv2.remap(hg, bu, bv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                       borderValue=0).astype(np.float64)
        t_new = 1.0 - hz / dd
        done = np.abs(t_new - t).max() < 1e-9
        t = t_new
        if done:
            break
    # refine on the analytic relief where it is not flat, until the point is on the ray
    act = np.flatnonzero(np.abs(hz) > 0)
    tf, uf, vf = t.ravel(), uu.ravel(), vv.ravel()
    for _ in range(40):
        if act.size == 0:
            break
        ta = tf[act]
        ha = heightfield.height_and_gradient(relief, cu + ta * (uf[act] - cu),
                                             cv + ta * (vf[act] - cv), size_px=cam.size_px,
                                             mm_per_px=cam.mm_per_px)[0]
        tn = 1.0 - ha / dd
        moved = np.abs(tn - ta) * np.hypot(uf[act] - cu, vf[act] - cv)   # px along the ray
        tf[act] = tn
        act = act[moved > 1e-7]
    if act.size:   # steep walls (fixed point does not contract): first hit by marching
        tf[act] = _first_hit(relief, cam, uf[act], vf[act], float(hg.min()), float(hg.max()))
    t = tf.reshape(t.shape)
    bu, bv = cu + t * (uu - cu), cv + t * (vv - cv)
    hmm, gx, gy = heightfield.height_and_gradient(relief, bu, bv, size_px=cam.size_px,
                                                  mm_per_px=cam.mm_per_px)
    x, y = uv_to_xy(bu, bv, cam.size_px, mm_per_px=cam.mm_per_px)
    pts = np.stack([x, y, hmm], axis=-1)
    n = heightfield.normals_from_gradient(gx, gy)
    view = cam.origin - pts
    view /= np.linalg.norm(view, axis=-1, keepdims=True)
    return (pts.astype(np.float32), n.astype(np.float32), view.astype(np.float32),
            np.stack([bu, bv], axis=-1).astype(np.float32))


def _first_hit(relief: heightfield.Relief, cam: Pinhole, u: np.ndarray, v: np.ndarray,
               h_min: float, h_max: float) -> np.ndarray:
    """Ray fraction t of the first relief hit, marching down from the top then bisecting."""
    w, h = cam.size_px
    cu, cv = (w - 1) / 2, (h - 1) / 2
    dd = cam.distance_mm
    r = np.hypot(u - cu, v - cv)
    t0, t1 = 1 - h_max / dd, 1 - h_min / dd
    n = int(np.ceil((t1 - t0) * r.max() / 0.05)) + 2          # ≤ 0.05 px per step
    ts = np.linspace(t0, t1, n)

    def gap(t):   # ray height minus relief height; < 0 once the ray is inside
        hh = heightfield.height_and_gradient(relief, cu + t * (u - cu), cv + t * (v - cv),
                                             size_px=cam.size_px, mm_per_px=cam.mm_per_px)[0]
        return dd * (1 - t) - hh

    g = gap(ts[:, None] + 0 * u[None, :])
    first = np.argmax(g <= 0, axis=0)
    lo, hi = ts[np.maximum(first - 1, 0)], ts[first]
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        inside = gap(mid) <= 0
        hi = np.where(inside, mid, hi)
        lo = np.where(inside, lo, mid)
    return 0.5 * (lo + hi)


def _hit_sphere(origin: np.ndarray, dirs: np.ndarray, c: np.ndarray, r: float):
    """Nearest ray–sphere hit: (hit mask, points (..., 3))."""
    oc = origin - c
    b = dirs @ oc
    disc = b * b - (oc @ oc - r * r)
    s = -b - np.sqrt(np.maximum(disc, 0))
    return disc > 0, origin + s[..., None] * dirs


def sphere_centre_mm(cam: Pinhole, centre_px: tuple[float, float], r_mm: float) -> np.ndarray:
    """3D centre of a sphere on the base plane whose centre projects to ``centre_px``."""
    x, y = uv_to_xy(centre_px[0], centre_px[1], cam.size_px, mm_per_px=cam.mm_per_px)
    k = (cam.distance_mm - r_mm) / cam.distance_mm
    return np.array([float(x) * k, float(y) * k, r_mm])


def make_sphere(cam: Pinhole, centre_px: tuple[float, float], radius_px: float, kind: str, *,
                supersample: int, margin_px: int) -> SphereGeom:
    """A sphere's crop seen through the pinhole (``radius_px``: its apparent radius)."""
    r_mm = radius_px * cam.mm_per_px
    c = sphere_centre_mm(cam, centre_px, r_mm)
    dist = np.linalg.norm(cam.origin - c)
    app_px = cam.focal_px * np.tan(np.arcsin(r_mm / dist))
    cu, cv = cam.project(c)
    u0, u1, v0, v1 = crop_bounds(cu, cv, app_px * 1.3 + 2, cam.size_px, margin_px)
    ss = int(supersample)
    gu, gv = subsample_grid(u0, u1, v0, v1, ss)
    hit, p = _hit_sphere(cam.origin, cam.rays(gu, gv), c, r_mm)
    n = (p - c) / r_mm * hit[..., None]
    cov, nmean = crop_means(hit, n, ss)
    pts = c + r_mm * nmean
    return SphereGeom((float(cu), float(cv)), float(app_px), kind, c, (u0, v0, u1, v1),
                      cov.astype(np.float32), nmean.astype(np.float32), pts.astype(np.float32))


def sphere_pixels(cam: Pinhole, s: SphereGeom, uu: np.ndarray, vv: np.ndarray):
    """Pixel-centre hits of a sphere: (inside mask, points (..., 3), normals (..., 3))."""
    r_mm = float(s.center_mm[2])
    hit, p = _hit_sphere(cam.origin, cam.rays(uu, vv), s.center_mm, r_mm)
    return hit, p, (p - s.center_mm) / r_mm


def mirror_point(cam: Pinhole, s: SphereGeom, leds: Leds, i: int):
    """Mirror point of LED i's centre: ((u, v), direction to the LED, normal)."""
    r_mm = float(s.center_mm[2])
    h, ldir = mirror_normal(leds, i, s.center_mm, r_mm, eye_mm=cam.origin)
    uv = cam.project(s.center_mm + r_mm * h)
    return (float(uv[0]), float(uv[1])), ldir, h


def render_highlight(cam: Pinhole, s: SphereGeom, leds: Leds, i: int, *, supersample: int,
                     psf_px: float, offset_px: tuple[float, float] = (0, 0)):
    """As :func:`simulators.scene.spheres.render_highlight`, through the pinhole."""
    if leds.directions[i][2] <= 0:
        return None
    (um, vm), _, _ = mirror_point(cam, s, leds, i)
    alpha = led_half_angle(leds, i, s.center_mm)
    spot = int(np.ceil(s.radius_px * alpha * 1.5)) + 1
    ss = int(supersample)
    iu, iv = int(np.rint(um)), int(np.rint(vm))
    gu, gv = subsample_grid(iu - spot, iu + spot + 1, iv - spot, iv + spot + 1, ss)
    dirs = cam.rays(gu, gv)
    r_mm = float(s.center_mm[2])
    hit, p = _hit_sphere(cam.origin, dirs, s.center_mm, r_mm)
    dirs, p, gu, gv = dirs[hit], p[hit], gu[hit], gv[hit]
    n = (p - s.center_mm) / r_mm
    cos_in = -np.einsum("ij,ij->i", dirs, n)
    refl = dirs + 2.0 * cos_in[:, None] * n
    lit = led_hits(leds, i, refl, alpha, points_mm=p)
    if not lit.any():
        return None
    weight = (_schlick(s.material.f0_rgb, cos_in[lit]) * leds.radiance(i) * leds.rgb[i]
              / (ss * ss))
    return splat(gu[lit], gv[lit], weight, psf_px, offset_px)
