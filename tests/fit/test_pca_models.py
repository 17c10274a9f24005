"""RBF and bilinear: PCA compression, kernel width from density, render between lights."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.core.mlic import MLIC
from rtiacq.fit.basis import bilinear_weights, octahedral_node_directions
from rtiacq.fit.bilinear import fit_bilinear, resampling_operator
from rtiacq.fit.lights import FitLights
from rtiacq.fit.rbf import fit_rbf
from rtiacq.fit.render import render


def _low_rank_stack(lights: np.ndarray, rank: int, seed: int = 0) -> np.ndarray:
    """Samples (N, H, W, 3) = mean + Σ_r q_r·component_r (exactly rank ``rank``)."""
    rng = np.random.default_rng(seed)
    n = len(lights)
    mean = 0.4 + 0.2 * lights[:, 2:3] * np.ones((n, 3))
    comps = rng.normal(size=(rank, n, 3)) * 0.05
    q = rng.normal(size=(10, 12, rank))
    return mean[:, None, None, :] + np.einsum("hwr,rnc->nhwc", q, comps)


def test_rbf_pca_reproduces_a_low_rank_stack(dome49) -> None:
    X = _low_rank_stack(dome49, 4)
    st = MLIC.from_arrays(X.astype(np.float32), None, encoding="srgb")
    m = fit_rbf(st, FitLights(dome49), planes=4)
    assert m.coeffs.shape == (10, 12, 4, 1) and m.basis.shape == (4, 49, 3)
    assert m.residual_rms < 1e-5
    # each basis sample is reproduced at its own light with a narrow fixed kernel
    narrow = type(m)(**{**m.__dict__, "params": {**m.params, "sigma": 0.02}})
    for i in (0, 20, 48):
        np.testing.assert_allclose(render(narrow, dome49[i]), X[i], atol=1e-4)


def test_rbf_sigma_from_light_density(dome49) -> None:
    X = _low_rank_stack(dome49, 2)
    m49 = fit_rbf(MLIC.from_arrays(X.astype(np.float32), None, encoding="srgb"),
                  FitLights(dome49), planes=2)
    m25 = fit_rbf(MLIC.from_arrays(X[::2].astype(np.float32), None, encoding="srgb"),
                  FitLights(dome49[::2]), planes=2)
    assert m25.params["sigma"] > 1.15 * m49.params["sigma"]
    assert m49.params["sigma"] != pytest.approx(0.125)


def test_rbf_adaptive_and_fixed_interpolate_between_lights(dome49) -> None:
    """A smooth function of the light is rendered between the sampled lights by both rules."""
    f = 0.3 + 0.5 * np.clip(dome49 @ np.array([0.3, 0.2, 0.93]), 0, None)
    X = np.broadcast_to(f[:, None, None, None], (49, 4, 4, 3)).astype(np.float32)
    m = fit_rbf(MLIC.from_arrays(X.copy(), None, encoding="srgb"), FitLights(dome49), planes=3)
    q = np.array([0.15, 0.35, 0.92])
    q /= np.linalg.norm(q)
    truth = 0.3 + 0.5 * max(0.0, q @ np.array([0.3, 0.2, 0.93]))
    for mode in ("fixed", "adaptive"):
        assert render(m, q, rbf=mode)[0, 0, 0] == pytest.approx(truth, abs=0.03)


def test_bilinear_resampling_reproduces_grid_values(dome49) -> None:
    T = resampling_operator(dome49, 8, sigma=0.34)
    assert T.shape == (64, 49)
    # a smooth function sampled at the lights is carried to the nodes near the lights
    def fn(d):
        return 0.5 + 0.3 * d[..., 0] - 0.2 * d[..., 1] + 0.1 * d[..., 2]
    x = T @ fn(dome49)
    back = bilinear_weights(dome49, 8) @ x
    assert np.max(np.abs(back - fn(dome49))) < 0.03
    nodes = octahedral_node_directions(8)
    near = np.min(np.linalg.norm(nodes[:, None] - dome49[None], axis=-1), axis=1) < 0.2
    assert np.max(np.abs(x[near] - fn(nodes[near]))) < 0.05


def test_bilinear_fit_relights_a_smooth_stack(dome49) -> None:
    f = 0.3 + 0.5 * np.clip(dome49 @ np.array([-0.2, 0.3, 0.93]), 0, None)
    X = np.broadcast_to(f[:, None, None, None], (49, 4, 5, 3)).astype(np.float32)
    m = fit_bilinear(MLIC.from_arrays(X.copy(), None, encoding="srgb"), FitLights(dome49),
                     planes=2)
    assert m.basis.shape == (2, 64, 3) and m.params["grid"] == 8
    q = np.array([-0.1, 0.2, 0.97])
    q /= np.linalg.norm(q)
    truth = 0.3 + 0.5 * max(0.0, q @ np.array([-0.2, 0.3, 0.93]))
    assert render(m, q)[1, 1, 1] == pytest.approx(truth, abs=0.03)


def test_rbf_with_per_pixel_lights(dome49, tilted_lights) -> None:
    """Near lights: each pixel sees its own directions; the fit interpolates them back to the
    frames' lights, so a smooth function of the light is reproduced at every node."""
    from rtiacq.fit.rbf import interpolation_operator

    np.testing.assert_allclose(interpolation_operator(dome49, dome49, sigma=0.34),
                               np.eye(49), atol=1e-4)
    H = W = 9
    lf, pd = tilted_lights(np.array([0.0, 4.0, 8.0]), 0.06, H, W)
    a = np.array([0.3, 0.2, 0.93])
    X = np.repeat((0.3 + 0.4 * np.clip(pd @ a, 0, None))[..., None], 3, axis=-1)
    m = fit_rbf(MLIC.from_arrays(X.astype(np.float32), None, encoding="srgb"),
                FitLights(dome49, lf), planes=3)
    assert m.per_pixel_lights
    q = dome49[20]
    want = 0.3 + 0.4 * max(0.0, q @ a)          # the value at the frame's own light
    narrow = type(m)(**{**m.__dict__, "params": {**m.params, "sigma": 0.02}})
    got = render(narrow, q)
    assert np.abs(got[0, 0, 0] - want) < 0.02 and np.abs(got[8, 8, 0] - want) < 0.02


@pytest.mark.parametrize("fewer", ["frames", "lights"])
def test_rbf_refuses_a_stack_and_lights_of_different_counts(dome49, fewer) -> None:
    """The integer fast path checks the frame count as the float path does."""
    from rtiacq.core.errors import InputError

    px = np.random.default_rng(0).integers(0, 256, (49, 8, 8, 3)).astype(np.uint8)
    st = MLIC.from_arrays(px[:48] if fewer == "frames" else px, None, encoding="srgb")
    lights = dome49[:48] if fewer == "lights" else dome49
    with pytest.raises(InputError, match="frames but"):
        fit_rbf(st, FitLights(lights), planes=3)
