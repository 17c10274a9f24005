"""The corrected stack: written by ``--write-stack``, or applied by the readers of a
calibrated folder (INTERFACES.md §3), checked against a render of the same scene that did
not move."""

import json
import shutil

import cv2
import numpy as np
import pytest
from _scenes import scene, truth

from calibration.entry import CalibrationOptions, calibrate
from calibration.spheres import Sphere
from rtiacq.core.imageio import read_float, read_image
from rtiacq.core.mlic import MLIC


def _scenes(tmp_path_factory, drift_px):
    # the configuration of test_align's drift scenes (rendered once per session)
    return scene(tmp_path_factory, size_px=(384, 384), lights="49", spheres=2,
                 sphere_diameter_px=56.0, mm_per_px=0.2667, drift_px=drift_px)


def _shift_px(a, b):
    """Shift (du, dv) of b against a over the central 256 px (same light): phase
    correlation refined by the cross-power phase slope (calibration's drift instrument)."""
    from calibration._drift_signal import pair_shift, spectrum

    def lum(x):
        return np.ascontiguousarray(x[64:320, 64:320].mean(axis=2), dtype=np.float32)
    win = cv2.createHanningWindow((256, 256), cv2.CV_32F)
    du, dv, _resp = pair_shift(spectrum(lum(a), win), spectrum(lum(b), win), (256, 256))
    return np.array([du, dv])


@pytest.mark.slow
def test_corrected_stack_lies_where_the_still_scene_does(tmp_path_factory, tmp_path):
    """20 px drifts: the frames of ``--write-stack``, and those a reader of the calibrated
    folder gets without it, sit within 0.1 px of the same frames rendered without drift
    (the raw frames are off by the true drift). Measured: max 0.030 px for both."""
    moving, still = _scenes(tmp_path_factory, 20), _scenes(tmp_path_factory, 0)
    t = truth(moving)
    given = tuple(Sphere(k + 1, tuple(s["center_px"]), s["radius_px"])
                  for k, s in enumerate(t["spheres"]))
    out = tmp_path / "cal"
    res = calibrate(moving, CalibrationOptions(spheres=given, write_stack=True), out=out)
    assert res.alignment["applied"], res.alignment["reason"]
    doc = json.loads((out / "calibration.json").read_text())
    assert doc["stack"]["written"]
    assert doc["stack"]["corrections"] == ["registration", "intensity"]
    written = sorted((out / "frames").glob("*.png"))
    assert [p.stem for p in written] == [n.rsplit(".", 1)[0] for n in res.frames]
    first = read_image(written[0])
    assert first.pixels.dtype == np.uint16 and first.encoding == "linear"

    # the same calibration without the written stack: the reader applies the warps itself
    plain = tmp_path / "cal_plain"
    plain.mkdir()
    for name in ("lights.lp", "lightfield.npz"):
        shutil.copy(out / name, plain / name)
    doc["stack"] = {"written": False, "folder": "frames", "space": "linear", "corrections": []}
    (plain / "calibration.json").write_text(json.dumps(doc))

    true = np.asarray(t["drift_px"], np.float64).reshape(-1, 2)
    with MLIC.from_folder(out) as from_stack, MLIC.from_folder(plain) as applied:
        assert from_stack.metadata.get("corrections") is None
        assert applied.metadata["corrections"] == ["registration"]
        errs = []
        for k in range(0, len(res.frames), 4):
            ref = read_float(still / "frames" / res.frames[k])
            raw = read_float(moving / "frames" / res.frames[k])
            assert np.allclose(_shift_px(ref, raw), true[k], atol=0.15)  # the test can fail
            errs.append([np.abs(_shift_px(ref, from_stack.frame(k))).max(),
                         np.abs(_shift_px(ref, applied.frame(k))).max()])
    errs = np.array(errs)
    print(f"corrected stack against the still scene: written max {errs[:, 0].max():.3f} px, "
          f"applied by the reader max {errs[:, 1].max():.3f} px")
    assert errs.max() <= 0.1


