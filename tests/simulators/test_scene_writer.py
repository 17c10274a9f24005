"""`simulate` writes OUT exactly as INTERFACES.md §2 says, atomically, in the asked format."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from rtiacq.core.colour import linear_to_srgb
from rtiacq.core.imageio import read_image
from rtiacq.core.lightfield import read_lightfield
from rtiacq.core.lp import read_lp
from simulators.scene import SceneConfig, build_scene, read_truth, render_frame, simulate
from simulators.scene.render import render_frame_with_mask
from simulators.scene.writer import encode_frame

SMALL = dict(size_px=(160, 128), lights=5, spheres=2, sphere_diameter_px=30, white="patches")


def test_folder_layout_and_truth_files(tmp_path):
    out = tmp_path / "sim"
    doc = simulate(SceneConfig(**SMALL), out)
    names = [f"image{i:02d}.jpg" for i in range(1, 6)]
    assert sorted(p.name for p in (out / "frames").iterdir()) == names
    assert sorted(p.name for p in (out / "truth" / "shadow").iterdir()) == [
        n.replace(".jpg", ".png") for n in names]
    for f in ("truth.json", "normals.png", "normals.npy", "albedo.npy", "albedo.png",
              "depth.npy", "materials.png", "lightfield.npz"):
        assert (out / "truth" / f).is_file(), f
    assert not [p for p in tmp_path.iterdir() if p.name != "sim"]  # no temporary left
    for key in ("format_version", "seed", "size_px", "mm_per_px", "camera", "lights", "spheres",
                "white", "materials", "drift_px", "noise", "blur_sigma_px", "vignetting"):
        assert key in doc, key
    assert doc["size_px"] == [160, 128] and len(doc["lights"]["leds"]) == 5
    assert set(doc["lights"]["leds"][0]) >= {"index", "band", "position_mm", "direction",
                                             "intensity", "rgb"}
    lp = read_lp(out / "lights.lp")
    assert lp.names == names
    np.testing.assert_allclose(lp.directions, [d["direction"] for d in doc["lights"]["leds"]],
                               atol=1e-6)
    t = read_truth(out, shadows=True)
    scene = build_scene(SceneConfig(**SMALL))
    n16 = read_image(out / "truth" / "normals.png").pixels
    assert n16.dtype == np.uint16
    np.testing.assert_allclose(n16 / 65535 * 2 - 1, t["normals"], atol=1.01 / 65535)
    np.testing.assert_allclose(np.linalg.norm(t["normals"], axis=2), 1, atol=1e-6)
    a16 = read_image(out / "truth" / "albedo.png").pixels
    np.testing.assert_allclose(a16 / 65535, t["albedo"], atol=0.51 / 65535)
    np.testing.assert_array_equal(t["material_index"], scene.material_index)
    assert t["depth_mm"].shape == (128, 160) and t["depth_mm"].dtype == np.float32
    assert t["lit"].shape == (5, 128, 160)
    for i in range(5):
        np.testing.assert_array_equal(t["lit"][i], render_frame_with_mask(scene, i)[1])
    lf = read_lightfield(out / "truth" / "lightfield.npz")
    assert lf.frames == names and lf.directions.shape == (5, 17, 17, 3)
    # white references are the patches of the layout, with their albedo in the truth
    for r in doc["white"]:
        u0, v0, w, h = r["rect_px"]
        np.testing.assert_allclose(t["albedo"][v0:v0 + h, u0:u0 + w], r["albedo"], atol=1e-6)


def test_jpeg_is_srgb_8bit_quality_95(tmp_path):
    cfg = SceneConfig(**SMALL)
    simulate(cfg, tmp_path / "s")
    scene = build_scene(cfg)
    lin = render_frame(scene, 2)
    want8 = np.rint(linear_to_srgb(np.clip(lin.astype(np.float64), 0, 1)) * 255).astype(np.uint8)
    enc = encode_frame(lin, "jpg")
    # the sRGB curve through a 16-bit table: within one code of the exact curve
    assert enc.dtype == np.uint8 and np.abs(enc.astype(int) - want8).max() <= 1
    assert np.mean(enc == want8) > 0.99
    data = (tmp_path / "s" / "frames" / "image03.jpg").read_bytes()
    ok, ref = cv2.imencode(".jpg", cv2.cvtColor(enc, cv2.COLOR_RGB2BGR),
                           [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert data == ref.tobytes()  # exactly those pixels, written at quality 95
    got = read_image(tmp_path / "s" / "frames" / "image03.jpg")
    assert got.encoding == "srgb" and got.pixels.dtype == np.uint8
    mse = np.mean((got.pixels.astype(float) - want8) ** 2)
    assert 10 * np.log10(255 ** 2 / mse) > 38


@pytest.mark.parametrize("fmt, ext", [("png16", ".png"), ("tiff16", ".tif")])
def test_16bit_linear_is_exact(tmp_path, fmt, ext):
    cfg = SceneConfig(format=fmt, **SMALL)
    simulate(cfg, tmp_path / "s")
    scene = build_scene(cfg)
    for i in (0, 4):
        want = np.rint(np.clip(render_frame(scene, i), 0, 1) * 65535.0).astype(np.uint16)
        got = read_image(tmp_path / "s" / "frames" / f"image{i + 1:02d}{ext}")
        assert got.pixels.dtype == np.uint16 and got.encoding == "linear"
        np.testing.assert_array_equal(got.pixels, want)


def test_three_digit_names_past_99(tmp_path):
    doc = simulate(SceneConfig(size_px=(48, 48), lights=101, spheres=0, noise=False),
                   tmp_path / "s")
    assert doc["frames"][0] == "image001.jpg" and doc["frames"][-1] == "image101.jpg"


def test_failure_leaves_nothing_half_written(tmp_path, monkeypatch):
    out = tmp_path / "s"
    simulate(SceneConfig(size_px=(64, 64), lights=3, spheres=0), out)
    before = sorted(p.name for p in (out / "frames").iterdir())
    import simulators.scene.writer as writer

    calls = {"n": 0}
    real = writer.render_frame_with_mask

    def boom(scene, i, **kw):
        calls["n"] += 1
        if calls["n"] == 3:
            raise RuntimeError("disk on fire")
        return real(scene, i, **kw)

    monkeypatch.setattr(writer, "render_frame_with_mask", boom)
    with pytest.raises(RuntimeError):
        simulate(SceneConfig(size_px=(64, 64), lights=6, spheres=0), out)
    assert sorted(p.name for p in (out / "frames").iterdir()) == before  # old folder intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]
    with pytest.raises(RuntimeError):
        calls["n"] = 0
        simulate(SceneConfig(size_px=(64, 64), lights=6, spheres=0), tmp_path / "new")
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]


def test_read_truth_without_truth_is_input_error(tmp_path):
    from rtiacq.core.errors import InputError
    with pytest.raises(InputError, match="truth"):
        read_truth(Path(tmp_path))
