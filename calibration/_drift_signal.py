"""Private helpers of the drift measurement: the matching signal and pairwise sub-pixel shifts."""

from __future__ import annotations

import cv2
import numpy as np

_LOG_EPS_FRACTION = 0.02  # eps of log(Y + eps), as a fraction of the median luminance
_CLIP_PERCENTILE = 99.0  # gradient magnitudes above this percentile are clipped


def luminance(img: np.ndarray) -> np.ndarray:
    """(H, W) float32 luminance of an (H, W) or (H, W, 3) RGB image of any dtype."""
    a = np.asarray(img)
    if a.ndim == 3:
        a = cv2.cvtColor(np.ascontiguousarray(a[..., :3], dtype=np.float32), cv2.COLOR_RGB2GRAY)
    elif a.ndim != 2:
        raise ValueError(f"expected an (H, W) or (H, W, 3) image, got shape {a.shape}")
    return np.asarray(a, dtype=np.float32)


def gradient_image(img: np.ndarray, *, sigma_px: float = 1.5,
                   eps: float | None = None) -> np.ndarray:
    """Light-robust matching signal: |∇ log(Y + eps)| after a Gaussian blur, clipped.

    Parameters
    ----------
    img : (H, W) or (H, W, 3) array
        Linear (or sRGB) image, any dtype; RGB channel order.
    sigma_px : float
        Gaussian blur before differentiation, pixels.
    eps : float, optional
        Offset inside the log; default 2 % of the median luminance.

    Returns
    -------
    (H, W) float32
        Gradient magnitude clipped at its 99th percentile, scaled to a unit maximum.
    """
    y = np.maximum(luminance(img), np.float32(0))
    if eps is None:
        med = float(np.median(y[::4, ::4]))
        eps = max(med * _LOG_EPS_FRACTION, 1e-6 * max(float(y.max()), 1e-12), 1e-12)
    ly = np.log(y + np.float32(eps))
    if sigma_px > 0:
        ly = cv2.GaussianBlur(ly, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT101)
    gx = cv2.Sobel(ly, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(ly, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    mag = cv2.magnitude(gx, gy)
    top = float(np.percentile(mag[::2, ::2], _CLIP_PERCENTILE))
    if top <= 0:
        return np.zeros_like(mag)
    np.minimum(mag, np.float32(top), out=mag)
    mag *= np.float32(1.0 / top)
    return mag


def phase_shift(a: np.ndarray, b: np.ndarray, window: np.ndarray) -> tuple[float, float, float]:
    """Shift ``(du, dv)`` of ``b``'s content against ``a``'s, and the peak response (0–1)."""
    pa = (a - np.float32(a.mean())) * window
    pb = (b - np.float32(b.mean())) * window
    (dx, dy), resp = cv2.phaseCorrelate(pa, pb)
    return float(dx), float(dy), float(resp)


def shift_back(img: np.ndarray, du: float, dv: float) -> np.ndarray:
    """Resample ``img`` so that its content at ``(u + du, v + dv)`` moves to ``(u, v)``."""
    m = np.float32([[1, 0, du], [0, 1, dv]])
    return cv2.warpAffine(img, m, (img.shape[1], img.shape[0]),
                          flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REFLECT101)


def _lk_step(ref: np.ndarray, gx: np.ndarray, gy: np.ndarray, img: np.ndarray,
             w: np.ndarray) -> tuple[float, float]:
    """Gauss–Newton translation step for ``img(p + d) ≈ a·ref(p) + b`` (gain and offset free)."""
    sw = float(w.sum())
    r = ref - np.float32((ref * w).sum() / sw)
    t = img - np.float32((img * w).sum() / sw)
    gain = float((r * t * w).sum()) / max(float((r * r * w).sum()), 1e-20)
    if gain <= 0:
        return float("nan"), float("nan")
    err = t - np.float32(gain) * r
    a11 = float((gx * gx * w).sum()) * gain
    a12 = float((gx * gy * w).sum()) * gain
    a22 = float((gy * gy * w).sum()) * gain
    b1 = -float((gx * err * w).sum())
    b2 = -float((gy * err * w).sum())
    det = a11 * a22 - a12 * a12
    if not det > 1e-12 * max(a11 * a22, 1e-30):
        return float("nan"), float("nan")
    return (a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det


def refine_shift(ref: np.ndarray, img: np.ndarray, window: np.ndarray, *,
                 lk_iterations: int = 3) -> tuple[float, float, float]:
    """Sub-pixel shift of ``img``'s content against ``ref``'s (same size, small shift).

    Phase correlation, re-centred twice on its own estimate (its centroid is least biased
    near zero shift), then Lucas–Kanade steps on the same signal.
    """
    du, dv, resp = phase_shift(ref, img, window)
    for _ in range(2):
        eu, ev, _r = phase_shift(ref, shift_back(img, du, dv), window)
        du, dv = du + eu, dv + ev
        if abs(eu) < 1e-3 and abs(ev) < 1e-3:
            break
    gx = cv2.Sobel(ref, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(ref, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    for _ in range(lk_iterations):
        eu, ev = _lk_step(ref, gx, gy, shift_back(img, du, dv), window)
        if not (np.isfinite(eu) and np.isfinite(ev)) or abs(eu) > 1 or abs(ev) > 1:
            break
        du, dv = du + eu, dv + ev
        if abs(eu) < 1e-3 and abs(ev) < 1e-3:
            break
    return du, dv, resp
