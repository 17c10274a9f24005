"""The second pass's choice of frames whose shifts are read from the spheres' rims."""

from __future__ import annotations

import numpy as np

from calibration import second_pass
from calibration.drift_use import RefinedDrift
from calibration.spheres import Sphere


def test_rims_read_only_frames_that_match_their_prediction_poorly(monkeypatch):
    """With a credible refinement, a frame untrusted for its misfit alone (NCC ≥ 0.95) keeps
    its refined shift: on stress scene 2_10 (four 15.7 px spheres) the rims of such a frame,
    lit at 13.5°, read 1.62 px off where the refinement was 0.09 px off. Frames below 0.95,
    and frames without a light, are still read."""
    seen = {}

    def fake_rims(scan, spheres, shifts, check, start, *, outlines_px):
        seen["check"] = np.asarray(check).copy()
        return shifts, np.zeros(0, int)

    monkeypatch.setattr(second_pass, "rims_for_untrusted", fake_rims)
    monkeypatch.setattr(second_pass, "sphere_outlines", lambda *a, **k: [None, None])
    n = 5
    match = np.array([1.0, 0.99, 0.953, 0.70, np.nan])
    trusted = np.array([True, True, False, False, False])
    refined = RefinedDrift(np.zeros((n, 2)), match, trusted, True)
    spheres = [Sphere(1, (50.0, 50.0), 20.0), Sphere(2, (150.0, 50.0), 20.0)]
    alignment = {"applied": True, "measured_drift_px": np.zeros((n, 2)).tolist(),
                 "reason": "r"}
    second_pass._rims_where_unvouched(None, spheres, np.zeros((n, 2)), refined,
                                      np.zeros((n, 2)), alignment, None, {})
    assert seen["check"].tolist() == [False, False, False, True, True]
