"""The drift read from the spheres' rims (calibration.rim_drift)."""

from __future__ import annotations

import numpy as np
from _scenes import light_error_deg, scene, truth

from calibration.entry import CalibrationOptions, calibrate


def test_a_grazing_frame_the_refinement_cannot_trust_is_shifted_by_its_rims(
        tmp_path_factory):
    """512 px, two 128 px spheres, 6 px drifts: frame 16 (a 10° light, long shadows) matches
    its Lambertian prediction poorly and kept a graph shift 4.4 px off. Measured: lights
    0.38° / 8.45° mean / max before, 0.22° / 1.22° with that frame shifted as its rims moved
    (they read it 0.57 px off: a rim lit at grazing shows its lit side's edge)."""
    folder = scene(tmp_path_factory, size_px=(512, 512), lights="49", spheres=2,
                   sphere_diameter_px=128, material="wood", drift_px=6.0, seed=499)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert res.alignment["applied"]
    assert "shifted as their spheres' rims moved" in res.alignment["reason"]
    used = -np.array(res.alignment["warps"])[:, :, 2]
    miss = np.hypot(*(used - np.array(t["drift_px"])).T)
    assert miss.max() <= 1.0, miss.max()
    err = light_error_deg(res, t)
    print(f"lights mean {err.mean():.2f}° max {err.max():.2f}°; drift applied max "
          f"{miss.max():.2f} px off")
    assert err.mean() <= 0.3 and err.max() <= 2.0


def test_frames_left_unshifted_on_a_metal_relief_are_shifted_by_their_rims(
        tmp_path_factory):
    """512×384, two 100 px spheres on a metal relief, 35 mm lens, 6 px drifts: the scene is
    not Lambertian, so the refinement is not credible and the graph's shifts that its own
    consistency or the rims' check turned down stay at zero: lights 6.45° / 14.9° mean /
    max. Those frames read from their rims (the pinhole cone's outline): 2.43° / 6.11°.
    Every frame read from its rims, the spheres fitted again on the stack that registers:
    measured 0.60° / 4.97°."""
    folder = scene(tmp_path_factory, size_px=(512, 384), lights="49", spheres=2,
                   sphere_diameter_px=100, material="metal", drift_px=6.0, focal_mm=35.0,
                   seed=255)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert "every frame shifted as its spheres' rims moved" in res.alignment["reason"]
    err = light_error_deg(res, t)
    print(f"lights mean {err.mean():.2f}° max {err.max():.2f}°")
    assert err.mean() <= 1.0 and err.max() <= 6.0


def test_rims_in_every_frame_need_every_sphere_read_in_most_frames(monkeypatch):
    """Each frame's shift is the median of its spheres' rim readings, frame 1 untouched, a
    frame read on fewer than half its spheres kept; but where one sphere's rim is read in
    under 80 % of the frames (the real coin: 22 % and 68 %, its two spheres 2–5 px apart),
    nothing is."""
    from calibration import rim_drift
    from calibration.spheres import Sphere

    n = 11
    truth_px = np.column_stack([np.linspace(0.0, 2.0, n), np.linspace(0.0, -1.0, n)])
    unread = {1: set(), 2: {5}}

    def fake_rim(scan, sphere, frame, start_px, outline_px=None):
        if frame in unread[sphere.id]:
            return None
        return truth_px[frame] + {1: 0.1, 2: -0.1, 3: 0.0}[sphere.id]

    monkeypatch.setattr(rim_drift, "_rim_shift", fake_rim)
    spheres = [Sphere(k, (50.0 + 100 * k, 50.0), 20.0) for k in (1, 2, 3)]
    unread[3] = {5}  # frame 5: one of three read
    start = np.full((n, 2), 9.0)
    out = rim_drift.rims_in_every_frame(None, spheres, start)
    read = np.arange(n) != 5
    np.testing.assert_allclose(out[1:][read[1:]], truth_px[1:][read[1:]], atol=1e-12)
    np.testing.assert_array_equal(out[[0, 5]], start[[0, 5]])
    unread[3] = set()  # two of three: the median of the two
    np.testing.assert_allclose(rim_drift.rims_in_every_frame(None, spheres, start)[5],
                               truth_px[5] + 0.05, atol=1e-12)
    unread[2] = {1, 2, 3}  # 70 % of the frames after the first
    assert rim_drift.rims_in_every_frame(None, spheres, start) is None
