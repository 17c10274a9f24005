"""Bad input: one clear line on stderr, exit 2, and nothing written (issue 11)."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
from _scenes import scene, true_directions

from rtiacq.cli import main


def _frames(folder, n=6, size=(160, 120), *, disc=None, seed=0):
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    base = cv2.GaussianBlur(rng.uniform(40, 200, (size[1], size[0])), (0, 0), 3)
    for i in range(n):
        img = np.clip(base * (0.6 + 0.08 * i), 0, 255)
        if disc is not None:
            cv2.circle(img, disc[0], disc[1], 255, -1)
        cv2.imwrite(str(folder / f"img_{i + 1:02d}.png"), img.astype(np.uint8))
    return folder


def _run(capsys, *argv):
    rc = main(["calibrate", *map(str, argv)])
    lines = capsys.readouterr().err.strip().splitlines()
    # warnings (e.g. from the .lp reader) may come first; the error is exactly one line
    err = [ln for ln in lines if not ln.startswith("rtiacq: warning:")]
    assert all(ln.startswith("rtiacq: error:") for ln in err)
    return rc, err


def _nothing_written(out):
    assert not out.exists()
    assert not [p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.")]


def test_no_sphere_found_hints_spheres(tmp_path, capsys):
    src = _frames(tmp_path / "in")
    out = tmp_path / "cal"
    rc, err = _run(capsys, src, "--out", out)
    assert rc == 2 and len(err) == 1
    assert "no reflective sphere found" in err[0] and "--spheres" in err[0]
    _nothing_written(out)


def test_a_real_relief_without_a_sphere_is_said_so(shared_data, tmp_path, capsys):
    """RealRTI item7 (a clay leaf, cropped: no sphere in the frame). A vein crossing drew a
    trail and a circle (r 16) with a highlight in 11 of 48 frames, and was calibrated as a
    sphere; every real sphere measured shows one in all frames (MIN_LIT_SHARE)."""
    out = tmp_path / "cal"
    rc, err = _run(capsys, shared_data / "realrti" / "item7", "--out", out)
    assert rc == 2 and len(err) == 1
    assert "no reflective sphere found" in err[0] and "11 of 48 frames" in err[0]
    assert "--spheres" in err[0]
    _nothing_written(out)


def test_frames_of_different_sizes(tmp_path, capsys):
    src = _frames(tmp_path / "in", n=3, size=(160, 120))
    _frames(src, n=0)
    for i in range(3):
        cv2.imwrite(str(src / f"other_{i}.png"), np.full((100, 90), 90, np.uint8))
    out = tmp_path / "cal"
    rc, err = _run(capsys, src, "--out", out)
    assert rc == 2 and len(err) == 1
    assert "mismatched frame sizes" in err[0]
    _nothing_written(out)


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    return scene(tmp_path_factory, size_px=(512, 512), lights=25, spheres=2,
                 sphere_diameter_px=150.0)


def test_corrupt_frame_is_named(sim, tmp_path, capsys):
    src = tmp_path / "in"
    shutil.copytree(sim / "frames", src)
    shutil.copy(sim / "lights.lp", src / "lights.lp")
    bad = sorted(src.glob("*.jpg"))[7]
    data = bad.read_bytes()
    bad.write_bytes(data[: len(data) // 3])
    out = tmp_path / "cal"
    rc, err = _run(capsys, src, "--out", out)
    assert rc == 2 and len(err) == 1
    assert bad.name in err[0]
    _nothing_written(out)


def test_lp_that_does_not_match_the_folder(sim, tmp_path, capsys):
    src = tmp_path / "in"
    shutil.copytree(sim / "frames", src)
    (src / "lights.lp").write_text("3\nzz1.jpg 0 0 1\nzz2.jpg 0 0.6 0.8\nzz3.jpg 0.6 0 0.8\n")
    out = tmp_path / "cal"
    rc, err = _run(capsys, src, "--out", out)
    assert rc == 2 and len(err) == 1
    assert "lights.lp" in err[0]
    _nothing_written(out)


def test_sphere_saturated_in_every_frame(tmp_path, capsys):
    src = _frames(tmp_path / "in", disc=((80, 60), 30))
    spheres = tmp_path / "spheres.json"
    spheres.write_text(json.dumps({"format_version": "1.0", "spheres": [
        {"center_px": [80, 60], "radius_px": 30, "kind": "black"}]}))
    out = tmp_path / "cal"
    rc, err = _run(capsys, src, "--out", out, "--spheres", spheres)
    assert rc == 2 and len(err) == 1
    assert "saturated in every frame" in err[0]
    _nothing_written(out)


def test_good_run_writes_every_output_and_a_summary(sim, tmp_path, capsys):
    out = tmp_path / "cal"
    rc = main(["calibrate", str(sim), "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    for name in ("calibration.json", "lights.lp", "lightfield.npz", "report/sphere_1.png",
                 "report/sphere_2.png", "report/lightmap.png"):
        assert (out / name).is_file(), name
    assert "sphere 1" in text and "model: directional" in text
    def finite_only(token):
        raise AssertionError(f"calibration.json holds {token}")

    doc = json.loads((out / "calibration.json").read_text(), parse_constant=finite_only)
    assert doc["format_version"] == "1.0"
    import calibration
    from calibration import entry

    assert calibration.calibrate is entry.calibrate  # the one entry point, re-exported
    assert {s["name"] for s in doc["steps"]} >= {"decode", "find_spheres", "highlights",
                                                  "light_model", "flat_field"}
    assert all(s["reason"] for s in doc["steps"])
    assert len(doc["lights"]) == 25 and len(doc["highlights"]) == 50
    assert len(doc["alignment"]["measured_drift_px"]) == 25


def test_dark_frame_is_left_out_and_subtracted(sim, tmp_path, capsys):
    src = tmp_path / "in"
    shutil.copytree(sim / "frames", src)
    first = cv2.imread(str(sorted(src.glob("*.jpg"))[0]))
    cv2.imwrite(str(src / "zz_dark.png"), np.full_like(first, 12))
    out = tmp_path / "cal"
    rc = main(["calibrate", str(src), "--out", str(out), "--dark", "zz_dark.png",
               "--align", "off"])
    assert rc == 0
    doc = json.loads((out / "calibration.json").read_text())
    assert doc["intensity"]["dark_frame"] == "zz_dark.png"
    assert len(doc["lights"]) == 25
    step = next(s for s in doc["steps"] if s["name"] == "dark_frame")
    assert step["done"] and "linear" in step["reason"]
    t = json.loads((sim / "truth" / "truth.json").read_text())
    true = true_directions(t)
    est = np.array([lt["direction"] for lt in doc["lights"]])
    err = np.degrees(np.arccos(np.clip((est * true).sum(1), -1, 1)))
    assert err.mean() <= 0.3


def test_white_region_outside_the_frames(sim, tmp_path, capsys):
    out = tmp_path / "cal"
    rc, err = _run(capsys, sim / "frames", "--out", out, "--white-region", "10,10,5000,20")
    assert rc == 2 and len(err) == 1
    assert "--white-region 10,10,5000,20" in err[0] and "outside" in err[0]
    _nothing_written(out)
