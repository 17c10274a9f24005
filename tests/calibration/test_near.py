"""Ray intersection, near light fields, affine interpolation, fusion and the model choice."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.lights import choose_light_model, fuse_directions
from calibration.near import affine_lightfield, intersect_rays, near_lightfield


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_intersection_recovers_a_point_from_noisy_rays():
    rng = np.random.default_rng(0)
    target = np.array([[300.0, -200.0, 900.0], [-50.0, 80.0, 1500.0]])
    origins = rng.uniform(-400, 400, (4, 2, 3))
    origins[..., 2] = 40
    dirs = _unit(target[None] - origins)
    noisy = _unit(dirs + rng.normal(0, np.radians(0.05), dirs.shape))
    pos = intersect_rays(origins, noisy)
    err = np.linalg.norm(pos.positions_px - target, axis=1) / np.linalg.norm(target, axis=1)
    assert err.max() < 0.01
    assert np.all(pos.residual_deg < 0.2)
    assert np.all(np.isfinite(pos.conditioning)) and not pos.far.any()


def test_parallel_rays_are_flagged_far():
    o = np.array([[[0.0, 0, 0]], [[100.0, 0, 0]]])
    d = np.array([[[0.0, 0.0, 1.0]], [[0.0, 0.0, 1.0]]])
    assert intersect_rays(o, d).far[0]


def test_near_lightfield_directions_and_inverse_square():
    pos = np.array([[0.0, 0.0, 1000.0], [800.0, 0.0, 600.0]])
    lf = near_lightfield(["a", "b"], pos, (201, 101), grid=5)
    # at the centre node the direction points at the light
    d_centre = lf.directions[:, 2, 2]
    np.testing.assert_allclose(d_centre, _unit(pos), atol=1e-6)
    # intensity ∝ 1/d², normalised to median 1 at the centre
    k = lf.intensity[:, 2, 2]
    assert abs(np.median(k) - 1.0) < 1e-6
    corner = np.array([-100.0, 50.0, 0.0])  # node (0, 0): u = 0, v = 0 → x = −100, y = +50
    d2 = np.sum((pos - corner) ** 2, axis=1)
    ratio = lf.intensity[:, 0, 0] / lf.intensity[:, 2, 2]
    np.testing.assert_allclose(ratio, np.sum(pos ** 2, axis=1) / d2, rtol=1e-5)


def test_affine_field_is_exact_for_affine_directions():
    centres = np.array([[10.0, 10.0], [90.0, 10.0], [10.0, 90.0], [90.0, 90.0]])
    a = np.array([[0.002, 0.0, 0.0], [0.0, -0.001, 0.0]])
    base = np.array([0.2, 0.1, 0.9])
    raw = np.array([base + c[0] * a[0] + c[1] * a[1] for c in centres])[:, None, :]
    lf = affine_lightfield(["f"], centres, raw, (101, 101), grid=3)
    want = _unit(base + 50 * a[0] + 50 * a[1])
    np.testing.assert_allclose(lf.directions[0, 1, 1], want, atol=1e-6)


def test_fusion_weights_by_uncertainty_and_skips_missing():
    d = np.array([[[0.0, 0.0, 1.0], [np.nan] * 3], [[0.1, 0.0, 1.0], [0.0, 0.6, 0.8]]])
    d = np.where(np.isfinite(d), d / np.linalg.norm(np.nan_to_num(d), axis=-1, keepdims=True), d)
    sig = np.array([[0.1, np.inf], [1.0, 0.5]])
    f = fuse_directions(d, sig)
    # frame 1: sphere 1 has 100× the weight of sphere 2
    ang = np.degrees(np.arccos(f.directions[0] @ d[0, 0]))
    assert ang < 0.1
    np.testing.assert_allclose(f.directions[1], d[1, 1], atol=1e-12)
    assert f.spheres_used == [[1, 2], [2]]


@pytest.mark.parametrize("spread_deg, expect", [(0.05, "directional"), (3.0, "near")])
def test_model_choice_from_disagreement(spread_deg, expect):
    rng = np.random.default_rng(2)
    base = _unit(rng.normal(0, 1, (30, 3)) + [0, 0, 2.5])
    rot = np.radians(spread_deg)
    other = _unit(base + [rot, 0, 0])
    noise = np.radians(0.1)
    d = np.stack([_unit(base + rng.normal(0, noise, base.shape)),
                  _unit(other + rng.normal(0, noise, base.shape))])
    sig = np.full((2, 30), 0.15)
    m = choose_light_model(d, sig)
    assert m.chosen == expect
    assert ("lights are near" in m.reason) == (expect == "near")
    assert m.disagreement_deg is not None and m.ratio is not None


def test_spheres_that_disagree_but_whose_rays_do_not_meet_are_not_near():
    """A disagreement beyond the spheres' spread is parallax only where their rays meet at
    the LEDs far more closely than the directions agree (MEET_RATIO)."""
    from calibration.lights import MEET_RATIO

    rng = np.random.default_rng(3)
    base = _unit(rng.normal(0, 1, (30, 3)) + [0, 0, 2.5])
    d = np.stack([_unit(base + rng.normal(0, np.radians(0.1), base.shape)),
                  _unit(base + [np.radians(3.0), 0, 0])])
    sig = np.full((2, 30), 0.15)
    near = choose_light_model(d, sig, meet_deg=0.1)
    assert near.chosen == "near" and "rays meet within 0.10°" in near.reason
    far = choose_light_model(d, sig, meet_deg=1.2 * near.disagreement_deg / MEET_RATIO)
    assert far.chosen == "directional" and "not parallax" in far.reason
