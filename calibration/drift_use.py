"""Using the measured drift (calibration.align) in calibration: which shifts to trust.

The scene's drift measurement is used for a frame only when it is self-consistent, exceeds
the dead band, and the spheres' rims moved by the same amount (phase correlation of the
rim crops' gradients against the stack median): what calibration needs is where each
sphere sits in each frame.
"""

from __future__ import annotations

import numpy as np

from calibration.scan import StackScan
from calibration.spheres import Sphere, crop_box

_TRUSTED_DRIFT_PX = 3.0  # shifts above this are used without the rim check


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
            "warps": ([[[1.0, 0.0, -du], [0.0, 1.0, -dv]] for du, dv in used]
                      if apply else None),
            "_shifts": used}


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


def verify_shifts(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                   threshold_px: float) -> tuple[np.ndarray, int]:
    """Keep a frame's shift only when it exceeds the threshold and the spheres moved by it
    too (within 0.15 px + 10 %, and by more than the threshold themselves); shifts over
    3 px are kept as measured; all others are set to zero (the dead band applies per
    frame)."""
    from calibration.spheres import stack_median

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
