"""Using the measured drift (calibration.align) in calibration: which shifts to trust.

:func:`drift_report` measures the scene's drift without lights (the graph of pairwise
matches); it decides whether alignment is worth checking. :func:`verify_shifts`, called once
the spheres are known, takes rough lights from each sphere's brightest pixel
(:func:`rough_lights`, a few degrees) and refines every frame against its leave-one-out PTM
prediction (:func:`refined_shifts`, 128 px window, 4 iterations: on the coin this costs
~0.4× decode, keeping the whole calibration under 2× decode); the dead band then applies
per frame. Measured on the 256 px simulated stone (tests/calibration/test_align.py):
stationary → nothing registered; 20 px drifts → error max 0.21 px, mean 0.07 px. Without
spheres (or under 8 frames) the older check applies: a shift is kept when the spheres' rims
moved by it too (phase correlation against the stack median), or when it exceeds 3 px.
"""

from __future__ import annotations

import numpy as np

from calibration.scan import StackScan
from calibration.spheres import Sphere, crop_box

_TRUSTED_DRIFT_PX = 3.0  # shifts above this are used without the rim check
_REFINE_WINDOW_PX = 128  # side of the refinement's working square (cost ∝ area)
_REFINE_ITERATIONS = 4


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
    # verify_shifts refines every frame against the spheres' lights, so it gets them all
    raw = shifts if apply else np.zeros_like(shifts)
    n_bad = int((~reliable).sum())
    reason = (f"largest reliable measured drift {worst:.2f} px "
              f"{'>' if apply else '≤'} threshold {options.drift_threshold_px:g} px")
    if n_bad:
        reason += (f"; {n_bad} frame(s) with an inconsistent pairwise measurement (residual "
                   f"> 0.5 px or low confidence)")
    return {"measured_drift_px": shifts.round(4).tolist(), "applied": bool(apply),
            "model": "translation" if apply else None, "reason": reason,
            "reliable": reliable.tolist(),
            "warps": ([[[1.0, 0.0, -du], [0.0, 1.0, -dv]] for du, dv in used]
                      if apply else None),
            "_shifts": raw}


def _grad(a: np.ndarray) -> np.ndarray:
    import cv2

    a = cv2.GaussianBlur(a.astype(np.float32), (0, 0), 1.5)
    return np.hypot(cv2.Sobel(a, cv2.CV_32F, 1, 0), cv2.Sobel(a, cv2.CV_32F, 0, 1))


def _sphere_shift(native: np.ndarray, ref_grad: np.ndarray, frame: int) -> np.ndarray:
    """Shift (du, dv) of a sphere's rim in one frame against the stack median, by phase
    correlation of gradient magnitudes of the crops (an independent check of the drift)."""
    import cv2

    win = cv2.createHanningWindow((ref_grad.shape[1], ref_grad.shape[0]), cv2.CV_32F)
    (du, dv), _resp = cv2.phaseCorrelate(ref_grad, _grad(native[frame]), win)
    return np.array([du, dv])


def rough_lights(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray
                 ) -> np.ndarray | None:
    """(N, 3) rough light direction per frame from each sphere's brightest pixel
    (orthographic mirror reflection, averaged over the spheres), or None without spheres.

    Good to a few degrees, which is all the drift refinement needs
    (``calibration._drift_model``)."""
    import cv2

    if not spheres:
        return None
    n = scan.n_frames
    w, h = scan.size_px
    acc = np.zeros((n, 3))
    for sph in spheres:
        r = float(sph.radius_px)
        for i in range(n):
            cu = sph.center_px[0] + shifts[i, 0]
            cv_ = sph.center_px[1] + shifts[i, 1]
            u0, v0 = max(0, int(cu - r)), max(0, int(cv_ - r))
            u1, v1 = min(w, int(cu + r) + 2), min(h, int(cv_ + r) + 2)
            if u1 - u0 < 4 or v1 - v0 < 4:
                continue
            crop = cv2.GaussianBlur(scan.gray[i, v0:v1, u0:u1].astype(np.float32), (0, 0), 1.0)
            vv, uu = np.mgrid[v0:v1, u0:u1]
            x, y = (uu - cu) / r, -(vv - cv_) / r
            inside = x * x + y * y < 0.9
            if not inside.any():
                continue
            k = int(np.argmax(np.where(inside, crop, -np.inf)))
            nx, ny = x.ravel()[k], y.ravel()[k]
            nz = np.sqrt(max(0.0, 1.0 - nx * nx - ny * ny))
            acc[i] += (2 * nz * nx, 2 * nz * ny, 2 * nz * nz - 1.0)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    if np.any(norm < 1e-9):
        return None
    return acc / norm


def refined_shifts(scan: StackScan, shifts: np.ndarray, lights: np.ndarray, *,
                   window_px: int = _REFINE_WINDOW_PX,
                   iterations: int = _REFINE_ITERATIONS) -> np.ndarray:
    """(N, 2) drifts refined against each frame's leave-one-out PTM prediction under its
    own light (calibration.align with ``directions``), starting from ``shifts``."""
    from calibration._drift_model import refine_with_model
    from calibration.align import DriftEstimator

    mag = float(np.abs(shifts).max()) if len(shifts) else 0.0
    est = DriftEstimator(scan.size_px, window_px=window_px, max_drift_px=max(24.0, mag + 4.0))
    for i in range(scan.n_frames):
        est.add(scan.gray[i])
    _u0, _v0, rw, rh = est.region_px
    out, _last = refine_with_model(est._lum, shifts, lights, margin=est.margin, size=(rw, rh),
                                   iterations=iterations)
    return out


def verify_shifts(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                   threshold_px: float) -> tuple[np.ndarray, int]:
    """Keep a frame's shift only when it exceeds the threshold and the spheres moved by it
    too (within 0.15 px + 10 %, and by more than the threshold themselves); shifts over
    3 px are kept as measured; all others are set to zero (the dead band applies per
    frame)."""
    from calibration.spheres import stack_median

    lights = rough_lights(scan, spheres, shifts) if scan.n_frames >= 8 else None
    if lights is not None:  # the spheres give the lights: refine, then apply the dead band
        out = refined_shifts(scan, shifts, lights)
        out[np.hypot(out[:, 0], out[:, 1]) <= threshold_px] = 0.0
        return out, 0
    out = shifts.copy()
    rejected = 0
    mag = np.hypot(shifts[:, 0], shifts[:, 1])
    crops = []
    for s in spheres:
        native = scan.crop_stack(crop_box(s.center_px, s.radius_px, scan.size_px, margin=1.3))
        crops.append((native, _grad(stack_median(native))))
    out[mag <= threshold_px] = 0.0
    # a drift this large cannot be the light-dependent bias of the scene measurement (≤ 1.4
    # px measured on the simulated relief); the rim check against the stack median would
    # fail anyway (the median of a drifting stack is smeared), so it is trusted as measured
    for i in np.nonzero((mag > threshold_px) & (mag <= _TRUSTED_DRIFT_PX))[0]:
        seen = np.median([_sphere_shift(nat, ref, int(i)) for nat, ref in crops], axis=0)
        if (np.hypot(*(seen - shifts[i])) > 0.15 + 0.1 * mag[i]
                or np.hypot(*seen) <= threshold_px):
            out[i] = 0.0
            rejected += 1
    return out, rejected
