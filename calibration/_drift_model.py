"""Private: refine drifts by matching each frame against the stack's own relighting model.

Frames lit from different directions do not look alike, and on a relief every shading
feature appears displaced toward or away from the light by an amount that depends on the
light: a shift measured between two differently lit frames is biased (≈ 0.1–1 px on the
simulated relief at grazing light). Given the lights, the stack itself predicts how each
frame should look: a per-pixel PTM fitted to the other frames (leave-one-out, closed form
through the hat matrix) and evaluated at that frame's light. The frame is then matched to
its prediction, which has the same lighting, so the bias goes. Iterate: re-align the crops,
re-fit, re-match.
"""

from __future__ import annotations

import cv2
import numpy as np

from calibration._drift_signal import shift_back


def robust_lk_shift(pred: np.ndarray, img: np.ndarray, window: np.ndarray, *,
                    iterations: int = 6) -> tuple[float, float]:
    """Shift of ``img``'s content against ``pred`` (same lighting), robust to outliers.

    Gauss–Newton on ``img(p + d) ≈ g·pred(p) + c`` (linearised as
    ``g·pred + c + g·∇pred·d``) with Cauchy weights on the residual, so cast shadows,
    highlights and anything else the prediction misses fade out.

    Returns
    -------
    (du, dv) : float
    """
    gx = cv2.Sobel(pred, cv2.CV_32F, 1, 0, ksize=3, scale=0.125).ravel()
    gy = cv2.Sobel(pred, cv2.CV_32F, 0, 1, ksize=3, scale=0.125).ravel()
    a = np.stack([pred.ravel(), np.ones(pred.size, np.float32), gx, gy], axis=1)
    w0 = window.ravel().astype(np.float32)
    du = dv = 0.0
    ww = w0
    for it in range(iterations):
        y = shift_back(img, du, dv).ravel()
        for _k in range(2 if it == 0 else 1):
            aw = a * ww[:, None]
            m = (aw.T @ a).astype(np.float64)
            sol = np.linalg.solve(m + 1e-12 * np.trace(m) * np.eye(4),
                                  (aw.T @ y).astype(np.float64))
            r = y - a @ sol.astype(np.float32)
            sig = 1.4826 * float(np.median(np.abs(r[::7]))) + 1e-12
            ww = w0 / (1.0 + (r / np.float32(2.0 * sig)) ** 2)
        g = sol[0]
        if not g > 0:
            break
        eu, ev = -sol[2] / g, -sol[3] / g
        if not (np.isfinite(eu) and np.isfinite(ev)) or abs(eu) > 2 or abs(ev) > 2:
            break
        du, dv = du + eu, dv + ev
        if abs(eu) < 1e-3 and abs(ev) < 1e-3:
            break
    return du, dv


def _ptm_basis(directions: np.ndarray) -> np.ndarray:
    d = np.asarray(directions, np.float64)
    lu, lv = d[:, 0], d[:, 1]
    return np.column_stack([lu * lu, lv * lv, lu * lv, lu, lv, np.ones(len(d))])


def _aligned(crop: np.ndarray, shift: np.ndarray, margin: int, size: tuple[int, int]
             ) -> np.ndarray:
    """The window of ``crop`` that shows frame 1's region, for a frame drifted by ``shift``."""
    m = np.float32([[1, 0, margin + shift[0]], [0, 1, margin + shift[1]]])
    return cv2.warpAffine(crop, m, size, flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REFLECT101)


def _loo_predictions(stack: np.ndarray, basis: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Leave-one-out per-pixel weighted PTM predictions, (N, P) float64.

    ``weights`` (N, P) are 0 for samples left out of every fit (cast shadow, clipping).
    """
    n, p = stack.shape
    k = basis.shape[1]
    outer = basis[:, :, None] * basis[:, None, :]  # (N, K, K)
    g = np.einsum("np,nkl->pkl", weights, outer) + 1e-9 * np.eye(k)[None]
    h = np.einsum("np,nk->pk", weights * stack, basis)
    ginv = np.linalg.inv(g)
    coef = np.einsum("pkl,pl->pk", ginv, h)
    fitted = coef @ basis.T  # (P, N)
    lev = np.einsum("nk,pkl,nl->np", basis, ginv, basis) * weights  # (N, P)
    lev = np.clip(lev, 0.0, 0.95)
    return (fitted.T - lev * stack) / (1.0 - lev)


def refine_with_model(crops: list[np.ndarray], shifts_px: np.ndarray, directions: np.ndarray,
                      *, margin: int, size: tuple[int, int], iterations: int = 8,
                      blur_px: float = 0.5, shadow_fraction: float = 0.3
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Refined drifts (N, 2) relative to frame 1, and each frame's last correction (N,) px.

    Parameters
    ----------
    crops : list of (h + 2m, w + 2m) float32
        Luminance crops of each frame around the working region (margin ``m``).
    shifts_px : (N, 2)
        Starting drifts (within about a pixel).
    directions : (N, 3)
        Light direction per frame (nominal or calibrated; a degree off does not matter).
    margin : int
    size : (w, h) of the working region.
    blur_px : float
        Gaussian blur of the crops before fitting (px). Measured on the simulated stone
        (tests/calibration/test_align.py): 0.5 px gives max errors 0.13 px (20 px drifts) and
        0.14 px (stationary); 1.0 px 0.17 / 0.16; 2.0 px 0.40; 0 px 0.10 / 0.25 (noise
        then dominates the low-elevation frames). A 9- or 16-term basis instead of the 6-term
        PTM was worse (0.27 / 0.65 px: the leave-one-out fit overfits).
    shadow_fraction : float
        Samples darker than this fraction of the pixel's median are left out of the fits
        (cast shadows); 0.5 was worse (0.21–0.23 px). A local fit (other frames weighted
        by a 35° Gaussian of their light's angle) was much worse (0.6–0.75 px).
    """
    n = len(crops)
    s = np.asarray(shifts_px, np.float64).copy()
    start = s.copy()
    b = _ptm_basis(directions)
    w, h = size
    win = cv2.createHanningWindow((w, h), cv2.CV_32F)
    blurred = [cv2.GaussianBlur(c, (0, 0), blur_px) if blur_px > 0 else c for c in crops]
    last = np.zeros(n)
    for _ in range(iterations):
        stack = np.stack([_aligned(c, s[i], margin, (w, h)) for i, c in enumerate(blurred)])
        flat = stack.reshape(n, -1).astype(np.float64)
        med = np.median(flat, axis=0)
        top = float(np.percentile(flat, 99.9))
        lit = ((flat > shadow_fraction * med[None]) & (flat < 0.98 * top)).astype(np.float64)
        pred_all = _loo_predictions(flat, b, lit)
        corr = np.zeros((n, 2))
        for i in range(n):
            pred = pred_all[i].reshape(h, w).astype(np.float32)
            wi = win * lit[i].reshape(h, w).astype(np.float32)
            du, dv = robust_lk_shift(pred, stack[i], wi)
            corr[i] = (du, dv)
        s += corr
        s -= s[0]
        # a frame the model cannot predict (strong specular, clipping) may run off: keep the
        # graph's estimate for any frame that moved more than 2.5 px from it (the graph's own
        # bias can reach ~1.5 px)
        off = np.linalg.norm(s - start, axis=1) > 2.5
        s[off] = start[off]
        last = np.linalg.norm(corr - corr[0], axis=1)
        last[off] = 0.0
        if last.max() < 2e-3:
            break
    return s, last
