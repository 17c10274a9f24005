"""The second pass's choice of frames whose shifts are read from the spheres' rims."""

from __future__ import annotations

import numpy as np

from calibration import second_pass
from calibration.drift_use import RefinedDrift
from calibration.highlights import Highlight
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


def test_the_rim_cones_are_read_where_the_affine_maps_put_each_sphere(monkeypatch):
    """After the affine check each sphere's highlights are searched at its own offsets
    (S, N, 2); its rim cone must be read on the stack registered by those same offsets,
    not by the translation (which leaves a rolled sphere's rim smeared)."""
    seen = {}

    def fake_cones(scan, spheres, f_px, *, cache=None, shifts_px=None):
        seen["shifts_px"] = np.asarray(shifts_px).copy()
        return [None] * len(spheres)

    monkeypatch.setattr(second_pass, "sphere_cones", fake_cones)

    class _Scan:
        n_frames = 3
        size_px = (200, 100)

    spheres = [Sphere(1, (50.0, 50.0), 20.0), Sphere(2, (150.0, 50.0), 20.0)]
    shifts = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    offsets = np.stack([shifts + [0.0, -0.4], shifts + [0.0, 0.4]])
    warps = np.tile(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), (3, 1, 1))
    empty = [[Highlight(s.id, i, None, False, True, np.inf, 0.0, 0.0) for i in range(3)]
             for s in spheres]
    second_pass.directions_pass(_Scan(), spheres, empty, shifts, 1000.0, {}, warps=warps,
                                offsets_px=offsets)
    np.testing.assert_array_equal(seen["shifts_px"], offsets)
    second_pass.directions_pass(_Scan(), spheres, empty, shifts, 1000.0, {})
    np.testing.assert_array_equal(seen["shifts_px"], shifts)
