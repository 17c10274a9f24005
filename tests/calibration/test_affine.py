"""Affine registration: the similarity fit, the decision, and a stack whose camera rolled."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import angle_deg, scene, true_directions, truth

from calibration.affine import AffineDrift, affine_decision, fit_similarity, invert_affine
from simulators.scene.camera_motion import registration_error_px
from simulators.scene.camera_motion import similarity as _similarity


def test_fit_recovers_a_similarity_and_ignores_one_bad_square():
    m = _similarity(0.12, 1.0015, (2.5, -1.25), (255.5, 255.5))
    pts = np.array([[100.0, 100.0], [256, 90], [410, 110], [95, 260], [256, 256], [420, 250],
                    [100, 400], [250, 415], [405, 405]])
    drifts = pts @ m[:, :2].T + m[:, 2] - pts
    fit, rms = fit_similarity(pts, drifts)
    assert np.allclose(fit, m, atol=1e-9) and rms < 1e-9
    bad = drifts.copy()
    bad[3] += (0.8, -0.6)  # one square's refinement gone wrong by 1 px
    fit, _rms = fit_similarity(pts, bad)
    corners = np.array([[0.0, 0.0], [511, 0], [0, 511], [511, 511]])
    err = np.linalg.norm(corners @ (fit - m)[:, :2].T + (fit - m)[:, 2], axis=1)
    assert err.max() < 0.05


def test_inverse_maps_back():
    m = _similarity(-0.3, 0.998, (4.0, 1.0), (100.0, 80.0))
    back = invert_affine(m)
    p = np.array([[0.0, 0.0], [300, 200], [17, 250]])
    q = p @ m[:, :2].T + m[:, 2]
    assert np.allclose(q @ back[:, :2].T + back[:, 2], p, atol=1e-9)


def _drift(excess: float, sigma: float, rms: float, n: int = 20,
           squares: int = 5) -> AffineDrift:
    fwd = np.tile(np.array([[1.0, 0, 0], [0, 1.0, 0]]), (n, 1, 1))
    return AffineDrift(np.zeros((squares, 2)), np.zeros((n, squares, 2)), fwd,
                       np.r_[np.nan, np.full(n - 1, rms)], np.r_[0.0, np.full(n - 1, excess)],
                       np.r_[np.inf, np.full(n - 1, sigma)])


@pytest.mark.parametrize(("excess", "sigma", "rms", "asked", "applied"), [
    (1.0, 0.05, 0.03, False, True),  # well beyond the dead band
    (0.2, 0.05, 0.03, False, False),  # within it
    (0.4, 0.2, 0.03, False, False),  # beyond it, but not by twice the uncertainty
    (0.2, 0.05, 0.03, True, True),  # asked: whatever the size
    (1.0, 0.05, 0.3, True, False),  # the local drifts are not one motion
])
def test_decision(excess, sigma, rms, asked, applied):
    got, why = affine_decision(_drift(excess, sigma, rms), threshold_px=0.25, asked=asked)
    assert got == applied, why
    assert affine_decision(None, threshold_px=0.25, asked=True)[0] is False


def test_four_squares_do_not_decide_alone():
    """Measured in four squares only, a similarity well beyond the dead band is not applied
    unasked (its four parameters fit the squares' own bias too), but is when asked."""
    four = _drift(1.0, 0.05, 0.03, squares=4)
    got, why = affine_decision(four, threshold_px=0.25, asked=False)
    assert not got and "fewer than 5 squares" in why
    assert affine_decision(four, threshold_px=0.25, asked=True)[0]


# ------------------------------------------------------------- a stack whose camera rolled

def _rolled(tmp_path_factory, roll_deg: float, name: str):
    """The 512 px stone scene (49 lights, two 120 px spheres, PNG16) with every frame after
    the first moved by a random similarity about the frame centre: roll ±``roll_deg``,
    scale ±0.2 % (none without a roll), shift ±3 px. Returns the folder, the truth and the
    (N, 2, 3) maps of frame 1's pixels onto each frame's."""
    from simulators.scene.camera_motion import move_camera

    sim = scene(tmp_path_factory, size_px=(512, 512), lights="49", spheres=2,
                sphere_diameter_px=120.0, format="png16")
    out = tmp_path_factory.mktemp(name)
    maps = move_camera(sim / "frames", out, roll_deg=roll_deg,
                       scale_pct=0.2 if roll_deg > 0 else 0.0, shift_px=3.0)
    return out, truth(sim), maps


@pytest.mark.slow
def test_a_rolled_camera_is_registered_by_similarities(tmp_path_factory):
    """Rolls of ±0.15° move the corners by up to ~1 px against the centre. Measured: maps
    within 0.10 px mean at the frame corners (translation alone 0.71 px), 0.06 px median
    at the spheres, lights 0.10° mean (translation alone 0.99°), spheres refitted on their
    registered crops within 0.1 px."""
    from calibration.entry import CalibrationOptions, calibrate

    folder, t, maps = _rolled(tmp_path_factory, 0.15, "rolled")
    true = true_directions(t)
    res = calibrate(folder, CalibrationOptions())
    al = res.alignment
    assert al["applied"] and al["model"] == "affine", al["reason"]
    assert "in 5 squares" not in al["affine"]  # a roll: the corners' squares too
    assert next(s for s in res.steps if s.name == "affine").done
    warps = np.array(al["warps"])
    corners = [[0, 0], [511, 0], [0, 511], [511, 511]]
    err = registration_error_px(warps, maps, corners)
    at_spheres = registration_error_px(warps, maps, [s.center_px for s in res.spheres])
    light = angle_deg(res.lights.directions, true)
    only_shift = calibrate(folder, CalibrationOptions(align="translation"))
    shift_err = registration_error_px(np.array(only_shift.alignment["warps"]), maps, corners)
    shift_light = angle_deg(only_shift.lights.directions, true)
    print(f"similarity: corners mean {err.mean():.3f} px (median {np.median(err):.3f}), "
          f"spheres median {np.median(at_spheres):.3f} px, lights mean {light.mean():.3f}° "
          f"median {np.median(light):.3f}°; translation: corners mean {shift_err.mean():.3f} "
          f"px, lights mean {shift_light.mean():.3f}°")
    assert err.mean() <= 0.2 and np.median(err) <= 0.15
    assert np.median(at_spheres) <= 0.15
    assert light.mean() <= 0.25 and np.median(light) <= 0.2
    assert shift_err.mean() >= 2 * err.mean() and shift_light.mean() >= 2 * light.mean()
    for s in res.spheres:
        ts = min(t["spheres"], key=lambda q: np.hypot(q["center_px"][0] - s.center_px[0],
                                                      q["center_px"][1] - s.center_px[1]))
        assert np.hypot(s.center_px[0] - ts["center_px"][0],
                        s.center_px[1] - ts["center_px"][1]) <= 0.15


@pytest.mark.slow
def test_a_shifted_camera_stays_translation(tmp_path_factory):
    """The same stack with shifts only: the similarity is measured and declined (measured:
    roll ≤ 0.004°, excess at the corners ≤ 0.05 px) on the centre and the edges' middles
    alone (the four squares toward the corners are not refined); every frame within
    0.12 px (a 10° frame that the graph left 2.6 px off is re-started where its
    prediction matches)."""
    from calibration.entry import CalibrationOptions, calibrate

    folder, t, maps = _rolled(tmp_path_factory, 0.0, "shifted")
    res = calibrate(folder, CalibrationOptions())
    al = res.alignment
    assert al["applied"] and al["model"] == "translation", al["reason"]
    assert "translation kept" in al["affine"]
    assert "in 5 squares" in al["affine"], al["affine"]
    err = registration_error_px(np.array(al["warps"]), maps, [[0, 0], [511, 0], [0, 511], [511, 511]])
    assert np.median(err) <= 0.05 and err.max() <= 0.15
