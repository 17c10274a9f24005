"""The camera side: vignetting, frame drift and sensor noise.

Noise model: a pixel of linear value ``I`` (1.0 = full well, ``full_well_e`` electrons)
collects ``I · FW`` electrons; shot noise is Poisson, approximated by a Gaussian of variance
``I · FW`` (exact in mean and variance; the counts are thousands), read noise a Gaussian of
σ ``read_noise_e``. In value units: ``var = I / FW + (read_noise_e / FW)²``.
"""

from __future__ import annotations

import cv2
import numpy as np


def vignetting_map(size_px: tuple[int, int], *, focal_mm: float, sensor_mm: float
                   ) -> np.ndarray:
    """Natural cos⁴ vignetting, (H, W) float32 in (0, 1], 1 at the image centre.

    ``cos⁴ θ = 1 / (1 + (r / f)²)²`` with ``r`` the distance from the centre and ``f`` the
    focal length, both in px (``f = focal_mm / sensor_mm · W``).
    """
    w, h = size_px
    f_px = focal_mm / sensor_mm * w
    return vignetting_at(np.arange(w)[None, :], np.arange(h)[:, None], size_px=size_px,
                         focal_px=f_px).astype(np.float32)


def vignetting_at(u, v, *, size_px: tuple[int, int], focal_px: float) -> np.ndarray:
    """cos⁴ vignetting at pixel positions (u, v), float64."""
    w, h = size_px
    r2 = ((np.asarray(u, np.float64) - (w - 1) / 2) ** 2
          + (np.asarray(v, np.float64) - (h - 1) / 2) ** 2) / (focal_px * focal_px)
    return 1.0 / (1.0 + r2) ** 2


def drift_offsets(n: int, max_px: float, seed: int) -> np.ndarray:
    """(n, 2) float64 per-frame drift (du, dv) in px, uniform in a disc of radius ``max_px``.

    Frame 0 is ``[0, 0]``; a scene point at (u, v) in frame 0 appears at (u + du, v + dv).
    """
    out = np.zeros((n, 2))
    if max_px <= 0 or n < 2:
        return out
    rng = np.random.default_rng([int(seed), 4004])
    r = max_px * np.sqrt(rng.uniform(0, 1, n - 1))
    t = rng.uniform(0, 2 * np.pi, n - 1)
    out[1:, 0] = r * np.cos(t)
    out[1:, 1] = r * np.sin(t)
    return out


def shift_image(img: np.ndarray, du: float, dv: float) -> np.ndarray:
    """Content moved by (du, dv) px: ``out(u, v) = img(u − du, v − dv)`` (Lanczos-4)."""
    if du == 0 and dv == 0:
        return img
    m = np.array([[1.0, 0.0, du], [0.0, 1.0, dv]])
    h, w = img.shape[:2]
    out = cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LANCZOS4,
                         borderMode=cv2.BORDER_REFLECT)
    return np.maximum(out, 0) if out.dtype.kind == "f" else out


def add_noise(img: np.ndarray, *, full_well_e: float, read_noise_e: float,
              seed: int) -> np.ndarray:
    """Shot + read noise on a linear float32 image (values may leave [0, 1]).

    Standard normal samples come from OpenCV's RNG (``cv2.randn``, seeded by ``seed``),
    several times faster than numpy's here.
    """
    img = np.ascontiguousarray(img, dtype=np.float32)
    z = np.empty(img.size, np.float32)      # one channel: randn's scalars apply per channel
    cv2.setRNGSeed(int(seed) & 0x7FFFFFFF)
    cv2.randn(z, 0.0, 1.0)
    z = z.reshape(img.shape)
    x = img.reshape(img.shape[0], -1)       # one channel: scalars apply to every value
    var = cv2.max(x, 0.0)
    cv2.multiply(var, 1.0 / full_well_e, dst=var)
    cv2.add(var, (read_noise_e / full_well_e) ** 2, dst=var)
    cv2.sqrt(var, dst=var)
    cv2.multiply(var, z.reshape(x.shape), dst=var)
    cv2.add(var, x, dst=var)
    return var.reshape(img.shape)
