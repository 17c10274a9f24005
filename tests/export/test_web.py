"""Web (OpenLIME/Relight) writer ↔ reader: keys per type, quantisation, JPEG settings, RBF."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _export_models import make
from PIL import Image

from rtiacq.core.errors import ExportError, FormatError
from rtiacq.export.web import MATERIAL_KEYS, RELIGHT_KEYS, read_web, write_web
from rtiacq.fit.basis import rbf_weights_fixed
from rtiacq.fit.render import render

KINDS = ["ptm", "lptm", "hsh", "rbf", "bilinear"]
WEB_TYPE = {"ptm": "ptm", "lptm": "ptm", "hsh": "hsh", "rbf": "rbf", "bilinear": "bilinear"}


def _psnr(a, b):
    return float(10 * np.log10(1.0 / np.mean((np.asarray(a, float) - b) ** 2)))


def _planes(model):
    """The model's float planes in web order (H, W, P)."""
    H, W = model.coeffs.shape[:2]
    if model.model == "lptm":
        return np.concatenate([model.chroma, model.coeffs[..., 0]], axis=-1)
    if model.model in ("rbf", "bilinear"):
        return model.coeffs[..., 0]
    return model.coeffs.reshape(H, W, -1)


@pytest.mark.parametrize("kind", KINDS)
def test_lossless_round_trip_within_half_step(tmp_path, kind):
    m = make(kind)
    info = write_web(tmp_path / "w", m, plane_format="png", range_quantile=1.0)
    doc = json.loads(info.read_text())
    back = read_web(info)
    assert back.model == m.model and back.size_px == m.size_px
    scale = np.asarray(doc["materials"][0]["scale"])
    P = _planes(m).shape[-1]
    got = _planes(back).astype(np.float64)
    err = np.abs(got[..., :P] - _planes(m))
    assert np.all(np.abs(got[..., P:]) < 1e-5)  # rbf/bilinear padding planes decode to 0
    half = scale[:P] / 255.0 / 2.0
    assert np.all(err <= half * (1 + 1e-4) + 1e-7)
    if kind in ("rbf", "bilinear"):
        rng = np.asarray(doc["materials"][0]["range"])
        M = m.basis.shape[0]
        assert np.all(np.abs(back.basis[:M] - m.basis) <= 0.5 / rng[:M, None, None] + 1e-6)
        assert np.all(np.abs(back.mean - m.mean) <= 0.5 / 255 + 1e-6)
        np.testing.assert_allclose(back.lights, m.lights, atol=1e-6)


@pytest.mark.parametrize("kind", ["hsh", "rbf"])
def test_default_range_clips_at_most_half_a_percent(tmp_path, kind):
    m = make(kind)
    info = write_web(tmp_path / "w", m, plane_format="png")  # Relight's 0.995 quantile range
    doc = json.loads(info.read_text())
    mat = doc["materials"][0]
    scale, bias = np.asarray(mat["scale"]), np.asarray(mat["bias"])
    lo, hi = -bias * scale, -bias * scale + scale
    v = _planes(m).astype(np.float64)
    P = v.shape[-1]
    inside = (v >= lo[:P]) & (v <= hi[:P])
    assert inside.mean() >= 0.995 - 1e-3
    err = np.abs(_planes(read_web(info))[..., :P] - v)
    assert np.all(err[inside] <= (scale[:P] / 510.0 * np.ones_like(v))[inside] * (1 + 1e-4) + 1e-7)


