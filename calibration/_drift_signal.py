"""Private helpers of the drift measurement: the matching signal and pairwise sub-pixel shifts."""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np
import scipy.fft

_EPS_FRACTION = 0.02  # offset of the local-mean normalisation, fraction of the median luminance
_CLIP_PERCENTILE = 90.0  # gradient magnitudes above this percentile are clipped (shadow rims)
_LOCAL_SIGMA_PX = 30.0  # Gaussian of the local mean that normalises the gradient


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
    """Light-robust matching signal: |∇(G_σ * Y)| / (local mean of Y + eps), clipped.

    Dividing by a broad local mean (Gaussian of 30 px) removes the light's smooth falloff
    and level, yet keeps the gradient linear in Y over a feature: a groove lit from one side
    gives an odd profile whose gradient magnitude stays symmetric about the groove (a log
    would skew it toward the shadowed side and bias the match). Clipping at the 90th
    percentile keeps cast-shadow rims and highlights from dominating.

    Parameters
    ----------
    img : (H, W) or (H, W, 3) array
        Linear (or sRGB) image, any dtype; RGB channel order.
    sigma_px : float
        Gaussian blur before differentiation, pixels.
    eps : float, optional
        Offset of the local mean; default 2 % of the median luminance.

    Returns
    -------
    (H, W) float32
        Normalised gradient magnitude, clipped, scaled to a unit maximum.
    """
    y = np.maximum(luminance(img), np.float32(0))
    if eps is None:
        med = float(np.median(y[::4, ::4]))
        eps = max(med * _EPS_FRACTION, 1e-6 * max(float(y.max()), 1e-12), 1e-12)
    ly = cv2.GaussianBlur(y, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT101) \
        if sigma_px > 0 else y
    gx = cv2.Sobel(ly, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(ly, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    local = _local_mean(y, _LOCAL_SIGMA_PX)
    inv = np.float32(1) / (local + np.float32(eps))
    gx *= inv
    gy *= inv
    mag = cv2.magnitude(gx, gy)
    top = float(np.percentile(mag[::2, ::2], _CLIP_PERCENTILE))
    if top <= 0:
        return np.zeros_like(mag)
    np.minimum(mag, np.float32(top), out=mag)
    mag = cv2.GaussianBlur(mag, (0, 0), 1.0, borderType=cv2.BORDER_REFLECT101)  # smooth the clip
    mag *= np.float32(1.0 / top)
    return mag


def _local_mean(y: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian local mean of width ``sigma_px``, computed on an 8× smaller copy (cheap)."""
    h, w = y.shape
    f = 8 if min(h, w) >= 64 else 1
    if f == 1:
        return cv2.GaussianBlur(y, (0, 0), sigma_px, borderType=cv2.BORDER_REFLECT101)
    small = cv2.resize(y, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    small = cv2.GaussianBlur(small, (0, 0), sigma_px / f, borderType=cv2.BORDER_REFLECT101)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def phase_shift(a: np.ndarray, b: np.ndarray, window: np.ndarray) -> tuple[float, float, float]:
    """Shift ``(du, dv)`` of ``b``'s content against ``a``'s, and the peak response (0–1)."""
    pa = (a - np.float32(a.mean())) * window
    pb = (b - np.float32(b.mean())) * window
    (dx, dy), resp = cv2.phaseCorrelate(pa, pb)
    return float(dx), float(dy), float(resp)


def shift_back(img: np.ndarray, du: float, dv: float, *, pad_px: int = 16) -> np.ndarray:
    """Resample ``img`` so that its content at ``(u + du, v + dv)`` moves to ``(u, v)``.

    An exact band-limited shift (a phase ramp on the FFT of the image, edges reflected over
    ``pad_px`` so that the periodic wrap does not ring into it). OpenCV's ``warpAffine``
    rounds sub-pixel positions to 1/32 px and its cubic and Lanczos kernels smooth by an
    amount that depends on the fractional shift, which biases a sub-pixel match: on the
    simulated stone (tests/calibration/test_align.py) a frame matched to the prediction of
    perfectly aligned others was off by up to 0.116 px with cubic resampling, 0.097 px with
    this one.

    Parameters
    ----------
    img : (H, W) float32
    du, dv : float
        Shift, px (any size; the content beyond the edges is the reflection).

    Returns
    -------
    (H, W) float32
    """
    a = np.asarray(img, np.float32)
    h, w = a.shape
    hh = cv2.getOptimalDFTSize(h + 2 * pad_px)
    ww = cv2.getOptimalDFTSize(w + 2 * pad_px)
    b = cv2.copyMakeBorder(a, pad_px, hh - h - pad_px, pad_px, ww - w - pad_px,
                           cv2.BORDER_REFLECT101)
    f = scipy.fft.rfft2(b)
    ramp_v = np.exp(1j * 2 * np.pi * np.fft.fftfreq(hh) * dv).astype(np.complex64)
    ramp_u = np.exp(1j * 2 * np.pi * np.fft.rfftfreq(ww) * du).astype(np.complex64)
    f *= ramp_v[:, None]
    f *= ramp_u[None, :]
    out = scipy.fft.irfft2(f, s=(hh, ww))
    return np.ascontiguousarray(out[pad_px:pad_px + h, pad_px:pad_px + w], dtype=np.float32)


@lru_cache(maxsize=8)
def _band(h: int, w: int, max_frequency: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mask of the rfft2 frequencies with 0 < |ω| < 2π·max_frequency, and their (ωu, ωv)."""
    wu = 2 * np.pi * np.fft.rfftfreq(w)[None, :] * np.ones((h, 1))
    wv = 2 * np.pi * np.fft.fftfreq(h)[:, None] * np.ones((1, wu.shape[1]))
    rad = np.hypot(wu, wv)
    sel = (rad < 2 * np.pi * max_frequency) & (rad > 0)
    return sel, wu[sel], wv[sel]


def spectrum(sig: np.ndarray, window: np.ndarray) -> np.ndarray:
    """Real FFT of the zero-mean windowed signal (cache it per frame for :func:`pair_shift`)."""
    return np.fft.rfft2((sig - np.float32(sig.mean())) * window)


def pair_shift(fa: np.ndarray, fb: np.ndarray, shape: tuple[int, int], *,
               max_frequency: float = 0.2, iterations: int = 3) -> tuple[float, float, float]:
    """Shift of b's content against a's from their cached spectra, and the peak response.

    Phase correlation (peak of the whitened cross-power spectrum, parabolic sub-pixel) gives
    the start; the weighted phase-slope fit over frequencies up to ``max_frequency`` refines it.
    """
    h, w = shape
    c = fb * np.conj(fa)
    mag = np.abs(c)
    r = np.fft.irfft2(c / np.maximum(mag, 1e-30), s=(h, w))
    iv, iu = np.unravel_index(int(np.argmax(r)), r.shape)
    peak = float(r[iv, iu])

    def par(a: float, b: float, d: float) -> float:
        den = a - 2 * b + d
        return 0.0 if den == 0 else 0.5 * (a - d) / den

    du = iu + par(r[iv, iu - 1], peak, r[iv, (iu + 1) % w])
    dv = iv + par(r[iv - 1, iu], peak, r[(iv + 1) % h, iu])
    du = du - w if du > w / 2 else du
    dv = dv - h if dv > h / 2 else dv
    sel, cu, cv_ = _band(h, w, max_frequency)
    cc, wt = c[sel], mag[sel]
    a = np.stack([cu, cv_], axis=1)
    m = (a * wt[:, None]).T @ a
    for _ in range(iterations):
        ph = np.angle(cc * np.exp(1j * (cu * du + cv_ * dv)))
        e = np.linalg.solve(m, (a * wt[:, None]).T @ (-ph))
        du, dv = du + float(e[0]), dv + float(e[1])
        if abs(e[0]) < 1e-4 and abs(e[1]) < 1e-4:
            break
    return float(du), float(dv), peak
