"""Every RTI sample in the shared data is read and relit, and each looks like its object."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from rtiacq.export.deepzoom import read_dzi
from rtiacq.export.reader import read_model, relight_web

RELIGHT_TEST = ["ptm", "lptm", "hsh", "rbf27", "bilinear18", "ycc1044"]
LIGHTS = [(0.0, 0.0, 1.0), (0.7, 0.0, 0.714), (0.0, -0.6, 0.8)]


def _psnr(a, b):
    return float(10 * np.log10(1.0 / np.mean((np.asarray(a, np.float64) - b) ** 2)))


def _corr(a, b):
    return float(np.corrcoef(np.ravel(a).astype(np.float64), np.ravel(b).astype(np.float64))[0, 1])


@pytest.fixture(scope="module")
def relight_test(shared_data):
    root = shared_data / "relight-outputs" / "relight-test"
    return {n: read_model(root / n) for n in RELIGHT_TEST}


def test_relight_test_samples_read(relight_test):
    lights = relight_test["rbf27"].lights
    assert lights.shape == (116, 3)
    for name, m in relight_test.items():
        assert m.size_px == (512, 512), name
        if m.lights.size:
            np.testing.assert_allclose(m.lights, lights, atol=2e-3)
    assert relight_test["ycc1044"].params["stored_colorspace"] == "mycc"
    assert relight_test["bilinear18"].params["grid"] == 9
    # older key sets: the basis came from materials.bin (no 'basis' key in those info.json)
    assert "basis" not in relight_test["rbf27"].info["keys"]


@pytest.mark.parametrize("light", LIGHTS)
def test_encodings_of_one_object_agree(relight_test, light):
    """Six encodings of one coin from the same 116 lights, rendered at one light: each render
    is compared with the per-pixel median of the six. Measured at these lights: 20.0–39.0 dB
    (bilinear18 at the zenith is the lowest) and correlation ≥ 0.96; threshold 18 dB / 0.9.
    A mirrored render (the wrong object geometry) scores far lower, so the test can fail."""
    renders = {n: relight_web(m, np.array(light)) for n, m in relight_test.items()}
    med = np.median(np.stack(list(renders.values())), axis=0)
    for name, img in renders.items():
        assert img.shape == (512, 512, 3) and np.all(np.isfinite(img))
        assert _psnr(img, med) > 18.0, name
        assert _corr(img, med) > 0.9, name
    mirrored = renders["hsh"][:, ::-1]
    assert _psnr(mirrored, med) < 16.0 and _corr(mirrored, med) < 0.75


def test_openlime_ptm_flat_and_hsh_deepzoom(shared_data):
    """OpenLIME's ptm (flat planes) and hsh (deep zoom) samples are one object: their renders
    correlate (measured 0.93–0.95), more than renders at opposite lights do."""
    ptm = read_model(shared_data / "openlime" / "rti" / "ptm")
    hsh = read_model(shared_data / "openlime" / "rti" / "hsh")
    assert ptm.model == "ptm" and hsh.model == "hsh" and hsh.size_px == (1024, 1024)
    for light in LIGHTS:
        a = relight_web(ptm, np.array(light))[::4, ::4]
        b = relight_web(hsh, np.array(light))[::4, ::4]
        assert _corr(a, b) > 0.9
    a = relight_web(ptm, np.array([0.7, 0.0, 0.714]))[::4, ::4]
    b = relight_web(hsh, np.array([-0.7, 0.0, 0.714]))[::4, ::4]
    assert _corr(a, b) < 0.9


@pytest.mark.parametrize("item,pattern,n", [("coin_two_spheres", "010_{:02d}_rti.jpg", 41),
                                            ("marble_one_sphere", "006_{:02d}_capt0000.jpg", 40)])
def test_simplertidome_outputs_match_their_photographs(shared_data, item, pattern, n):
    """Relit at a photograph's own light, the Relight output (a crop of the photo) is found in
    that photograph: normalised correlation measured 0.74–0.96; at the opposite light ≤ 0.32."""
    root = shared_data / "simplertidome" / item
    m = read_model(root / "output")
    assert m.model == "lptm" and len(m.lights) == n
    f = 4
    for i in (0, n // 2):
        photo = cv2.imread(str(root / pattern.format(i)), cv2.IMREAD_GRAYSCALE)
        photo = cv2.resize(photo, (photo.shape[1] // f, photo.shape[0] // f),
                           interpolation=cv2.INTER_AREA)

        def small(light):
            g = cv2.cvtColor(np.rint(relight_web(m, light) * 255).astype(np.uint8),
                             cv2.COLOR_RGB2GRAY)
            return cv2.resize(g, (g.shape[1] // f, g.shape[0] // f), interpolation=cv2.INTER_AREA)

        right = small(m.lights[i])
        res = cv2.matchTemplate(photo, right, cv2.TM_CCOEFF_NORMED)
        _, best, _, (x, y) = cv2.minMaxLoc(res)
        crop = photo[y:y + right.shape[0], x:x + right.shape[1]]
        wrong = small(m.lights[i] * np.array([-1.0, -1.0, 1.0]))
        assert best > 0.7
        assert _corr(crop, wrong) < best - 0.3


def test_simplertidome_deepzoom_planes_equal_flat(shared_data):
    """The coin's tiled planes reassemble to its flat planes (measured 61.0–61.7 dB)."""
    out = shared_data / "simplertidome" / "coin_two_spheres" / "output"
    for j in range(3):
        tiled = read_dzi(out / f"plane_{j}.dzi")
        flat = cv2.cvtColor(cv2.imread(str(out / f"plane_{j}.jpg")), cv2.COLOR_BGR2RGB)
        assert _psnr(tiled / 255.0, flat / 255.0) > 58.0


def test_ptm_and_rti_samples_relight(shared_data):
    """The HP tablet (JPEG-LRGB) and relight-cli's .rti relight to plausible images."""
    for path in (shared_data / "ptm" / "tablet1.ptm", shared_data / "rti" / "relight-test-hsh.rti"):
        m = read_model(path)
        for light in LIGHTS:
            img = relight_web(m, np.array(light))
            assert img.shape == (512, 512, 3) and 0.1 < img.mean() < 0.9
        # the light moves the shading: renders at opposite lights differ clearly
        a = relight_web(m, np.array([0.7, 0.0, 0.714]))
        b = relight_web(m, np.array([-0.7, 0.0, 0.714]))
        assert _psnr(a, b) < 25.0
