"""A sphere under a pinhole camera, from its rim: the cone of rays that graze it.

Off the optical axis the rim is an ellipse elongated radially (by about 1/cos of the
off-axis angle), and a circle fitted to it gives neither the sphere's direction nor its
angular size (CALIBRATION.md §1d). Every rim ray makes the same angle α with the ray to the
sphere's centre, so the cone's axis and α are fitted to the rim rays directly, robustly;
near the axis this is the circle fit again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from calibration.circle import radial_edge_points
from calibration.reflection import pixel_rays
from calibration.rim_profile import fresnel_shifted_points, rim_model
from calibration.scan import StackScan, registered_view
from calibration.spheres import Sphere, crop_box, prefer_silhouette, rim_images
from rtiacq.core.geometry import image_centre_px


@dataclass(frozen=True)
class SphereCone:
    """``axis_px``: where the ray to the sphere's centre meets the image; ``half_angle_rad``:
    the sphere's angular radius; ``rms_px``: the rim rays' spread about the cone (px)."""

    axis_px: tuple[float, float]
    half_angle_rad: float
    rms_px: float


def fit_cone(points_px: np.ndarray, size_px: tuple[int, int], f_px: float,
             start_px: tuple[float, float], start_radius_px: float) -> SphereCone:
    """The cone through the rim points' rays (Huber loss, scale 0.5 px)."""
    pp = image_centre_px(size_px)
    rays = pixel_rays(points_px[:, 0], points_px[:, 1], pp, f_px)

    def resid(x):
        w = pixel_rays(x[0], x[1], pp, f_px)
        return (np.arccos(np.clip(rays @ w, -1.0, 1.0)) - x[2]) * f_px

    off = np.hypot(start_px[0] - pp[0], start_px[1] - pp[1])
    x0 = [start_px[0], start_px[1], np.arctan2(start_radius_px, np.hypot(f_px, off))]
    sol = least_squares(resid, x0, loss="huber", f_scale=0.5, x_scale=[1.0, 1.0, 1.0 / f_px])
    r = resid(sol.x)
    good = np.abs(r) <= 3 * (1.4826 * np.median(np.abs(r)) + 1e-9)
    return SphereCone((float(sol.x[0]), float(sol.x[1])), float(sol.x[2]),
                      float(np.sqrt(np.mean(r[good] ** 2))))


def rim_radii_on_rays(cone: SphereCone, from_px, angles_rad: np.ndarray,
                      size_px: tuple[int, int], f_px: float, max_px: float) -> np.ndarray:
    """Where rays in the image from ``from_px`` (inside the rim) at ``angles_rad`` cross the
    cone's rim: (n,) distances in px (NaN where the rim lies beyond ``max_px``)."""
    pp = image_centre_px(size_px)
    w = pixel_rays(cone.axis_px[0], cone.axis_px[1], pp, f_px)
    cu, cv = np.cos(angles_rad), np.sin(angles_rad)

    def outside(rho):
        rays = pixel_rays(from_px[0] + cu * rho, from_px[1] + cv * rho, pp, f_px)
        return np.arccos(np.clip(rays @ w, -1.0, 1.0)) > cone.half_angle_rad

    lo, hi = np.zeros(len(angles_rad)), np.full(len(angles_rad), float(max_px))
    found = outside(hi)
    for _ in range(40):      # bisection to ~1e-12 of max_px
        mid = 0.5 * (lo + hi)
        out = outside(mid)
        hi, lo = np.where(out, mid, hi), np.where(out, lo, mid)
    return np.where(found, 0.5 * (lo + hi), np.nan)


def cone_outline_px(cone: SphereCone, sphere: Sphere, size_px: tuple[int, int], f_px: float,
                    n: int = 360) -> np.ndarray | None:
    """The cone's rim as distances (px) from the circle's centre at ``n`` even angles from
    +u (towards +v); None where a ray misses it (the circle's centre is not inside)."""
    ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    radii = rim_radii_on_rays(cone, sphere.center_px, ang, size_px, f_px,
                              3.0 * sphere.radius_px)
    return radii if np.isfinite(radii).all() else None


# searches near the rim each cone predicts, ±15 % of the radius, before the last one (±4 %):
# a 24 mm lens's corner sphere (rim elongated 1.4×) settles in four
_MAX_FOLLOW = 8


