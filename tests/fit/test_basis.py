"""Light bases and weights against the values FORMATS.md §3.3/§4.6 state."""

from __future__ import annotations

import numpy as np
import pytest

from rtiacq.fit.basis import (
    PTM_TO_RELIGHT_INDEX,
    RELIGHT_TO_PTM_INDEX,
    bilinear_weights,
    hsh_basis,
    octahedral_coords,
    octahedral_node_directions,
    ptm_basis,
    ptm_file_basis,
    rbf_sigma_from_density,
    rbf_weights_adaptive,
    rbf_weights_fixed,
)


def test_hsh_test_vectors() -> None:
    d = np.array([[0, 0, 1.0], [0.5, 0.5, 0.707107]])
    want = np.array([[0.398942, 0, 0.690988, 0, 0, 0, 0.892062, 0, 0],
                     [0.398942, 0.444716, 0.286217, 0.444716, 0, 0.411901, -0.216450,
                      0.411901, -0.640000]])
    np.testing.assert_allclose(hsh_basis(d, 9), want, atol=2e-6)


def test_hsh_16_extends_9_and_clamp() -> None:
    rng = np.random.default_rng(1)
    d = rng.normal(size=(20, 3))
    d[:, 2] = np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(hsh_basis(d, 16)[:, :9], hsh_basis(d, 9), atol=1e-12)
    grazing = np.array([1.0, 0.0, 0.0])
    theta = np.pi / 2 - 0.15
    clamped = np.array([np.sin(theta), 0, np.cos(theta)])
    np.testing.assert_allclose(hsh_basis(grazing, 9, theta_clamp_rad=0.15),
                               hsh_basis(clamped, 9, theta_clamp_rad=0.15), atol=1e-12)


def test_ptm_orders() -> None:
    d = np.array([0.3, -0.4, np.sqrt(1 - 0.25)])
    x, y = 0.3, -0.4
    np.testing.assert_allclose(ptm_basis(d), [1, x, y, x * x, x * y, y * y])
    np.testing.assert_allclose(ptm_file_basis(d), [x * x, y * y, x * y, x, y, 1])
    rel = ptm_basis(d)
    for k, f in enumerate(RELIGHT_TO_PTM_INDEX):
        assert ptm_file_basis(d)[f] == pytest.approx(rel[k])
        assert PTM_TO_RELIGHT_INDEX[f] == k


def test_bilinear_weights_reproduce_nodes() -> None:
    R = 8
    nodes = octahedral_node_directions(R)
    upper = nodes[:, 2] > 0.05
    w = bilinear_weights(nodes[upper], R)
    np.testing.assert_allclose(w.sum(axis=-1), 1.0, atol=1e-12)
    idx = np.nonzero(upper)[0]
    np.testing.assert_allclose(w[np.arange(len(idx)), idx], 1.0, atol=1e-9)
    # direction → octahedral → same cell centre
    oc = octahedral_coords(nodes[upper])
    assert np.all(np.abs(oc) <= 1 + 1e-12)


def test_rbf_weights(dome49) -> None:
    q = np.array([0.2, 0.1, np.sqrt(1 - 0.05)])
    for w in (rbf_weights_fixed(q, dome49, 0.3), rbf_weights_adaptive(q, dome49)):
        assert w.shape == (49,)
        assert w.sum() == pytest.approx(1.0)
        assert np.argmax(w) == np.argmin(np.linalg.norm(dome49 - q, axis=1))
    # at an input light the fixed narrow kernel picks that light
    w = rbf_weights_fixed(dome49[5], dome49, 0.05)
    assert w[5] > 0.999


def test_sigma_follows_light_density(dome49) -> None:
    s49 = rbf_sigma_from_density(dome49)
    s25 = rbf_sigma_from_density(dome49[::2])
    assert 0.2 < s49 < 0.5
    assert s25 > s49 * 1.15   # fewer lights → wider kernel, not a constant
