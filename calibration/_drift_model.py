"""Private: refine drifts by matching each frame against the stack's own relighting model.

Frames lit from different directions do not look alike, and on a relief every shading
feature appears displaced toward or away from the light by an amount that depends on the
light: a shift measured between two differently lit frames is biased (≈ 0.1–1 px on the
simulated relief at grazing light). Given the lights, the stack itself predicts how each
frame should look: a per-pixel Lambertian fit ``ρn · l`` (photometric stereo) to the other
frames (leave-one-out, closed form through the hat matrix) evaluated at that frame's light.
The frame is then matched to its prediction, which has the same lighting, so the bias goes.
Iterate: re-align the crops, re-fit, re-match.

Why a 3-term model and not a PTM (measured on the 384 px simulated stone with 20 px drifts,
tests/calibration/test_align.py): a frame drift that varies linearly with the light's
``(lu, lv)`` changes each pixel by ``d(l)·∇(ρn)·l``, which is quadratic in ``l`` — inside the
PTM's span, so a leave-one-out PTM cannot see that collective mode and the iteration drifts
along it (max error 0.159 px; 0.116 px even when the other frames are perfectly aligned,
0.025 px with the Lambertian model).
The Lambertian model leaves it out of its span: max 0.022 px, mean 0.009 px. Larger bases
(9 and 16 terms) were worse still (0.27 / 0.65 px).
"""

from __future__ import annotations

import cv2
import numpy as np

from calibration._drift_signal import shift_back

# pixels whose leave-one-out residual (relative to their level) exceeds this multiple of the
# median over the window are not used for matching: specular metal and gold, clipped
# highlights (384 px multi-material stationary stack, the entry point's window: up to 1.4 px
# without, 0.08–0.12 px with)
_PREDICTABLE_FACTOR = 1.5

# a frame whose usable window weight is below this share of the full window (a grazing light
# that leaves the region in shadow) is not matched: it keeps its starting drift
_MIN_WINDOW_SHARE = 0.02


def robust_lk_shift(pred: np.ndarray, img: np.ndarray, window: np.ndarray,
                    scale: np.ndarray) -> tuple[float, float]:
    """Shift of ``img``'s content against ``pred`` (same lighting), robust to outliers.

    One Gauss–Newton step on ``img(p + d) ≈ g·pred(p) + c`` (linearised as
    ``g·pred + c + g·∇pred·d``) with Cauchy weights on the residual (two reweightings), so
    cast shadows, highlights and anything else the prediction misses fade out. The residual
    is measured in units of ``scale`` (H, W), each pixel's typical residual, and the Cauchy
    width is at most 3 of them: a frame that the prediction misses over much of the window
    (a glossy material at the mirror direction) keeps only the pixels it does match. The
    drift refinement re-aligns its crops between calls, so one step per call suffices (same
    errors as six on the simulated stone, at a sixth of the resampling).

    Returns
    -------
    (du, dv) : float
        (0, 0) when nothing in the window is lit and predictable or the step is not credible
        (non-positive gain, over 2 px).
    """
    gx = cv2.Sobel(pred, cv2.CV_32F, 1, 0, ksize=3, scale=0.125).ravel()
    gy = cv2.Sobel(pred, cv2.CV_32F, 0, 1, ksize=3, scale=0.125).ravel()
    a = np.stack([pred.ravel(), np.ones(pred.size, np.float32), gx, gy], axis=1)
    w0 = window.ravel().astype(np.float32)
    unit = scale.ravel().astype(np.float32)
    y = img.ravel()
    ww = w0
    for _k in range(2):
        aw = a * ww[:, None]
        m = (aw.T @ a).astype(np.float64)
        if not np.trace(m) > 0:  # nothing lit and predictable in the window
            return 0.0, 0.0
        sol = np.linalg.solve(m + 1e-12 * np.trace(m) * np.eye(4),
                              (aw.T @ y).astype(np.float64))
        r = (y - a @ sol.astype(np.float32)) / unit
        sig = min(1.4826 * float(np.median(np.abs(r[::7]))) + 1e-12, 1.4826)
        ww = w0 / (1.0 + (r / np.float32(2.0 * sig)) ** 2)
    g = sol[0]
    if not g > 0:
        return 0.0, 0.0
    eu, ev = -sol[2] / g, -sol[3] / g
    if not (np.isfinite(eu) and np.isfinite(ev)) or abs(eu) > 2 or abs(ev) > 2:
        return 0.0, 0.0
    return eu, ev


