"""Using the measured drift (calibration.align) in calibration: which shifts to trust.

:func:`drift_report` measures the scene's drift without lights (the graph of pairwise
matches, biased by up to ~1.5 px on an untextured relief, several px on a frame the graph
calls inconsistent). :func:`calibration.rim_drift.verify_shifts` keeps its shifts only
when the spheres' rims show that the frame moved (or when over 3 px). Once the highlights
give calibrated lights, the entry point calls :func:`refine_with_lights` whenever the graph
read more than the dead band: every frame is matched to its leave-one-out Lambertian
prediction under those lights (``calibration._drift_model``) in a working square that
avoids the spheres (what remains of them is masked out), after re-seeding far-off frames
by matching the prediction over the whole margin; :func:`decide_refined` then applies the
dead band on the refined drifts of the frames that match their prediction (NCC ≥ 0.95),
or leaves the rims' decision when the model does not describe the scene. Measured on 384 px simulated scenes (49 lights, JPEG;
tests/calibration/test_align.py): 20 px drifts → error max 0.027 px, mean 0.010 px (stone);
drifts up to 0.8 px → registered, error max 0.046 px; stationary → largest 0.024 px (stone),
0.12 px (multi-material), not registered.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.register import warps_from_shifts
from calibration.scan import StackScan
from calibration.spheres import Sphere


def drift_report(scan: StackScan, options) -> dict:
    """Measure drift (calibration.align) and decide whether to use it.

    Shifts are used only for frames whose measurement is consistent (graph residual ≤ 0.5 px
    and phase-correlation confidence ≥ 0.1); the others are reported and left at zero.
    """
    from calibration import align

    res = align.measure_drift(iter(scan.gray))
    shifts = np.asarray(res.shifts_px, dtype=np.float64)
    resid = np.asarray(res.residual_px, dtype=np.float64)
    conf = np.asarray(res.confidence, dtype=np.float64)
    reliable = (resid <= 0.5) & (conf >= 0.1)
    reliable[0] = True
    mag = np.hypot(shifts[:, 0], shifts[:, 1])
    worst = float(np.max(mag[reliable])) if reliable.any() else 0.0
    apply = options.align != "off" and worst > options.drift_threshold_px
    used = np.where(reliable[:, None], shifts, 0.0) if apply else np.zeros_like(shifts)
    n_bad = int((~reliable).sum())
    reason = (f"largest reliable measured drift {worst:.2f} px "
              f"{'>' if apply else '≤'} threshold {options.drift_threshold_px:g} px")
    if n_bad:
        reason += (f"; {n_bad} frame(s) with an inconsistent measurement (residual > 0.5 px "
                   f"or low confidence) left unshifted")
    return {"measured_drift_px": shifts.round(4).tolist(), "applied": bool(apply),
            "model": "translation" if apply else None, "reason": reason,
            "reliable": reliable.tolist(),
            "warps": warps_from_shifts(used).tolist() if apply else None,
            "_shifts": used, "_raw": shifts}


_REFINE_WINDOW_PX = 256  # side of the refinement's working square (cost ∝ area)
_REFINE_ITERATIONS = 4  # 384 px stone, 20 px drifts: max 0.027 px (6: 0.023 px, 3: 0.034 px)
# frames over 2 MP: the refinement's fixed cost is set against decoding; on the coin (41
# frames of 12 MP, `python -m rtiacq.bench calibrate`) the step costs 0.73 s against 4.35 s
# of decoding (calibration 1.72× decode; 2.2 s and 1.97× with the PTM refinement): a metal
# coin is no Lambertian scene, so it stops after the first iteration (median match 0.54)
_LARGE_FRAME_PX = 2_000_000
_LARGE_WINDOW_PX, _LARGE_ITERATIONS = 128, 4
_ERODE_PX = 0  # eroding the lit mask by 2-3 px (cast-shadow edges) measured worse: 0.85-0.95 px
_MIN_LIT_FRAMES = 8  # the leave-one-out fit (3 terms) needs a few more frames than terms
MIN_MATCH = 0.95  # a frame's match with its prediction to count (simulated: ≥ 0.96)
# ... and its misfit at most this × the median frame's (simulated: stone ≤ 2.0×; the zenith
# frame of the multi-material scene 2.9–4×, which reads up to 0.27 px on a stationary stack)
_MAX_MISFIT = 2.5


def _refine_region(scan: StackScan, spheres: list[Sphere], side: int, margin: int,
                   target_px: tuple[float, float] | None = None
                   ) -> tuple[int, int, int, int, np.ndarray]:
    """(u0, v0, w, h, mask): the working square nearest the frame centre that the spheres
    cover least, and the (h, w) mask of its pixels outside every sphere (1.15 radius + 2 px).
    (Choosing instead the square least often in cast shadow picked textureless background
    and read up to 1.9 px on a stationary stack.) With ``target_px``, the square nearest
    that point among those the spheres cover by at most 30 %."""
    w, h = scan.size_px
    tu, tv = (w / 2, h / 2) if target_px is None else target_px
    side = int(min(side, w - 2 * margin, h - 2 * margin))
    best = None
    for fu in np.linspace(0.0, 1.0, 7):
        for fv in np.linspace(0.0, 1.0, 7):
            u0 = int(round(margin + fu * (w - 2 * margin - side)))
            v0 = int(round(margin + fv * (h - 2 * margin - side)))
            vv, uu = np.mgrid[v0:v0 + side, u0:u0 + side]
            keep = np.ones((side, side), bool)
            for s in spheres:
                r = 1.15 * float(s.radius_px) + 2.0
                keep &= (uu - s.center_px[0]) ** 2 + (vv - s.center_px[1]) ** 2 > r * r
            covered = 1.0 - float(keep.mean())
            dist = np.hypot(u0 + side / 2 - tu, v0 + side / 2 - tv) / max(w, h)
            key = ((round(covered, 2), dist) if target_px is None
                   else (covered > 0.3, dist, covered))
            if best is None or key < best[0]:
                best = (key, (u0, v0, side, side, keep))
    return best[1]


@dataclass(frozen=True)
class RefinedDrift:
    """What :func:`refine_with_lights` measured.

    Attributes
    ----------
    shifts_px : (N, 2) float64
        Refined drifts relative to frame 1 (frames without a light keep the start).
    match : (N,) float64
        Each frame's normalised cross-correlation with its prediction (NaN without a light).
    trusted : (N,) bool
        Frames with a light whose match is at least ``MIN_MATCH`` and whose misfit (median
        |residual| in units of each pixel's typical one) is at most ``_MAX_MISFIT`` × the
        median frame's.
    credible : bool
        Whether the model describes the scene: at least half the lit frames trusted.
    region_px : (u0, v0, w, h)
        The working square, frame 1's grid.
    point_px : (u, v)
        Where in the square the drift is measured: the centroid of its squared gradients
        (mean over the frames, spheres masked), the weights of a least-squares shift. It
        is not the square's centre where the texture lies to one side, and matters where
        the drift differs across the frame (:mod:`calibration.affine`).
    """

    shifts_px: np.ndarray
    match: np.ndarray
    trusted: np.ndarray
    credible: bool
    region_px: tuple[int, int, int, int] = (0, 0, 0, 0)
    point_px: tuple[float, float] = (0.0, 0.0)


def refine_with_lights(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                       lights: np.ndarray, *, lightfield=None, window_px: int | None = None,
                       iterations: int | None = None,
                       target_px: tuple[float, float] | None = None,
                       extra_margin_px: float = 0.0) -> RefinedDrift | None:
    """Drifts refined against each frame's leave-one-out Lambertian prediction under the
    calibrated lights (``calibration._drift_model``), starting from ``shifts``; None when
    fewer than 8 frames have a light or the spheres leave no working square.

    With a ``lightfield`` (near lights) the prediction uses each pixel's own light and
    intensity factor over the window: one direction per frame mispredicts the shading's
    slow change across it, which reads as a drift (320 px near dome, stationary: up to
    0.43 px with one direction, measured in tests/calibration/test_align.py).

    The working square (``window_px``, linear light, full resolution) avoids the spheres
    and masks out what of them remains in it; it lies nearest the frame centre, or nearest
    ``target_px`` (the local drifts of :mod:`calibration.affine`, which widen the search by
    ``extra_margin_px`` beyond the start). Frames without a light keep ``shifts``.
    When the model does not describe the scene (median match below ``MIN_MATCH`` after the
    first iteration, e.g. the metal coin of coin_two_spheres: 0.54) it stops there and the
    result is not credible. Frames left matching poorly get a second start
    (:func:`_retry_weak`).
    """
    from calibration._drift_model import refine_with_model, reseed_with_model

    lights = np.asarray(lights, np.float64)
    lit = np.isfinite(lights).all(axis=1)
    if lit.sum() < _MIN_LIT_FRAMES or not lit[0]:
        return None
    idx = np.nonzero(lit)[0]
    m = int(np.ceil((float(np.abs(shifts).max()) if len(shifts) else 0.0) + extra_margin_px)) + 4
    large = scan.size_px[0] * scan.size_px[1] > _LARGE_FRAME_PX
    window_px = window_px or (_LARGE_WINDOW_PX if large else _REFINE_WINDOW_PX)
    iterations = iterations or (_LARGE_ITERATIONS if large else _REFINE_ITERATIONS)
    u0, v0, rw, rh, keep = _refine_region(scan, spheres, window_px, m, target_px)
    if rw < 32 or keep.mean() < 0.3:
        return None
    box = (u0 - m, v0 - m, u0 + rw + m, v0 + rh + m)
    crops = [scan.crop_linear(int(i), box) for i in idx]
    basis = lights[idx] if lightfield is None else _window_irradiance(
        lightfield, idx, (u0, v0, rw, rh))
    out = np.asarray(shifts, np.float64).copy()
    start = out[idx] - out[0]
    for _ in range(2):  # the prediction improves once the far-off frames are re-started
        start, replaced = reseed_with_model(crops, start, basis, margin=m,
                                            size=(rw, rh), mask=keep, erode_px=_ERODE_PX)
        if not replaced:
            break
    ref, _last, match_lit, misfit = refine_with_model(
        crops, start, basis, margin=m, size=(rw, rh), iterations=iterations, mask=keep,
        erode_px=_ERODE_PX, min_median_match=MIN_MATCH)
    if np.median(match_lit) >= MIN_MATCH:
        ref, match_lit, misfit = _retry_weak(crops, ref, match_lit, misfit, basis, m,
                                             (rw, rh), keep, iterations)
    out[idx] = ref
    out -= out[0]
    match = np.full(len(out), np.nan)
    match[idx] = match_lit
    trusted = np.zeros(len(out), bool)
    trusted[idx] = (match_lit >= MIN_MATCH) & (misfit <= _MAX_MISFIT * np.median(misfit))
    credible = bool(trusted[idx].mean() >= 0.5)
    point = _gradient_centroid(crops, keep, m, (u0, v0))
    return RefinedDrift(out, match, trusted, credible, (u0, v0, rw, rh), point)


def _retry_weak(crops, ref, match, misfit, basis, margin: int, size, keep, iterations: int):
    """Frames that match their prediction poorly after the refinement get a second start
    at the best whole-margin match of their prediction (whatever its gain over where they
    sit), the refinement runs again, and a frame takes the new drift only where it then
    matches better. A 10° frame of the stone relief left 2.6 px off by the graph sat in a
    local minimum (match 0.65); its re-start matched 0.987 and lands within 0.06 px."""
    from calibration._drift_model import refine_with_model, reseed_with_model

    weak = match < MIN_MATCH
    weak[0] = False
    if not weak.any():
        return ref, match, misfit
    cand, _n = reseed_with_model(crops, ref, basis, margin=margin, size=size, mask=keep,
                                 erode_px=_ERODE_PX, min_gain=0.0)
    moved = weak & np.any(cand != ref, axis=1)
    if not moved.any():
        return ref, match, misfit
    alt = ref.copy()
    alt[moved] = cand[moved]
    ref2, _last, match2, misfit2 = refine_with_model(
        crops, alt, basis, margin=margin, size=size, iterations=iterations, mask=keep,
        erode_px=_ERODE_PX, min_median_match=MIN_MATCH)
    better = moved & (match2 > match + 0.005)
    ref, match, misfit = ref.copy(), match.copy(), misfit.copy()
    ref[better] = ref2[better]  # both relative to frame 1
    match[better] = match2[better]
    misfit[better] = misfit2[better]
    return ref, match, misfit


def _gradient_centroid(crops, keep: np.ndarray, margin: int, origin) -> tuple[float, float]:
    """Centroid (frame 1's px) of the squared gradients of the window (inside the margin,
    ``keep`` pixels only), averaged over every fourth crop."""
    h, w = keep.shape
    energy = np.zeros((h, w))
    for c in crops[::4]:
        gv, gu = np.gradient(np.asarray(c, np.float64)[margin:margin + h, margin:margin + w])
        energy += gu * gu + gv * gv
    energy *= keep
    total = float(energy.sum())
    if total <= 0:
        return origin[0] + (w - 1) / 2.0, origin[1] + (h - 1) / 2.0
    vv, uu = np.mgrid[0:h, 0:w]
    return (origin[0] + float((energy * uu).sum()) / total,
            origin[1] + float((energy * vv).sum()) / total)


def _window_irradiance(lightfield, frames, region) -> np.ndarray:
    """(n, h, w, 3) float64: each pixel's light direction times its intensity factor over
    the working region ``(u0, v0, w, h)`` (frame 1's grid), for the given frames."""
    u0, v0, rw, rh = region
    out = np.empty((len(frames), rh, rw, 3))
    for j, i in enumerate(frames):
        dirs, k = lightfield.rows(int(i), v0, v0 + rh, rw, u0=u0)
        out[j] = dirs * k[..., None]
    return out


def decide_refined(alignment: dict, refined: RefinedDrift, graph_used: np.ndarray,
                   threshold_px: float) -> np.ndarray:
    """Registration decided on the drifts refined under the calibrated lights: applied when
    a trusted frame's refined drift exceeds ``threshold_px`` (then every frame gets its
    refined shift), else nothing is shifted. When the refinement is not credible the rims'
    check (:func:`calibration.rim_drift.verify_shifts`, ``graph_used``) stands. Updates
    ``alignment`` (the graph's measurement kept as ``graph_drift_px``) and returns the
    (N, 2) shifts to use. Frames it cannot trust are looked at again by the second pass
    (:func:`calibration.rim_drift.rims_for_untrusted`).

    The rims' check no longer gates it: a drift under ~1.5 px is within the graph's own
    light-dependent bias, which the rims cannot tell from a drift (384 px stone with drifts
    up to 0.8 px: the rims confirmed none of 45 frames; the refinement recovers them within
    0.05 px). Measured with the Lambertian prediction, stationary stacks read at most
    0.016 px (stone) and 0.12 px (multi-material) at the entry point."""
    before = np.asarray(graph_used, np.float64)
    if not refined.credible:
        med = float(np.nanmedian(refined.match))
        alignment.update(reason=alignment["reason"] + (
            f"; refinement under the calibrated lights not credible (median match "
            f"{med:.2f} < {MIN_MATCH:g}: the scene is not Lambertian enough), the rims' "
            f"check stands"))
        return before
    ref = refined.shifts_px
    mag = np.hypot(ref[:, 0], ref[:, 1])
    worst = float(mag[refined.trusted].max())
    n_out = int((~refined.trusted & np.isfinite(refined.match)).sum())
    graph_applied = bool(np.any(before != 0))
    apply = worst > threshold_px
    used = ref.copy() if apply else np.zeros_like(ref)
    change = float(np.abs(used - before).max())
    alignment.update(
        graph_drift_px=alignment.get("measured_drift_px"),
        measured_drift_px=ref.round(4).tolist(), applied=bool(apply),
        model="translation" if apply else None,
        warps=warps_from_shifts(used).tolist() if apply else None,
        reason=(f"drift refined against leave-one-out Lambertian predictions under the "
                f"calibrated lights (spheres masked out): largest {worst:.2f} px "
                f"{'>' if worst > threshold_px else '≤'} threshold {threshold_px:g} px"
                + (f" ({n_out} frame(s) matching their prediction poorly not counted)"
                   if n_out else "")
                + ("" if graph_applied else "; the spheres' rims had confirmed none of the "
                   "graph's drifts") + f"; highlights mapped again (largest change "
                f"{change:.2f} px)"))
    return used