@pytest.mark.parametrize("kind", KINDS)
def test_keys_are_the_current_relight_writers(tmp_path, kind):
    doc = json.loads(write_web(tmp_path / "w", make(kind)).read_text())
    assert list(doc) == RELIGHT_KEYS[WEB_TYPE[kind]]
    assert list(doc["materials"][0]) == MATERIAL_KEYS[doc["colorspace"]]
    assert doc["type"] == WEB_TYPE[kind] and doc["format"] == "jpg" and doc["quality"] == 95
    assert len(doc["lights"]) == 3 * len(make(kind).lights)
    assert doc["nplanes"] == len(doc["materials"][0]["scale"]) and doc["nplanes"] % 3 == 0
    if kind in ("rbf", "bilinear"):
        assert len(doc["basis"]) == (doc["nplanes"] + 1) * (
            len(doc["lights"]) // 3 if kind == "rbf" else doc["resolution"] ** 2) * 3
    if kind == "lptm":
        assert doc["materials"][0]["scale"][:3] == [1.0, 1.0, 1.0]
        assert doc["materials"][0]["bias"][:3] == [0.0, 0.0, 0.0]


#: keys of the Relight/OpenLIME samples that differ from the current writer, by folder
KNOWN_DIFFERENCES = {
    "relight-outputs/relight-test/ptm": ({"sigma"}, {"quality"}),       # 2021 writer
    "relight-outputs/relight-test/lptm": ({"sigma"}, {"quality"}),
    "relight-outputs/relight-test/hsh": ({"sigma"}, {"quality"}),
    "relight-outputs/relight-test/rbf27": (set(), {"quality", "basis"}),  # basis in materials.bin
    "relight-outputs/relight-test/bilinear18": ({"sigma"}, {"quality", "basis"}),
    "relight-outputs/relight-test/ycc1044": ({"yccplanes"}, {"quality", "basis", "nplanes"}),
    "openlime/rti/ptm": ({"pixelSizeInMM"}, set()),
    "openlime/rti/hsh": ({"pixelSizeInMM"}, set()),
    "simplertidome/coin_two_spheres/output": (set(), set()),
    "simplertidome/marble_one_sphere/output": (set(), set()),
}


@pytest.mark.parametrize("folder", sorted(KNOWN_DIFFERENCES))
def test_sample_keys_against_ours(shared_data, folder, tmp_path):
    """Our key set for a type equals the sample's, up to the listed known differences, and
    each shared key has the same meaning (our export of the sample reads back the same)."""
    doc = json.loads((shared_data / folder / "info.json").read_text())
    ours = set(RELIGHT_KEYS["bilinear" if doc["type"] == "bln" else doc["type"]])
    extra, missing = KNOWN_DIFFERENCES[folder]
    assert set(doc) - ours == extra
    assert ours - set(doc) == missing
    if not folder.startswith("relight-outputs") or folder.endswith("ycc1044"):
        return  # meaning of the larger samples' keys: test_reexport_large_samples (slow);
        # ycc1044 is written back as mrgb, its meaning is checked by its render (test_samples)
    _check_reexport(shared_data / folder, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("folder", ["openlime/rti/ptm", "openlime/rti/hsh",
                                    "simplertidome/coin_two_spheres/output"])
def test_reexport_large_samples(shared_data, folder, tmp_path):
    _check_reexport(shared_data / folder, tmp_path)


def _check_reexport(folder, tmp_path):
    sample = read_web(folder)
    again = read_web(write_web(tmp_path / "re", sample, range_quantile=1.0, quality=100))
    light = np.array([0.3, -0.2, 0.93])
    assert _psnr(np.clip(render(again, light), 0, 1), np.clip(render(sample, light), 0, 1)) > 38.0


def test_jpeg_colour_transform_and_subsampling(tmp_path):
    from PIL import JpegImagePlugin
    for kind, ycbcr in (("hsh", True), ("lptm", False), ("rbf", False)):
        out = tmp_path / kind
        write_web(out, make(kind))
        with Image.open(out / "plane_0.jpg") as im:
            assert JpegImagePlugin.get_sampling(im) == 0  # 4:4:4
            adobe = im.info.get("adobe_transform")
            if ycbcr:
                assert adobe in (None, 1)
            else:
                assert adobe == 0  # RGB JPEG, no YCbCr transform


def test_jpeg_round_trip_close(tmp_path):
    m = make("hsh", size=(64, 48), noise=0.01)
    back = read_web(write_web(tmp_path / "w", m, quality=95))
    light = np.array([0.5, 0.1, 0.86])
    # measured 38.9 dB (q95; YCbCr planes of uncorrelated synthetic R, G, B fields)
    assert _psnr(render(back, light), render(m, light)) > 36.0


def test_rbf_sigma_and_adaptive_relight(tmp_path):
    m = make("rbf")
    info = write_web(tmp_path / "w", m, plane_format="png", range_quantile=1.0)
    doc = json.loads(info.read_text())
    assert doc["sigma"] == pytest.approx(m.params["sigma"], rel=1e-6)  # for older viewers
    back = read_web(info)
    assert back.params["interpolation"] == "adaptive"
    light = np.array([0.21, -0.33, 0.92])
    light /= np.linalg.norm(light)
    # OpenLIME (since ec4972f): eps = 8/m, m = Σ d e^{-2d} / Σ e^{-2d}, a = exp(-eps d²) normalised
    d = np.linalg.norm(back.lights - light, axis=1)
    eps = 8.0 / (np.sum(d * np.exp(-2 * d)) / np.sum(np.exp(-2 * d)))
    a = np.exp(-eps * d * d)
    a /= a.sum()
    expect = back.coeffs[..., 0] @ np.tensordot(back.basis, a, axes=([1], [0])) + a @ back.mean
    got = render(back, light)
    np.testing.assert_allclose(got, expect, atol=2e-5)
    fixed = render(back, light, rbf="fixed")
    assert np.max(np.abs(fixed - got)) > 1e-3  # the two rules do differ here
    w = rbf_weights_fixed(light, back.lights, doc["sigma"])
    np.testing.assert_allclose(fixed, back.coeffs[..., 0] @ np.tensordot(back.basis, w, ([1], [0]))
                               + w @ back.mean, atol=2e-5)


def test_refusals_write_nothing(tmp_path):
    with pytest.raises(ExportError, match="at most 9 terms"):
        write_web(tmp_path / "a", make("hsh", terms=16))
    with pytest.raises(ExportError, match="refit with --fit-space srgb"):
        write_web(tmp_path / "b", make("rbf", fit_space="linear"))
    assert not list(tmp_path.iterdir())


def test_bad_input(tmp_path):
    def fresh(name):
        return write_web(tmp_path / name, make("rbf"), plane_format="png").parent

    f = fresh("noplane")
    (f / "plane_1.png").unlink()
    with pytest.raises(FormatError, match="plane 1 is missing"):
        read_web(f)
    f = fresh("badjson")
    (f / "info.json").write_text("{ not json")
    with pytest.raises(FormatError, match="not valid JSON"):
        read_web(f)
    f = fresh("nobasis")
    doc = json.loads((f / "info.json").read_text())
    del doc["basis"]
    (f / "info.json").write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="materials.bin"):
        read_web(f)
    f = fresh("shortbasis")
    doc["basis"] = [127] * 10
    (f / "info.json").write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="basis has 10 values"):
        read_web(f)
    for key, value in (("nplanes", "nine"), ("lights", [0.1, 0.2]), ("width", None)):
        f = fresh(f"bad_{key}")
        d = json.loads((f / "info.json").read_text())
        d[key] = value
        (f / "info.json").write_text(json.dumps(d))
        with pytest.raises(FormatError, match="malformed"):
            read_web(f)
    f = fresh("trunc")
    data = (f / "plane_0.png").read_bytes()
    (f / "plane_0.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(FormatError) as ei:
        read_web(f)
    assert "plane_0.png" in str(ei.value) and "\n" not in str(ei.value)


def test_tiled_equals_flat(tmp_path):
    m = make("ptm", size=(300, 270))
    flat = read_web(write_web(tmp_path / "flat", m, plane_format="png"))
    tiled_info = write_web(tmp_path / "tiled", m, plane_format="png", tiled=True)
    assert (tiled_info.parent / "plane_0.dzi").is_file()
    assert not (tiled_info.parent / "plane_0.png").exists()
    tiled = read_web(tiled_info)
    np.testing.assert_array_equal(tiled.coeffs, flat.coeffs)


def test_failed_write_leaves_old_folder_untouched(tmp_path, monkeypatch):
    import rtiacq.export.web as web

    target = tmp_path / "w"
    write_web(target, make("hsh"), plane_format="png")
    before = sorted(p.name for p in target.iterdir())
    calls = {"n": 0}
    real = web.write_plane

    def failing(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full")
        return real(*a, **k)

    monkeypatch.setattr(web, "write_plane", failing)
    with pytest.raises(OSError):
        write_web(target, make("ptm"), plane_format="png")
    assert sorted(p.name for p in target.iterdir()) == before
    assert json.loads((target / "info.json").read_text())["type"] == "hsh"
    assert [p.name for p in tmp_path.iterdir()] == ["w"]  # no temporary sibling left


def test_relight_ycc_colorspace(tmp_path):
    """Relight's ``ycc`` (yhsh): Y per term in plane 3j, Cb/Cr in planes 1, 2 (FORMATS §4.4)."""
    from rtiacq.export._planes import write_plane
    from rtiacq.fit.basis import hsh_basis

    rng = np.random.default_rng(5)
    H, W, T = 6, 8, 9
    b = rng.integers(0, 256, (H, W, 3 * T)).astype(np.uint8)
    b[..., 4::3] = 0
    b[..., 5::3] = 0
    for j in range(T):
        write_plane(tmp_path / f"plane_{j}.png", b[..., 3 * j:3 * j + 3], "png")
    doc = {"width": W, "height": H, "format": "png", "type": "hsh", "colorspace": "ycc",
           "nplanes": 3 * T, "materials": [{"scale": [1.0] * 27, "bias": [0.0] * 27}]}
    (tmp_path / "info.json").write_text(json.dumps(doc))
    m = read_web(tmp_path)
    light = np.array([0.3, -0.4, 0.866])
    w = hsh_basis(light, 9, theta_clamp_rad=0.15)
    v = b / 255.0
    Y = v[..., 0::3] @ w
    cb, cr = v[..., 1] - 0.5, v[..., 2] - 0.5
    expect = np.stack([Y + 1.402 * cr, Y - 0.344136 * cb - 0.714136 * cr, Y + 1.772 * cb], -1)
    np.testing.assert_allclose(render(m, light), expect, atol=3e-4)  # float32 renders


def test_never_replaces_a_folder_that_is_not_a_web_export(tmp_path):
    keep = tmp_path / "photos"
    keep.mkdir()
    (keep / "img.jpg").write_bytes(b"precious")
    with pytest.raises(ExportError, match="not a web RTI folder"):
        write_web(keep, make("ptm"))
    assert (keep / "img.jpg").read_bytes() == b"precious"
    write_web(tmp_path / "w", make("ptm"))
    write_web(tmp_path / "w", make("hsh"))  # an earlier export is replaced
    assert json.loads((tmp_path / "w" / "info.json").read_text())["type"] == "hsh"