def _cone_on(img: np.ndarray, excl, c, sphere: Sphere, origin, search: float,
             size_px: tuple[int, int], f_px: float, n_rays: int) -> SphereCone | None:
    """The cone from one rim image: rays from the circle's centre searched ±``search`` of
    the radius, then again near the rim each cone predicts (±15 %) until the cone settles,
    and a last time ±4 %, so that a strongly elongated rim (a wide lens's corner) is
    followed past the first search. For a sphere whose circle was fitted through a Fresnel
    ramp, the rim is moved out by that model's one offset where this image's rim is one
    (:func:`~calibration.rim_profile.fresnel_shifted_points`)."""
    r = sphere.radius_px
    pts, _strength = radial_edge_points(img, c, r, n_rays=n_rays, search=search,
                                        exclude=excl)
    if len(pts) < n_rays // 2:
        return None
    cone = fit_cone(pts + origin, size_px, f_px, sphere.center_px, r)
    ang = np.linspace(0.0, 2 * np.pi, n_rays, endpoint=False)

    def near_rim(cone: SphereCone, window: float):
        pred = rim_radii_on_rays(cone, np.asarray(c) + origin, ang, size_px, f_px, 3.0 * r)
        ok = np.isfinite(pred)
        found, _strength = radial_edge_points(img, c, r, search=window, exclude=excl,
                                              angles_rad=ang[ok], ray_radii_px=pred[ok])
        return found if len(found) >= n_rays // 2 else None

    for _ in range(_MAX_FOLLOW):
        found = near_rim(cone, 0.15)
        if found is None:
            break
        pts, last = found, cone
        cone = fit_cone(pts + origin, size_px, f_px, cone.axis_px, r)
        moved = np.hypot(cone.axis_px[0] - last.axis_px[0], cone.axis_px[1] - last.axis_px[1])
        if moved < 0.05 and abs(cone.half_angle_rad - last.half_angle_rad) * f_px < 0.05:
            break
    found = near_rim(cone, 0.04)
    if found is not None:
        pts = found
        cone = fit_cone(pts + origin, size_px, f_px, cone.axis_px, r)
    if sphere.rim == "fresnel" and rim_model(img, c, r, exclude=excl).model == "fresnel":
        pts = fresnel_shifted_points(img, c, r, pts, exclude=excl)
        if pts is None:
            return None
        cone = fit_cone(pts + origin, size_px, f_px, cone.axis_px, r)
    return cone


def sphere_cone(scan: StackScan, sphere: Sphere, f_px: float, *,
                n_rays: int = 360) -> SphereCone | None:
    """The cone of ``sphere`` from its rim in the images of
    :func:`calibration.spheres.rim_images`, chosen as the circle is (rays from the fitted
    circle's centre, searched first only as far as the elongation expected at the sphere's
    off-axis angle, plus 5 %: the cast shadow and the highlights lie beyond; then near the
    rim each cone predicts)."""
    pp = image_centre_px(scan.size_px)
    off = np.hypot(sphere.center_px[0] - pp[0], sphere.center_px[1] - pp[1])
    search = min(0.3, 0.05 + 1.5 * (np.hypot(1.0, off / f_px) - 1.0))
    box = crop_box(sphere.center_px, sphere.radius_px * (1.0 + search), scan.size_px)
    origin = np.array([box[0], box[1]], np.float64)
    c = (sphere.center_px[0] - box[0], sphere.center_px[1] - box[1])
    cones = [_cone_on(img, excl, c, sphere, origin, search, scan.size_px, f_px, n_rays)
             for img, excl in zip(*rim_images(scan, box, sphere.center_px, sphere.radius_px,
                                                   quantile=sphere.silhouette_quantile,
                                                   unclipped=sphere.unclipped),
                                  strict=True)]
    return prefer_silhouette(*cones)  # as the circle fit chooses


def sphere_cones(scan: StackScan, spheres: list[Sphere], f_px: float | None, *,
                 cache: dict | None = None, shifts_px: np.ndarray | None = None):
    """Each sphere's rim cone when the camera is a pinhole; None for the orthographic
    camera (and in the list for a sphere whose rim cannot be fitted). ``shifts_px``: the
    drift in use, (N, 2), or each sphere's own, (S, N, 2); the rims are read on the stack
    registered by it, since a drifting stack's statistics smear them (sweep scene 2_30,
    45 px spheres drifting 3 px under a 35 mm lens: half-angles 5 % large, lights 2.8–5.3°
    off; registered, 0.5–0.8°). ``cache`` keeps the cones by circle, silhouette and shifts,
    so that a sphere that did not move is not fitted again."""
    if f_px is None:
        return None
    cache = {} if cache is None else cache
    per = [None] * len(spheres) if shifts_px is None else (
        list(shifts_px) if np.ndim(shifts_px) == 3 else [shifts_px] * len(spheres))
    out = []
    for s, sh in zip(spheres, per, strict=True):
        sh = None if sh is None or not np.any(sh) else np.asarray(sh, np.float64)
        key = (tuple(s.center_px), float(s.radius_px), s.rim, s.silhouette_quantile, s.unclipped,
               None if sh is None else np.round(sh, 4).tobytes())  # what the cone is read from
        if key not in cache:
            seen = scan if sh is None else registered_view(scan, sh, with_reduced=False)
            cache[key] = sphere_cone(seen, s, f_px)
        out.append(cache[key])
    return out


def sphere_outlines(scan: StackScan, spheres: list[Sphere], f_px: float | None, *,
                    cache: dict | None = None, n: int = 360,
                    shifts_px: np.ndarray | None = None) -> list[np.ndarray | None]:
    """Each sphere's rim as :func:`cone_outline_px` (``n`` angles) of its cone
    (:func:`sphere_cones`, ``cache`` its cache, ``shifts_px`` the drift in use); None for
    every sphere with the orthographic camera, and for one whose cone cannot be fitted."""
    cones = sphere_cones(scan, spheres, f_px, cache=cache, shifts_px=shifts_px)
    if cones is None:
        return [None] * len(spheres)
    return [None if cone is None else cone_outline_px(cone, s, scan.size_px, f_px, n=n)
            for cone, s in zip(cones, spheres, strict=True)]