def _lambert_basis(directions: np.ndarray) -> np.ndarray:
    """The model's basis: (N, 3) float64 ``(lu, lv, lz)`` per frame (the per-pixel model is
    ``ρn · l``), or, given per-pixel irradiance vectors (N, h, w, 3) (near lights: the
    direction times the intensity factor at each pixel of the window), (N, h·w, 3)."""
    d = np.asarray(directions, np.float64)
    if d.ndim == 4:
        return d.reshape(d.shape[0], -1, 3).copy()
    return d[:, :3].copy()


def _aligned(crop: np.ndarray, shift: np.ndarray, margin: int, size: tuple[int, int]
             ) -> np.ndarray:
    """The window of ``crop`` that shows frame 1's region, for a frame drifted by ``shift``
    (band-limited resampling, :func:`calibration._drift_signal.shift_back`)."""
    w, h = size
    x, y = margin + float(shift[0]), margin + float(shift[1])
    iu, iv = int(np.floor(x)), int(np.floor(y))
    iu = int(np.clip(iu, 0, crop.shape[1] - w - 1))
    iv = int(np.clip(iv, 0, crop.shape[0] - h - 1))
    p = max(0, min(8, iu, iv, crop.shape[1] - iu - w - 1, crop.shape[0] - iv - h - 1))
    sub = crop[iv - p:iv + h + p + 1, iu - p:iu + w + p + 1]
    return shift_back(sub, x - iu, y - iv)[p:p + h, p:p + w]


