"""PSNR and SSIM (INTERFACES.md §5) and leave-one-out."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.core.dome import synthrti_ring_directions
from rtiacq.core.mlic import MLIC
from rtiacq.evaluate import compare, evaluate_model, psnr_db, ssim, ssim_map
from rtiacq.fit.basis import hsh_basis
from rtiacq.fit.fitting import fit_model
from rtiacq.fit.lights import FitLights
from rtiacq.leave_one_out import leave_one_out, spread_indices


@pytest.fixture(scope="module")
def dome49() -> np.ndarray:
    return np.asarray(synthrti_ring_directions(), dtype=np.float64)


def test_psnr_known_value() -> None:
    a = np.zeros((4, 4, 3))
    b = np.full((4, 4, 3), 0.1)
    assert psnr_db(a, b) == pytest.approx(20.0)
    mask = np.zeros((4, 4), bool)
    mask[0, 0] = True
    b[1:] = 0.5
    assert psnr_db(a, b, mask=mask) == pytest.approx(20.0)
    assert psnr_db(a, a) == float("inf")


def test_ssim_matches_a_direct_window_computation() -> None:
    rng = np.random.default_rng(0)
    a = rng.random((24, 24))
    b = np.clip(a + rng.normal(0, 0.1, a.shape), 0, 1)
    m = ssim_map(a, b)
    t = np.arange(-5, 6)
    k = np.exp(-t * t / (2 * 1.5 ** 2))
    K = np.outer(k, k) / np.outer(k, k).sum()
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    for i, j in ((0, 0), (7, 4), (13, 13)):
        wa, wb = a[i:i + 11, j:j + 11], b[i:i + 11, j:j + 11]
        mx, my = (K * wa).sum(), (K * wb).sum()
        sx, sy = (K * (wa - mx) ** 2).sum(), (K * (wb - my) ** 2).sum()
        sxy = (K * (wa - mx) * (wb - my)).sum()
        want = (2 * mx * my + c1) * (2 * sxy + c2) / ((mx * mx + my * my + c1) * (sx + sy + c2))
        assert m[i, j] == pytest.approx(want, abs=1e-10)
    img = np.stack([a, a, a], -1)
    assert ssim(img, img) == pytest.approx(1.0)
    assert ssim(img, np.stack([b, b, b], -1)) < 0.97


def test_compare_quantises_to_8_bits() -> None:
    photo = np.full((16, 16, 3), 100 / 255)
    render = photo + 0.4 / 255        # rounds to the same byte
    p, s = compare(render, photo)
    assert p == float("inf") and s == pytest.approx(1.0)
    p_lin, _ = compare(photo + 3 / 255, photo, space="linear")
    assert np.isfinite(p_lin)


def _hsh_stack(dome49, h=12, w=12):
    rng = np.random.default_rng(2)
    c = rng.uniform(-0.05, 0.05, size=(h, w, 9, 3))
    c[..., 0, :] = 1.0
    X = np.einsum("nk,hwkc->nhwc", hsh_basis(dome49, 9), c)
    return MLIC.from_arrays(np.round(X * 255).astype(np.uint8), dome49, encoding="srgb"), X


def test_evaluate_json_schema(dome49) -> None:
    st, X = _hsh_stack(dome49)
    m = fit_model(st, FitLights(dome49), "hsh3")
    ev = evaluate_model(m, [X[i] for i in (3, 30)], dome49[[3, 30]], ["a", "b"])
    doc = ev.to_json()
    assert set(doc) == {"space", "mask", "images", "mean_psnr_db", "mean_ssim"}
    assert set(doc["images"][0]) == {"name", "psnr_db", "ssim"}
    assert doc["space"] == "srgb" and doc["mask"] is None
    assert doc["mean_psnr_db"] > 40


def test_leave_one_out_hsh_on_an_exact_model(dome49) -> None:
    """Samples of an HSH 9 model: leaving a frame out still predicts it to 8-bit precision."""
    st, _ = _hsh_stack(dome49)
    ev = leave_one_out(st, FitLights(dome49), "hsh3", frames=5)
    assert len(ev.images) == 5
    assert ev.mean_psnr_db > 45
    assert spread_indices(49, 5) == [0, 12, 24, 36, 48]
