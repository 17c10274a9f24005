"""Using the affine measurement (calibration.affine) in calibration: when to measure it,
whether to register with it, and where each sphere then sits in each frame."""

from __future__ import annotations

import numpy as np

from calibration.affine import affine_decision, measure_affine
from calibration.drift_use import RefinedDrift
from calibration.scan import StackScan
from calibration.spheres import Sphere, refit_registered


def affine_stage(scan: StackScan, spheres: list[Sphere], refined: RefinedDrift | None,
                 lights: np.ndarray, alignment: dict, *, asked: bool, threshold_px: float,
                 refit: bool, lightfield=None
                 ) -> tuple[list[Sphere], np.ndarray, np.ndarray] | None:
    """Measure the drift in several squares and register with one similarity per frame
    when it is asked (``--align affine``) or departs from the translation beyond the dead
    band; measured only when the translation was refined credibly under the lights and
    either asked or registered (a roll without any drift at the centre goes unseen).

    Updates ``alignment`` (``affine``: what was measured and why; with the affine applied,
    ``model``, ``warps``, ``reason``, ``roll_deg``, ``scale``). Returns None, or the spheres
    (refitted on their own registered crops when ``refit``), each sphere's offset in every
    frame (S, N, 2) and the (N, 2, 3) warps (each frame's pixel to frame 1's).
    """
    if refined is None or not refined.credible:
        if asked:
            alignment["affine"] = ("--align affine asked, but the drift could not be refined "
                                   "under the calibrated lights; translation kept")
        return None
    if not (asked or alignment.get("applied")):
        return None
    # unless asked, the squares toward the edges' middles first: a similarity within the
    # dead band of the translation at every frame's corners would not be applied
    aff = measure_affine(scan, spheres, refined.shifts_px, lights, centre=refined,
                         lightfield=lightfield, settle_px=None if asked else threshold_px)
    apply, why = affine_decision(aff, threshold_px=threshold_px, asked=asked)
    alignment["affine"] = why
    if not apply:
        return None
    offsets = np.stack([aff.offsets_at(s.center_px) for s in spheres])
    if refit:
        spheres = [refit_registered(scan, [s], offsets[k], search=False, gain=np.inf)[0][0]
                   for k, s in enumerate(spheres)]
        offsets = np.stack([aff.offsets_at(s.center_px) for s in spheres])
    warps = aff.warps
    alignment.update(applied=True, model="affine", warps=np.round(warps, 6).tolist(),
                     reason=alignment["reason"] + "; " + why,
                     roll_deg=np.round(aff.roll_deg(), 5).tolist(),
                     scale=np.round(aff.scale(), 7).tolist())
    return spheres, offsets, warps
