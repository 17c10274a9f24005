"""Light directions ↔ angles, and image (u, v; v down) ↔ scene (x right, y up) coordinates.

The one place where these conventions are converted (ARCHITECTURE.md, CALIBRATION.md §0):
directions are unit vectors, x right, y up, z toward the camera; azimuth
``φ = atan2(l_y, l_x)`` in [0°, 360°) (0° = light from image right, 90° = from image top);
elevation ``asin(l_z)`` above the base plane. Pixel ``(u, v)`` has its origin at the centre of
the top-left pixel; the image centre is ``((W − 1)/2, (H − 1)/2)``.
"""

from __future__ import annotations

import numpy as np


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors along the last axis (float64); zero vectors stay zero."""
    a = np.asarray(v, dtype=np.float64)
    n = np.linalg.norm(a, axis=-1, keepdims=True)
    return np.divide(a, n, out=np.zeros_like(a), where=n > 0)


def direction_from_angles(azimuth_deg: np.ndarray | float,
                          elevation_deg: np.ndarray | float) -> np.ndarray:
    """Unit light direction(s) (..., 3) float64 from azimuth and elevation in degrees."""
    az = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    el = np.radians(np.asarray(elevation_deg, dtype=np.float64))
    az, el = np.broadcast_arrays(az, el)
    c = np.cos(el)
    return np.stack([c * np.cos(az), c * np.sin(az), np.sin(el)], axis=-1)


def angles_from_direction(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(azimuth_deg in [0, 360), elevation_deg in [−90, 90]) of direction(s) (..., 3).

    The input need not be unit; it is normalised first.
    """
    u = normalize(d)
    az = np.degrees(np.arctan2(u[..., 1], u[..., 0])) % 360.0
    el = np.degrees(np.arcsin(np.clip(u[..., 2], -1.0, 1.0)))
    return az, el


def angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in degrees between vectors a and b (..., 3), row-wise; accurate near 0° and 180°.

    Uses ``atan2(|a × b|, a · b)``, so the inputs need not be unit.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(cross, dot))


def image_centre_px(size_px: tuple[int, int]) -> tuple[float, float]:
    """(u, v) of the image centre for ``size_px = (W, H)``: ``((W − 1)/2, (H − 1)/2)``."""
    w, h = size_px
    return (w - 1) / 2.0, (h - 1) / 2.0


def uv_to_xy(u: np.ndarray | float, v: np.ndarray | float, size_px: tuple[int, int], *,
             mm_per_px: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (u right, v down) → scene (x right, y up), origin at the image centre.

    Returns (x, y) in mm when ``mm_per_px`` is given, else in pixels.
    """
    cu, cv = image_centre_px(size_px)
    x = (np.asarray(u, dtype=np.float64) - cu) * mm_per_px
    y = (cv - np.asarray(v, dtype=np.float64)) * mm_per_px
    return x, y


def xy_to_uv(x: np.ndarray | float, y: np.ndarray | float, size_px: tuple[int, int], *,
             mm_per_px: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Scene (x right, y up; mm or px as ``mm_per_px``) → pixel (u right, v down)."""
    cu, cv = image_centre_px(size_px)
    u = np.asarray(x, dtype=np.float64) / mm_per_px + cu
    v = cv - np.asarray(y, dtype=np.float64) / mm_per_px
    return u, v


def image_to_scene_vector(d_uvw: np.ndarray) -> np.ndarray:
    """A vector in image axes (u right, v down, w toward the camera) → scene axes (flip v).

    Accepts (..., 2) or (..., 3); the third component (toward the camera) is kept.
    """
    a = np.array(d_uvw, dtype=np.float64)
    a[..., 1] = -a[..., 1]
    return a


def scene_to_image_vector(d_xyz: np.ndarray) -> np.ndarray:
    """Inverse of :func:`image_to_scene_vector` (the same flip of the second component)."""
    return image_to_scene_vector(d_xyz)