def _loo_predictions(stack: np.ndarray, basis: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Leave-one-out per-pixel weighted least-squares predictions, (N, P) float64.

    ``weights`` (N, P) are 0 for samples left out of every fit (cast shadow, clipping).
    """
    n, p = stack.shape
    k = basis.shape[-1]
    if basis.ndim == 3:  # a basis per pixel (N, P, K): the same fit, pixel by pixel
        g = np.einsum("np,npi,npj->pij", weights, basis, basis, optimize=True)
        ginv = np.linalg.inv(g + 1e-9 * np.eye(k)[None])
        h = np.einsum("np,npi->pi", weights * stack, basis, optimize=True)
        fitted = np.einsum("npi,pi->np", basis, np.einsum("pij,pj->pi", ginv, h))
        lev = np.einsum("npi,pij,npj->np", basis, ginv, basis, optimize=True)
    else:  # one basis row per frame: the normal matrices through the outer products
        outer = (basis[:, :, None] * basis[:, None, :]).reshape(n, k * k)  # (N, K²)
        ginv = np.linalg.inv((weights.T @ outer).reshape(p, k, k) + 1e-9 * np.eye(k)[None])
        h = (weights * stack).T @ basis  # (P, K)
        fitted = basis @ np.matmul(ginv, h[:, :, None])[:, :, 0].T  # (N, P)
        lev = outer @ ginv.reshape(p, k * k).T  # (N, P)
    lev *= weights
    np.clip(lev, 0.0, 0.95, out=lev)
    return (fitted - lev * stack) / (1.0 - lev)


def _lit_weights(flat: np.ndarray, size: tuple[int, int], shadow_fraction: float,
                 mask: np.ndarray | None, erode_px: int) -> np.ndarray:
    """(N, P) 0/1 weights: lit (above ``shadow_fraction`` of the pixel's median, below
    clipping), inside ``mask``, and at least ``erode_px`` from any unlit pixel (a cast
    shadow's edge moves with the light and no model predicts it)."""
    w, h = size
    med = np.median(flat, axis=0)
    top = float(np.percentile(flat, 99.9))
    lit = (flat > shadow_fraction * med[None]) & (flat < 0.98 * top)
    if mask is not None:
        lit &= np.asarray(mask, bool).reshape(1, -1)
    if erode_px > 0:
        k = np.ones((2 * erode_px + 1, 2 * erode_px + 1), np.uint8)
        lit = np.stack([cv2.erode(m.reshape(h, w).astype(np.uint8), k,
                                  borderType=cv2.BORDER_REPLICATE).ravel() > 0 for m in lit])
    return lit.astype(np.float64)


def _predictable(flat: np.ndarray, pred: np.ndarray, lit: np.ndarray, k: int,
                 mask: np.ndarray | None) -> np.ndarray:
    """(P,) float32 0/1: pixels the model predicts well enough to match on — enough lit
    frames for the fit, and a leave-one-out residual (sum of |residual| over the sum of
    the level, lit frames) within ``_PREDICTABLE_FACTOR`` × the window's median."""
    enough = lit.sum(axis=0) >= 2 * k + 2
    ratio = (np.abs(flat - pred) * lit).sum(axis=0) / ((flat * lit).sum(axis=0) + 1e-12)
    sel = enough if mask is None else enough & np.asarray(mask, bool).ravel()
    if not sel.any():
        return enough.astype(np.float32)
    return (enough & (ratio <= _PREDICTABLE_FACTOR * float(np.median(ratio[sel])))
            ).astype(np.float32)


def _residual_scale(flat: np.ndarray, pred: np.ndarray, lit: np.ndarray, good: np.ndarray,
                    size: tuple[int, int]) -> np.ndarray:
    """(h, w) float32: each pixel's median |leave-one-out residual| over its lit frames, at
    least half the median of that over the predictable pixels (noise floor)."""
    ar = np.where(lit > 0, np.abs(flat - pred), np.inf)
    ar.sort(axis=0)
    cnt = (lit > 0).sum(axis=0)
    mid = np.take_along_axis(ar, np.maximum(cnt - 1, 0)[None] // 2, axis=0)[0]
    mid[cnt == 0] = 1.0
    sel = (good > 0) & np.isfinite(mid)
    floor = 0.5 * float(np.median(mid[sel])) if sel.any() else 1e-6
    return np.maximum(mid, max(floor, 1e-9)).reshape(size[1], size[0]).astype(np.float32)


def _match(pred: np.ndarray, img: np.ndarray, weight: np.ndarray) -> float:
    """Weighted normalised cross-correlation of two (P,) arrays (1 = same up to gain)."""
    sw = float(weight.sum())
    if sw <= 0:
        return 0.0
    a = img - float(weight @ img) / sw
    b = pred - float(weight @ pred) / sw
    den = float(np.sqrt((weight @ (a * a)) * (weight @ (b * b))))
    return float(weight @ (a * b)) / den if den > 0 else 0.0


def refine_with_model(crops: list[np.ndarray], shifts_px: np.ndarray, directions: np.ndarray,
                      *, margin: int, size: tuple[int, int], iterations: int = 8,
                      shadow_fraction: float = 0.3,
                      mask: np.ndarray | None = None, erode_px: int = 0,
                      min_median_match: float = 0.0
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Refined drifts relative to frame 1, each frame's last correction, and how well each
    frame matches its prediction.

    Parameters
    ----------
    crops : list of (h + 2m, w + 2m) float32
        Luminance crops of each frame around the working region (margin ``m``), linear.
    shifts_px : (N, 2)
        Starting drifts (within about a pixel).
    directions : (N, 3), or (N, h, w, 3)
        Light direction per frame (nominal or calibrated; a degree off does not matter), or
        per pixel of the working region, scaled by the intensity factor (near lights).
    margin : int
    size : (w, h) of the working region.
    shadow_fraction : float
        Samples darker than this fraction of the pixel's median are left out of the fits
        (cast and attached shadows, where ``ρn · l`` is clipped at 0).
    mask : (h, w) bool, optional
        Pixels of the working region (frame 1's grid) to use; False ones (e.g. the
        reflective spheres, whose moving highlights no model predicts) are left out of the
        fits and of the matching.
    erode_px : int
        Also leave out pixels this close to an unlit one (cast-shadow edges); 0 = off.
    min_median_match : float
        Stop after the first iteration when the median match is below this (the model does
        not describe the scene, e.g. a metal coin: median 0.54; simulated scenes ≥ 0.99).

    Pixels the model does not predict (specular materials; see :func:`_predictable`) are
    left out of the matching, recomputed each iteration. The crops are not blurred: with the
    Lambertian model and band-limited resampling that is best (384 px stone, 20 px drifts:
    max 0.022 px; 0.5 px blur 0.029 px; with the earlier PTM and cubic resampling 0.5 px had
    helped).

    Returns
    -------
    shifts : (N, 2) float64
    last : (N,) float64
        Length of each frame's last correction (px).
    match : (N,) float64
        Normalised cross-correlation of each frame with its prediction over the pixels
        matched, at the last iteration (simulated stone and multi-material scenes:
        0.96–1.0; a frame off by 0.5 px after refinement: 0.90).
    misfit : (N,) float64
        Median of each frame's |residual| over the pixels matched, in units of each pixel's
        typical residual (about 1; up to 1.7 on the simulated stone, 2.6–4 for the frame
        lit from the zenith on the multi-material scene, where the glossy materials mirror
        the LED across the whole window).
    """
    n = len(crops)
    s = np.asarray(shifts_px, np.float64).copy()
    start = s.copy()
    b = _lambert_basis(directions)
    w, h = size
    win = cv2.createHanningWindow((w, h), cv2.CV_32F)
    last = np.zeros(n)
    match = np.zeros(n)
    misfit = np.ones(n)
    off = np.zeros(n, bool)
    for it in range(iterations):
        stack = np.stack([_aligned(c, s[i], margin, (w, h)) for i, c in enumerate(crops)])
        flat = stack.reshape(n, -1).astype(np.float64)
        lit = _lit_weights(flat, (w, h), shadow_fraction, mask, erode_px)
        pred_all = _loo_predictions(flat, b, lit)
        good = _predictable(flat, pred_all, lit, b.shape[-1], mask)
        scale = _residual_scale(flat, pred_all, lit, good, (w, h))
        corr = np.zeros((n, 2))
        for i in range(n):
            pred = pred_all[i].reshape(h, w).astype(np.float32)
            wi = win * (lit[i].astype(np.float32) * good).reshape(h, w)
            if float(wi.sum()) < _MIN_WINDOW_SHARE * float(win.sum()):
                match[i], misfit[i] = 0.0, np.inf
                continue  # (nearly) nothing lit and predictable: this frame keeps its start
            wf = wi.ravel().astype(np.float64)
            match[i] = _match(pred_all[i], flat[i], wf)
            on = wf > 0
            misfit[i] = (float(np.median(np.abs(flat[i, on] - pred_all[i, on])
                                         / scale.ravel()[on])) if on.any() else np.inf)
            corr[i] = robust_lk_shift(pred, stack[i], wi, scale=scale)
        if it == 0 and float(np.median(match)) < min_median_match:
            return s - s[0], np.full(n, np.nan), match, misfit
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
    # a frame held at its start because the refinement kept pulling it away is not
    # trusted, however well it matched where it was pulled (a grazing frame re-seeded 2.5 px
    # off on the 1024 px near dome matched 0.993 there)
    match[off] = 0.0
    misfit[off] = np.inf
    return s, last, match, misfit


def reseed_with_model(crops: list[np.ndarray], shifts_px: np.ndarray, directions: np.ndarray,
                      *, margin: int, size: tuple[int, int], mask: np.ndarray | None = None,
                      jump_px: float = 1.0, min_score: float = 0.5, erode_px: int = 3,
                      min_gain: float = 0.05) -> tuple[np.ndarray, int]:
    """Whole-pixel re-start for frames whose starting drift is far off (the graph's
    unreliable frames can be several px wrong; the Gauss–Newton refinement only converges
    from within ~1–2 px).

    Each frame's leave-one-out prediction (its own lighting, frame 1's grid) is located
    in the frame's crop by normalised cross-correlation over the whole margin (sub-pixel by
    a parabola through the peak). A frame's start is replaced when the match scores at
    least ``min_score``, at least ``min_gain`` more than at the start, and lies more than
    ``jump_px`` from it; frames with under 10 % of the window lit are left alone (a 10°
    frame of the stone relief, 19 % lit, 0.959 at its peak against 0.848 at a start 2.5 px
    off, kept that error when 20 % was asked). A smaller gain would also move a 10° frame
    that scores 0.936 against 0.930 at a start 1.7 px off, but it moves frames of the
    multi-material scene by 2-10 px (0.95 against 0.94 on a stationary stack). It all
    runs on 2× reduced crops (``cv2.pyrDown``, which also stands for a blur; ``erode_px``
    is in full-resolution pixels): a quarter of the cost, starts within ~0.5 px, which the
    refinement needs no better.

    Returns
    -------
    shifts : (N, 2) float64, relative to frame 1
    replaced : int
        How many frames got a new start.
    """
    n = len(crops)
    s = np.asarray(shifts_px, np.float64).copy()
    f = 2
    w, h = size[0] // f, size[1] // f
    d = np.asarray(directions, np.float64)
    b = _lambert_basis(d[:, ::f, ::f][:, :h, :w] if d.ndim == 4 else d)
    small = [cv2.pyrDown(c) for c in crops]
    keep_mask = None if mask is None else np.asarray(mask, bool)[::f, ::f][:h, :w]
    # the window's origin in each reduced crop; pyrDown's pixel j sits at full-res 2j
    origin = (margin + s) / f
    stack = np.stack([_aligned(c, origin[i], 0, (w, h)) for i, c in enumerate(small)])
    flat = stack.reshape(n, -1).astype(np.float64)
    lit = _lit_weights(flat, (w, h), 0.3, keep_mask, max(1, erode_px // f))
    pred_all = _loo_predictions(flat, b, lit)
    replaced = 0
    for i in range(1, n):
        keep = lit[i].reshape(h, w).astype(np.float32)
        if keep.mean() < 0.1:
            continue
        pred = np.where(keep > 0, pred_all[i].reshape(h, w), 0.0).astype(np.float32)
        score = cv2.matchTemplate(small[i], pred, cv2.TM_CCOEFF_NORMED, mask=keep)
        score = np.nan_to_num(score, nan=-1.0, posinf=-1.0, neginf=-1.0)
        _lo, best, _lp, (x, y) = cv2.minMaxLoc(score)
        fx, fy = float(x), float(y)
        if 0 < x < score.shape[1] - 1:
            a, c, e = score[y, x - 1], score[y, x], score[y, x + 1]
            den = a - 2 * c + e
            fx += 0.5 * (a - e) / den if den < 0 else 0.0
        if 0 < y < score.shape[0] - 1:
            a, c, e = score[y - 1, x], score[y, x], score[y + 1, x]
            den = a - 2 * c + e
            fy += 0.5 * (a - e) / den if den < 0 else 0.0
        cand = np.array([f * fx - margin, f * fy - margin])
        x0 = int(np.clip(round(origin[i, 0]), 0, score.shape[1] - 1))
        y0 = int(np.clip(round(origin[i, 1]), 0, score.shape[0] - 1))
        if (best >= min_score and best >= float(score[y0, x0]) + min_gain
                and np.hypot(*(cand - s[i])) > jump_px):
            s[i] = cand
            replaced += 1
    return s - s[0], replaced
