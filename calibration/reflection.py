"""Mirror reflection on a sphere: highlight position → light direction (CALIBRATION.md §1c–§1e).

Pixel coordinates are ``(u, v)`` with v down; directions are unit vectors x right, y up,
z toward the camera. All maths in float64.
"""

from __future__ import annotations

import numpy as np

from rtiacq.core.geometry import image_centre_px, normalize


def _normalised_offsets(center_px, radius_px: float, highlights_px) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(highlights_px, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(center_px, dtype=np.float64)
    x = (h[:, 0] - c[0]) / float(radius_px)
    y = -(h[:, 1] - c[1]) / float(radius_px)
    return x, y


def sphere_normals(center_px, radius_px: float, highlights_px) -> np.ndarray:
    """Sphere normals at image points, orthographic view.

    Parameters
    ----------
    center_px : (2,) sphere centre (u, v) in pixels.
    radius_px : sphere radius in pixels.
    highlights_px : (N, 2) image points (u, v); points outside the disc are clamped to the rim.

    Returns
    -------
    (N, 3) float64 unit normals (x right, y up, z toward the camera).
    """
    x, y = _normalised_offsets(center_px, radius_px, highlights_px)
    rho2 = x * x + y * y
    scale = np.where(rho2 > 1.0, 1.0 / np.sqrt(np.maximum(rho2, 1e-300)), 1.0)
    x, y = x * scale, y * scale
    z = np.sqrt(np.clip(1.0 - x * x - y * y, 0.0, 1.0))
    return np.stack([x, y, z], axis=-1)


def directions_orthographic(center_px, radius_px: float, highlights_px) -> np.ndarray:
    """Light directions from highlight positions, orthographic camera (§1c).

    ``l = 2 (n·v) n − v`` with ``v = (0, 0, 1)``.

    Returns
    -------
    (N, 3) float64 unit vectors.
    """
    n = sphere_normals(center_px, radius_px, highlights_px)
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    return np.stack([2 * z * x, 2 * z * y, 2 * z * z - 1.0], axis=-1)


def highlights_from_directions(center_px, radius_px: float, directions) -> np.ndarray:
    """Inverse of :func:`directions_orthographic`: where a light's highlight falls.

    Returns
    -------
    (N, 2) float64 pixel positions (u, v).
    """
    d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    n = d + np.array([0.0, 0.0, 1.0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    c = np.asarray(center_px, dtype=np.float64)
    return np.stack([c[0] + radius_px * n[:, 0], c[1] - radius_px * n[:, 1]], axis=-1)


def direction_jacobian_px(center_px, radius_px: float, highlights_px) -> np.ndarray:
    """Jacobian of the light direction with respect to the highlight pixel position.

    Returns
    -------
    (N, 3, 2) float64: ``∂l/∂u``, ``∂l/∂v`` (per pixel). The centre error enters with the
    opposite sign.
    """
    n = sphere_normals(center_px, radius_px, highlights_px)
    x, y = n[:, 0], n[:, 1]
    z = np.maximum(n[:, 2], 1e-3)
    dx = np.stack([2 * z - 2 * x * x / z, -2 * x * y / z, -4 * x], axis=-1)
    dy = np.stack([-2 * x * y / z, 2 * z - 2 * y * y / z, -4 * y], axis=-1)
    return np.stack([dx / radius_px, -dy / radius_px], axis=-1)


def direction_uncertainty_deg(center_px, radius_px: float, highlights_px, *,
                              highlight_sigma_px, center_sigma_px: float = 0.0,
                              radius_sigma_px: float = 0.0) -> np.ndarray:
    """One-sigma angular uncertainty of each light direction (§1e), in degrees.

    Parameters
    ----------
    highlight_sigma_px : scalar or (N,) isotropic standard error of each highlight centre.
    center_sigma_px : isotropic standard error of the fitted sphere centre.
    radius_sigma_px : standard error of the fitted radius.

    Returns
    -------
    (N,) float64 degrees: ``sqrt(trace Σ_l)`` converted to an angle.
    """
    h = np.asarray(highlights_px, dtype=np.float64).reshape(-1, 2)
    jac = direction_jacobian_px(center_px, radius_px, h)
    s2 = np.broadcast_to(np.asarray(highlight_sigma_px, dtype=np.float64) ** 2, (h.shape[0],))
    var = (s2 + center_sigma_px ** 2) * np.einsum("nij,nij->n", jac, jac)
    # radius: highlight offset scales as 1/r → dl = J · (−offset/r) δr
    off = h - np.asarray(center_px, dtype=np.float64)
    dl_dr = np.einsum("nij,nj->ni", jac, -off / radius_px)
    var = var + radius_sigma_px ** 2 * np.einsum("ni,ni->n", dl_dr, dl_dr)
    return np.degrees(np.sqrt(var))


def focal_px_from_mm(focal_mm: float, sensor_width_mm: float, width_px: int) -> float:
    """Focal length in pixels: ``f_px = f_mm · W / w_sensor`` (§1d)."""
    return float(focal_mm) * float(width_px) / float(sensor_width_mm)


def pixel_rays(u, v, principal_px, f_px: float) -> np.ndarray:
    """Unit rays (..., 3) of pixels (u, v) for a pinhole at the origin looking along −z."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    d = np.stack([(u - principal_px[0]) / f_px, -(v - principal_px[1]) / f_px,
                  -np.ones_like(u)], axis=-1)
    return normalize(d)


def directions_perspective(center_px, radius_px: float, highlights_px, *,
                           size_px: tuple[int, int], f_px: float,
                           half_angle_rad: float | None = None) -> np.ndarray:
    """Light directions from highlights with a pinhole camera (§1d).

    The camera looks along −z from the origin; pixel rays are
    ``normalize((u − c_u)/f, −(v − c_v)/f, −1)``. The sphere (radius 1) is placed on the ray
    through the fitted centre at distance ``1/sin α``, α the half-angle subtended by the rim
    across the radial direction; each highlight ray is intersected with it (nearer root), the
    view vector reflected about the normal. Reduces to :func:`directions_orthographic` as
    ``f_px → ∞``. With ``half_angle_rad`` (a cone fitted to the rim,
    :mod:`calibration.silhouette`) ``center_px`` is where the ray to the sphere's centre
    meets the image and α is given.

    Returns
    -------
    (N, 3) float64 unit vectors (x right, y up, z toward the camera).
    """
    pp = image_centre_px(size_px)
    cu, cv = float(center_px[0]), float(center_px[1])
    radial = np.array([cu - pp[0], cv - pp[1]])
    nr = np.linalg.norm(radial)
    if half_angle_rad is None:  # from the rim's ends across the radial direction
        t = np.array([-radial[1], radial[0]]) / nr if nr > 1e-9 else np.array([1.0, 0.0])
        a = pixel_rays(cu + radius_px * t[0], cv + radius_px * t[1], pp, f_px)
        b = pixel_rays(cu - radius_px * t[0], cv - radius_px * t[1], pp, f_px)
        half = 0.5 * np.arccos(np.clip(float(a @ b), -1.0, 1.0))
    else:
        half = float(half_angle_rad)
    wdir = pixel_rays(cu, cv, pp, f_px)
    centre = wdir / np.sin(half)
    hl = np.asarray(highlights_px, dtype=np.float64).reshape(-1, 2)
    d = pixel_rays(hl[:, 0], hl[:, 1], pp, f_px)
    dc = d @ centre
    # stable forms: disc = 1 − |d × C|², nearer root t = (|C|² − 1) / (d·C + √disc)
    cross = np.cross(d, centre[None, :])
    disc = 1.0 - np.sum(cross * cross, axis=1)
    tt = (centre @ centre - 1.0) / (dc + np.sqrt(np.clip(disc, 0.0, None)))
    p = tt[:, None] * d
    n = p - centre
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    view = -d
    lt = 2.0 * np.sum(n * view, axis=1, keepdims=True) * n - view
    return lt / np.linalg.norm(lt, axis=1, keepdims=True)