def test_write_stack_from_the_cli_applies_dark_and_intensity_once(tmp_path_factory, tmp_path):
    """``rtiacq calibrate --write-stack --dark``: OUT/frames holds (frame − dark) / intensity
    in 16-bit linear PNG under the frames' stems, ``stack`` lists what was applied, and a
    reader of OUT takes those frames as they are (no second dark subtraction or division)."""
    from rtiacq.cli import main
    from rtiacq.core.imagewrite import write_image

    folder = scene(tmp_path_factory, size_px=(256, 256), lights="49", spheres=2,
                   sphere_diameter_px=60, material="multi", seed=1)
    dark_path = tmp_path / "dark.png"
    write_image(dark_path, np.full((256, 256, 3), 12, np.uint8))  # sRGB 12: linear 0.0037
    out = tmp_path / "cal"
    rc = main(["calibrate", str(folder / "frames"), "--out", str(out), "--align", "off",
               "--dark", str(dark_path), "--write-stack", "--no-report", "-q"])
    assert rc == 0
    doc = json.loads((out / "calibration.json").read_text())
    assert doc["stack"]["written"] and doc["stack"]["corrections"] == ["dark", "intensity"]
    assert doc["intensity"]["dark_frame"] == "dark.png"
    assert (out / doc["intensity"]["dark_frame_path"]).resolve() == dark_path.resolve()
    from rtiacq.core.lightfield import read_lightfield

    lf = read_lightfield(out / "lightfield.npz")
    dark = read_float(dark_path)
    for k in (0, 17, 48):
        name = lf.frames[k]
        raw = read_float(folder / "frames" / name)
        _d, inten = lf.rows(k, 0, 256, 256)
        want = np.clip((np.maximum(raw - dark, 0) / inten[..., None]), 0, 1)
        got = read_float(out / "frames" / (name.rsplit(".", 1)[0] + ".png"))
        assert np.abs(got - want).max() <= 2 / 65535
    with MLIC.from_folder(out) as m:
        assert m.metadata.get("corrections") is None and m.encoding == "linear"
        assert np.allclose(m.lightfield.intensity, 1.0)
        k = m.names.index(lf.frames[17].rsplit(".", 1)[0] + ".png")
        assert np.array_equal(m.frame(k), read_float(out / "frames" / m.names[k]))


def test_a_fit_of_a_calibrated_drifting_folder_uses_the_registered_frames(tmp_path_factory,
                                                                           tmp_path):
    """5 px drifts, 320 px: a PTM fitted from the calibrated folder reads the frames
    registered. Measured PTM residual RMS: stationary 0.090, drifting registered 0.089,
    drifting with ``--align off`` 0.111 (0.187 with the sphere detection before the trails
    were weighed frame by frame). The smooth relief hides the misregistration itself (the
    unregistered frames with the true lights: 0.093); what the residual shows is the lights'
    error, highlights measured against one circle while the spheres move (12.6° mean)."""
    from rtiacq.pipeline import fit_folder

    cfg = dict(size_px=(320, 320), lights="49", spheres=2, sphere_diameter_px=60, seed=3)
    rms = {}
    for label, drift, align in (("still", 0, "off"), ("registered", 5, "auto"),
                                ("unregistered", 5, "off")):
        folder = scene(tmp_path_factory, drift_px=drift, **cfg)
        cal = tmp_path / f"cal_{label}"
        res = calibrate(folder / "frames", CalibrationOptions(align=align), out=cal,
                        report=False)
        assert res.alignment["applied"] == (label == "registered")
        rms[label] = fit_folder(cal, "ptm", tmp_path / f"ptm_{label}").residual_rms
    print("PTM residual RMS: " + ", ".join(f"{k} {v:.4f}" for k, v in rms.items()))
    assert rms["registered"] <= 1.4 * rms["still"]
    assert rms["unregistered"] >= 1.15 * rms["registered"]
