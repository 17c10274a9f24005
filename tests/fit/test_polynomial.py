"""PTM, LRGB PTM and HSH: samples rendered from known coefficients fit back to them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rtiacq.core.lightfield import LightField
from rtiacq.core.mlic import MLIC
from rtiacq.fit.basis import hsh_basis, ptm_basis
from rtiacq.fit.hsh import fit_hsh
from rtiacq.fit.lights import FitLights
from rtiacq.fit.ptm import fit_ptm
from rtiacq.fit.render import render


def _stack(pixels: np.ndarray) -> MLIC:
    return MLIC.from_arrays(pixels.astype(np.float32), None, encoding="srgb")


def _samples(basis: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """basis (N, K), coeffs (H, W, K, 3) → samples (N, H, W, 3)."""
    return np.einsum("nk,hwkc->nhwc", basis, coeffs)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), terms=st.sampled_from([4, 9, 16]),
       space=st.sampled_from(["srgb", "linear"]))
def test_hsh_fits_back(dome49, seed: int, terms: int, space: str) -> None:
    rng = np.random.default_rng(seed)
    B = hsh_basis(dome49, terms)
    coeffs = rng.uniform(-0.05, 0.05, size=(6, 5, terms, 3))
    coeffs[..., 0, :] = rng.uniform(0.6, 1.2, size=(6, 5, 3))  # keep samples in [0, 1]
    X = _samples(B, coeffs)
    assert X.min() >= 0 and X.max() <= 1
    st_ = MLIC.from_arrays(X.astype(np.float32), None, encoding=space)
    m = fit_hsh(st_, FitLights(dome49), terms=terms, fit_space=space)
    np.testing.assert_allclose(m.coeffs, coeffs, atol=2e-5)
    assert m.residual_rms < 1e-6
    assert m.coeffs.shape == (6, 5, terms, 3) and m.coeffs.dtype == np.float32


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_ptm_fits_back_and_renders(dome49, seed: int) -> None:
    rng = np.random.default_rng(seed)
    coeffs = rng.uniform(-0.1, 0.1, size=(4, 7, 6, 3))
    coeffs[..., 0, :] = rng.uniform(0.5, 0.8, size=(4, 7, 3))
    X = _samples(ptm_basis(dome49), coeffs)
    m = fit_ptm(_stack(X), FitLights(dome49))
    np.testing.assert_allclose(m.coeffs, coeffs, atol=2e-5)
    q = np.array([0.3, -0.2, np.sqrt(1 - 0.13)])
    want = np.einsum("k,hwkc->hwc", ptm_basis(q), coeffs)
    np.testing.assert_allclose(render(m, q), want, atol=2e-5)


def test_lrgb_ptm_recovers_colour_times_luminance(dome49) -> None:
    rng = np.random.default_rng(3)
    lum = rng.uniform(-0.2, 0.2, size=(5, 6, 6))
    lum[..., 0] = 1.0
    chroma = rng.uniform(0.1, 0.5, size=(5, 6, 3))
    Y = np.einsum("nk,hwk->nhw", ptm_basis(dome49), lum)
    X = Y[..., None] * chroma[None]
    m = fit_ptm(_stack(X), FitLights(dome49), lrgb=True)
    assert m.model == "lptm" and m.coeffs.shape == (5, 6, 6, 1)
    for q in dome49[::7]:
        np.testing.assert_allclose(render(m, q), np.einsum("k,hwk->hw", ptm_basis(q), lum)[
            ..., None] * chroma, atol=1e-5)
    assert m.residual_rms < 1e-5


def test_per_pixel_lights_recover_coefficients_at_nodes(dome49, tilted_lights) -> None:
    """A light field whose directions vary over the image: pixels at grid nodes fit exactly."""
    H = W = 9
    # per-pixel directions, interpolated as the fitter does
    lf, pd = tilted_lights(np.array([0.0, 4.0, 8.0]), 0.08, H, W)
    rng = np.random.default_rng(0)
    coeffs = rng.uniform(-0.05, 0.05, size=(H, W, 9, 3))
    coeffs[..., 0, :] = 0.9
    X = np.einsum("nhwk,hwkc->nhwc", hsh_basis(pd, 9), coeffs)
    fl = FitLights(dome49, lf)
    assert fl.per_pixel
    m = fit_hsh(_stack(X), fl, terms=9)
    assert m.per_pixel_lights
    for v in (0, 4, 8):
        for u in (0, 4, 8):
            np.testing.assert_allclose(m.coeffs[v, u], coeffs[v, u], atol=1e-4)
    # between nodes the blend of node operators stays close
    np.testing.assert_allclose(m.coeffs, coeffs, atol=5e-3)
    # ignoring the light field is measurably worse
    m0 = fit_hsh(_stack(X), FitLights(dome49), terms=9)
    assert np.abs(m0.coeffs - coeffs).max() > 5 * np.abs(m.coeffs - coeffs).max()


def test_intensity_factors_are_divided_out(dome49) -> None:
    H = W = 4
    lf = LightField.constant([f"f{i}" for i in range(49)], dome49, (W, H), grid=2)
    k = np.linspace(0.7, 1.3, 49)[:, None, None] * np.ones((49, 2, 2))
    lf = type(lf)(frames=lf.frames, grid_u=lf.grid_u, grid_v=lf.grid_v,
                  directions=lf.directions, intensity=k.astype(np.float32))
    coeffs = np.zeros((H, W, 6, 3))
    coeffs[..., 0, :] = 0.5
    coeffs[..., 1, :] = 0.1
    lin = _samples(ptm_basis(dome49), coeffs) * k[:, :1, :1, None]
    st_ = MLIC.from_arrays(lin.astype(np.float32), None, encoding="linear")
    m = fit_ptm(st_, FitLights(dome49, lf), fit_space="linear")
    np.testing.assert_allclose(m.coeffs, coeffs, atol=1e-5)


@pytest.mark.parametrize("terms", [pytest.param(4, marks=pytest.mark.slow), 9,
                                   pytest.param(16, marks=pytest.mark.slow)])
def test_synthrti_hsh_matches_documented_psnr(terms, shared_data) -> None:
    """CALIBRATION.md §6.3: plain sRGB LS fit on Single/Object1/material1 gives HSH 4/9/16
    38.0 / 46.4 / 50.9 dB on the Test lights."""
    from rtiacq.evaluate import evaluate_model
    from rtiacq.pipeline import open_stack

    item = shared_data / "synthrti" / "Single" / "Object1" / "material1"
    dome, dl = open_stack(item / "Dome")
    test, tl = open_stack(item / "Test")
    with dome, test:
        m = fit_hsh(dome, dl, terms=terms)
        ev = evaluate_model(m, [test.frame(i, space="srgb") for i in range(test.n_frames)],
                            tl.directions, test.names)
    assert ev.mean_psnr_db == pytest.approx({4: 38.0, 9: 46.4, 16: 50.9}[terms], abs=0.15)


def test_closed_form_leave_one_out_rms(dome49) -> None:
    """model.info's closed-form LOO RMS equals refitting without each light (row 0 sampled)."""
    rng = np.random.default_rng(5)
    X = rng.uniform(0.2, 0.8, size=(49, 3, 4, 3))
    m = fit_ptm(_stack(X), FitLights(dome49))
    A = ptm_basis(dome49)
    errs = []
    for i in range(49):
        keep = np.arange(49) != i
        c = np.linalg.lstsq(A[keep], X[keep, 0].reshape(48, -1), rcond=None)[0]
        errs.append(X[i, 0].reshape(-1) - A[i] @ c)
    explicit = float(np.sqrt(np.mean(np.square(errs))))
    assert m.info["loo_rms_closed_form"] == pytest.approx(explicit, rel=1e-4)
    assert len(m.info["lights"]["light_set_sha1"]) == 16
