"""Flat field from separate white-target frames against the simulator's true k_i."""

import json

import numpy as np
import pytest
from _scenes import scene

from calibration.entry import CalibrationOptions, calibrate
from calibration.intensity import normalise_intensity
from calibration.white_frames import intensity_from_white_frames, match_white_frames
from rtiacq.core.errors import InputError
from rtiacq.core.lightfield import read_lightfield

_NEAR = dict(size_px=(320, 320), lights=25, near_radius=3, vignetting=True,
             led_spread_pct=15, seed=5)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    """The object (4 spheres) and a flat matte white board (plaster, no relief, no
    spheres) under the same near dome: same LEDs, gains, vignetting."""
    obj = scene(tmp_path_factory, spheres=4, sphere_diameter_px=60, **_NEAR)
    board = scene(tmp_path_factory, spheres=0, material="plaster", relief_mm=0.0, **_NEAR)
    return obj, board


def _residual(got, truth, size_px):
    want = normalise_intensity(truth.intensity, truth.grid_u, truth.grid_v, size_px)
    rel = got / want - 1.0
    return float(np.sqrt(np.mean(rel ** 2))), float(np.abs(rel).max())


def test_white_frames_give_k_within_1pct_rms_2pct_max(scenes):
    """With the true light field (so that only the white-board method is judged): measured
    RMS 0.43 %, max 1.87 % over every grid node (320 px, 25 near lights). The low-pass is a local linear fit: a plain
    blur with reflected edges had read the vignetting fall-off 2 % high at the frame edge."""
    obj, board = scenes
    truth = read_lightfield(obj / "truth" / "lightfield.npz")
    paths, how = match_white_frames(board / "frames", truth.frames)
    assert how == "name"
    got, doc = intensity_from_white_frames(paths, truth, (320, 320))
    rms, mx = _residual(got, truth, (320, 320))
    print(f"white frames, true lights: k residual RMS {rms:.3%}, max {mx:.3%}")
    assert rms <= 0.01 and mx <= 0.02
    assert doc["board_texture_rms"] < 0.02


@pytest.mark.slow
def test_white_frames_through_calibrate_at_the_near_dome_scale(tmp_path_factory, tmp_path):
    """The issue's near dome (1024 px, four 150 px spheres, 3 field widths, vignetting,
    ±15 % LED gains), the board's frames given as ``white_frames``: k from calibrate's own
    light field. Measured: RMS 0.73 %, max 1.74 %. (On a 320 px scene with 60 px spheres the lights are 0.5-1.6° off at low
    elevation and the board's cosine, divided out, carries that: up to 10 %.)"""
    big = dict(_NEAR, size_px=(1024, 1024))
    obj = scene(tmp_path_factory, spheres=4, sphere_diameter_px=150, **big)
    board = scene(tmp_path_factory, spheres=0, material="plaster", relief_mm=0.0, **big)
    res = calibrate(obj / "frames", CalibrationOptions(white_frames=str(board / "frames")),
                    out=tmp_path / "cal", report=False)
    assert res.model.chosen == "near"
    doc = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert doc["intensity"]["flat_field"]["method"] == "white_frames"
    rms, mx = _residual(res.lightfield.intensity, read_lightfield(
        obj / "truth" / "lightfield.npz"), (1024, 1024))
    print(f"white frames through calibrate: k residual RMS {rms:.3%}, max {mx:.3%}")
    assert rms <= 0.01 and mx <= 0.02


def test_white_frame_count_must_match(scenes, tmp_path):
    obj, board = scenes
    few = tmp_path / "few"
    few.mkdir()
    for p in sorted((board / "frames").glob("*.jpg"))[:5]:
        (few / f"w_{p.name}").write_bytes(p.read_bytes())
    with pytest.raises(InputError, match="5 white frames for 25 lit frames"):
        calibrate(obj / "frames", CalibrationOptions(white_frames=str(few)))
    # matched by order when the names differ but the counts agree
    paths, how = match_white_frames(board / "frames", [f"x{i:02d}.jpg" for i in range(25)])
    assert how == "order" and len(paths) == 25
