"""Intensity factors of the irradiance model: near-light falloff, vignetting, dark frames.

The model (INTERFACES.md §2): frame i records ``I_i(p) = k_i(p) · (albedo · n·l_i(p) + …)``
with ``k_i(p) = gain_i · emission_i(α) · (R / d_i(p))² · V(p)``. This module has the known
parts of ``k_i`` (from 3D light positions and the lens), dark/ambient subtraction and the
normalisation of INTERFACES.md §3 (median 1 over the frames at the image centre); the fitted
flat field is in :mod:`calibration.flatfield`. Everything is in linear light.

Scene axes as everywhere: origin at the image centre on the base plane, x right, y up, z
toward the camera; positions in mm (or any one unit for all of them).
"""

from __future__ import annotations

import numpy as np

from rtiacq.core.geometry import uv_to_xy
from rtiacq.core.stack_corrections import subtract_dark  # the one copy, shared with readers

__all__ = [
    "emission_factors",
    "grid_points_mm",
    "inverse_square_factors",
    "normalise_intensity",
    "subtract_dark",
    "vignetting_cos4",
]


def grid_points_mm(grid_u: np.ndarray, grid_v: np.ndarray, size_px: tuple[int, int], *,
                   mm_per_px: float = 1.0) -> np.ndarray:
    """Scene points on the base plane under pixel grid nodes.

    Parameters
    ----------
    grid_u : (Gu,) float, grid_v : (Gv,) float
        Pixel coordinates of the nodes (u right, v down).
    size_px : (W, H)
    mm_per_px : float
        Scale on the base plane (1 gives pixels).

    Returns
    -------
    (Gv, Gu, 3) float64
        ``(x, y, 0)`` per node.
    """
    uu, vv = np.meshgrid(np.asarray(grid_u, np.float64), np.asarray(grid_v, np.float64))
    x, y = uv_to_xy(uu, vv, size_px, mm_per_px=mm_per_px)
    return np.stack([x, y, np.zeros_like(x)], axis=-1)


def inverse_square_factors(positions_mm: np.ndarray, grid_points_mm: np.ndarray,
                           radius_mm: float) -> np.ndarray:
    """``(R / d)²`` from each light to each point.

    Parameters
    ----------
    positions_mm : (N, 3) float
        Light positions (scene axes).
    grid_points_mm : (..., 3) float
        Scene points, e.g. from :func:`grid_points_mm`.
    radius_mm : float
        Reference distance ``R`` (the dome radius).

    Returns
    -------
    (N, ...) float64
    """
    p = np.asarray(positions_mm, np.float64).reshape(-1, 3)
    q = np.asarray(grid_points_mm, np.float64)
    d = p.reshape((len(p),) + (1,) * (q.ndim - 1) + (3,)) - q[None]
    d2 = np.einsum("...k,...k->...", d, d)
    return float(radius_mm) ** 2 / np.maximum(d2, 1e-300)


def emission_factors(positions_mm: np.ndarray, points_mm: np.ndarray, *,
                     exponent: float = 1.0,
                     axis_target_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """LED emission ``cos^m α``: α between the LED's axis and the ray to the point.

    Each LED's axis points from the LED to ``axis_target_mm`` (the dome centre).

    Returns
    -------
    (N, ...) float64 in [0, 1]
    """
    p = np.asarray(positions_mm, np.float64).reshape(-1, 3)
    q = np.asarray(points_mm, np.float64)
    axis = np.asarray(axis_target_mm, np.float64)[None] - p
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    shape = (len(p),) + (1,) * (q.ndim - 1) + (3,)
    ray = q[None] - p.reshape(shape)
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    cos_a = np.maximum(np.einsum("...k,...k->...", ray, axis.reshape(shape)), 0.0)
    return cos_a ** float(exponent)


def light_z_components(positions_mm: np.ndarray, points_mm: np.ndarray) -> np.ndarray:
    """``l_z`` of the unit direction from each point to each light, (N, ...) float64."""
    p = np.asarray(positions_mm, np.float64).reshape(-1, 3)
    q = np.asarray(points_mm, np.float64)
    d = p.reshape((len(p),) + (1,) * (q.ndim - 1) + (3,)) - q[None]
    return d[..., 2] / np.linalg.norm(d, axis=-1)


def vignetting_cos4(u: np.ndarray, v: np.ndarray, size_px: tuple[int, int], *,
                    focal_px: float | None) -> np.ndarray:
    """Natural vignetting ``cos⁴ θ = 1 / (1 + r² / f²)²``, 1 at the image centre.

    Parameters
    ----------
    u, v : arrays of pixel coordinates (broadcast together)
    size_px : (W, H)
    focal_px : float or None
        Focal length in pixels (``focal_mm / sensor_width_mm · W``); None gives 1.

    Returns
    -------
    float64 array, values in (0, 1]
    """
    if focal_px is None:
        return np.ones(np.broadcast(np.asarray(u), np.asarray(v)).shape)
    w, h = size_px
    r2 = ((np.asarray(u, np.float64) - (w - 1) / 2) ** 2
          + (np.asarray(v, np.float64) - (h - 1) / 2) ** 2)
    return 1.0 / (1.0 + r2 / float(focal_px) ** 2) ** 2


def normalise_intensity(intensity: np.ndarray, grid_u: np.ndarray, grid_v: np.ndarray,
                        size_px: tuple[int, int]) -> np.ndarray:
    """Scale an (N, Gv, Gu) intensity so its median over the frames at the image centre is 1.

    The centre value of each frame is interpolated bilinearly between the grid nodes
    (INTERFACES.md §3).

    Returns
    -------
    (N, Gv, Gu) float32
    """
    k = np.asarray(intensity, np.float64)
    centre = _bilinear_at(k, np.asarray(grid_u, np.float64), np.asarray(grid_v, np.float64),
                          (size_px[0] - 1) / 2.0, (size_px[1] - 1) / 2.0)
    med = float(np.median(centre))
    if not med > 0:
        raise ValueError("intensity at the image centre is not positive")
    return (k / med).astype(np.float32)


def _bilinear_at(k: np.ndarray, gu: np.ndarray, gv: np.ndarray, u: float, v: float
                 ) -> np.ndarray:
    iu = int(np.clip(np.searchsorted(gu, u) - 1, 0, len(gu) - 2)) if len(gu) > 1 else 0
    iv = int(np.clip(np.searchsorted(gv, v) - 1, 0, len(gv) - 2)) if len(gv) > 1 else 0
    if len(gu) == 1 or len(gv) == 1:
        return k[:, iv, iu]
    fu = (u - gu[iu]) / (gu[iu + 1] - gu[iu])
    fv = (v - gv[iv]) / (gv[iv + 1] - gv[iv])
    top = k[:, iv, iu] * (1 - fu) + k[:, iv, iu + 1] * fu
    bot = k[:, iv + 1, iu] * (1 - fu) + k[:, iv + 1, iu + 1] * fu
    return top * (1 - fv) + bot * fv
