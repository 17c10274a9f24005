"""The drift the spheres' rims show: a check of the measured shifts, and a fallback for
frames the refinement under the calibrated lights could not trust.

:func:`verify_shifts` keeps the graph's shifts (calibration.drift_use) only where the
spheres' rims moved by them too; :func:`rims_for_untrusted` reads the shift of a frame that
matches its Lambertian prediction poorly from the rims in that frame itself.
"""

from __future__ import annotations

import numpy as np

from calibration.scan import StackScan
from calibration.spheres import Sphere, crop_box

_TRUSTED_DRIFT_PX = 3.0  # shifts above this are used without the rim check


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


def _rim_reference(scan: StackScan, sphere: Sphere) -> tuple[np.ndarray, np.ndarray]:
    """A sphere's native crop of every frame and the gradient image of their median."""
    from calibration.spheres import stack_median

    native = scan.crop_stack(crop_box(sphere.center_px, sphere.radius_px, scan.size_px,
                                      margin=1.3))
    return native, _grad(stack_median(native))


def verify_shifts(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                   threshold_px: float) -> tuple[np.ndarray, int]:
    """Keep a frame's shift only when it exceeds the threshold and the spheres moved by it
    too (within 0.15 px + 10 %, and by more than the threshold themselves); shifts over
    3 px are kept as measured; all others are set to zero (the dead band applies per
    frame)."""
    out = shifts.copy()
    rejected = 0
    mag = np.hypot(shifts[:, 0], shifts[:, 1])
    out[mag <= threshold_px] = 0.0
    # a drift this large cannot be the light-dependent bias of the scene measurement (≤ 1.4
    # px measured on the simulated relief); the rim check against the stack median would
    # fail anyway (the median of a drifting stack is smeared), so it is trusted as measured
    check = np.nonzero((mag > threshold_px) & (mag <= _TRUSTED_DRIFT_PX))[0]
    # the rims' references (stack medians) are only needed when some frame is checked
    crops = [_rim_reference(scan, s) for s in spheres] if check.size else []
    for i in check:
        seen = np.median([_sphere_shift(nat, ref, int(i)) for nat, ref in crops], axis=0)
        if (np.hypot(*(seen - shifts[i])) > 0.15 + 0.1 * mag[i]
                or np.hypot(*seen) <= threshold_px):
            out[i] = 0.0
            rejected += 1
    return out, rejected


def _rim_shift(scan: StackScan, sphere: Sphere, frame: int, start_px: np.ndarray
               ) -> np.ndarray | None:
    """Where ``sphere`` sits in ``frame`` against frame 1, from that frame's own rim: the
    steepest edges on 180 rays around the expected place (``start_px`` shift, ±10 % of the
    radius), the stronger half of them (the lit side; a grazing light leaves the other
    side against the sphere's shadow), then the centre's offset at the known radius by
    least squares with 1 px outliers dropped. None when too few edges remain."""
    from calibration.circle import radial_edge_points

    box = crop_box(sphere.center_px, sphere.radius_px, scan.size_px, margin=1.3)
    img = scan.crop_linear(frame, box)
    c = np.array(sphere.center_px) + start_px - (box[0], box[1])
    r = sphere.radius_px
    pts, strength = radial_edge_points(img, c, r, n_rays=180, search=0.1, step_px=0.25)
    keep = strength >= np.median(strength) if len(pts) else np.zeros(0, bool)
    pts = pts[keep]
    delta = np.zeros(2)
    for _ in range(3):
        if len(pts) < 30:
            return None
        d = pts - (c + delta)
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
        resid = np.sum(d * u, axis=1) - r
        step = np.linalg.lstsq(u, resid, rcond=None)[0]
        delta += step
        pts = pts[np.abs(resid - u @ step) <= 1.0]
    return start_px + delta


def rims_for_untrusted(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                       trusted: np.ndarray, *, agree_px: float = 0.5,
                       off_px: float = 1.0) -> tuple[np.ndarray, int]:
    """Shifts of the frames the refinement could not trust, read from the spheres' rims.

    A frame that matches its Lambertian prediction poorly (a grazing light: long shadows)
    keeps a shift the refinement did not check. Each sphere's rim in that frame
    (:func:`_rim_shift`) says where the sphere sits; where at least two spheres agree
    (within ``agree_px``) and differ from the shift by more than ``off_px``, their shift
    replaces it. A rim read in a frame lit at grazing is itself ~0.4 px off (simulated,
    10° lights: the lit side's edge), so only shifts that far off are replaced. Returns
    the shifts and how many were replaced.
    """
    untrusted = np.flatnonzero(~np.asarray(trusted, bool))
    if len(spheres) < 2 or untrusted.size == 0:
        return shifts, 0
    out = shifts.copy()
    replaced = 0
    for i in untrusted:
        seen = [_rim_shift(scan, s, int(i), shifts[i]) for s in spheres]
        seen = np.array([x for x in seen if x is not None])
        if len(seen) < 2:
            continue
        centre = np.median(seen, axis=0)
        if (np.hypot(*(seen - centre).T).max() <= agree_px
                and np.hypot(*(centre - shifts[i])) > off_px):
            out[i] = centre
            replaced += 1
    return out, replaced
