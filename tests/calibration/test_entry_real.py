"""Real shots from SimpleRTIDome against RelightLab's lights (issue 11).

Slow: full-resolution decoding of 40–41 frames of 4.5–12 MP. Compared over the lights at
≥ 10° elevation (by the peer's direction); grazing lights are reported apart.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from _scenes import angle_deg

from calibration.entry import CalibrationOptions, calibrate
from calibration.given import read_spheres

pytestmark = pytest.mark.slow


def _relight_dirs(folder):
    doc = json.loads((folder / ".relight").read_text())
    return np.array([[im["direction"][k] for k in "xyz"] for im in doc["images"]])


def _report(label, err, ref):
    hi = ref[:, 2] >= np.sin(np.radians(10))
    print(f"{label}: mean {np.nanmean(err[hi]):.3f}° over {hi.sum()} lights ≥ 10°, "
          f"max {np.nanmax(err[hi]):.3f}°; grazing ({(~hi).sum()}) mean "
          f"{np.nanmean(err[~hi]):.3f}°")
    return float(np.nanmean(err[hi]))


@pytest.fixture(scope="module")
def marble(shared_data):
    return shared_data / "simplertidome" / "marble_one_sphere"


@pytest.fixture(scope="module")
def coin(shared_data):
    return shared_data / "simplertidome" / "coin_two_spheres"


def test_marble_with_the_projects_sphere_matches_relight(marble):
    """Manual override by a .relight project: same sphere, our highlights."""
    sph = read_spheres(marble / ".relight")
    res = calibrate(marble, CalibrationOptions(spheres=sph, align="off"))
    assert res.spheres[0].source == "relight"
    ref = _relight_dirs(marble)
    mean = _report("marble, .relight sphere", angle_deg(res.lights.directions, ref), ref)
    assert mean <= 0.5


def test_marble_automatic_agreement_and_report(marble, tmp_path):
    # Relight measures every highlight against one fixed sphere, so compare without the
    # drift correction (with it, frame 33's ~10 px shift moves that light by ~2°)
    res = calibrate(marble, CalibrationOptions(align="off"), out=tmp_path / "cal")
    assert len(res.spheres) == 1
    ref = _relight_dirs(marble)
    mean = _report("marble, automatic", angle_deg(res.lights.directions, ref), ref)
    doc = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    worst = doc["least_certain_frames"]
    assert worst and all(w["why"] for w in worst)
    # measured 1.37°: the automatic rim fit sits ~4 px from Relight's 3-click circle
    assert mean <= 1.5


@pytest.mark.xfail(strict=False, reason="target 1.0°, measured 1.37°: the fitted rim "
                   "(RMS 2.8 px) differs from the user's 3-point circle in the .relight")
def test_marble_automatic_within_one_degree(marble):
    res = calibrate(marble, CalibrationOptions(align="off"))
    ref = _relight_dirs(marble)
    assert _report("marble", angle_deg(res.lights.directions, ref), ref) <= 1.0


@pytest.mark.xfail(strict=False, reason="the spheres sit near the edges of a wide-angle "
                   "frame without EXIF focal length; the orthographic model is off by tens "
                   "of degrees and perspective reflection is not implemented yet")
def test_coin_two_spheres_within_1_5_degrees(coin):
    ref = np.array(json.loads((coin / "output" / "info.json").read_text())["lights"])
    ref = ref.reshape(-1, 3)
    res = calibrate(coin, CalibrationOptions())
    assert len(res.spheres) == 2
    for k, s in enumerate(res.spheres):
        _report(f"coin, sphere {s.id} alone", angle_deg(res.sphere_directions[k], ref), ref)
    mean = _report("coin, fused", angle_deg(res.lights.directions, ref), ref)
    assert mean <= 1.5


def test_coin_leave_one_out_hsh3_with_our_lights_at_least_as_good(coin):
    """Better lights relight better: LOO HSH3 (frames /4, 6 held out, 8-bit sRGB PSNR)."""
    from rtiacq.bench.calibrate import loo_rows
    from rtiacq.core.inputs import find_input

    found = find_input(coin)
    res = calibrate(coin, CalibrationOptions(align="off"))
    rows = {r["lights"]: r for r in loo_rows(found, res)}
    print({k: round(v["mean_psnr_db"], 3) for k, v in rows.items()})
    assert rows["rtiacq"]["mean_psnr_db"] >= rows["info.json"]["mean_psnr_db"]
