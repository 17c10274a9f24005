"""Orthographic reflection and its uncertainty (CALIBRATION.md §1c, §1e)."""

from __future__ import annotations

import numpy as np

from calibration.reflection import (
    direction_jacobian_px,
    direction_uncertainty_deg,
    directions_orthographic,
    highlights_from_directions,
)


def _dirs(n=200, seed=1):
    rng = np.random.default_rng(seed)
    az = rng.uniform(0, 2 * np.pi, n)
    el = rng.uniform(np.radians(5), np.radians(90), n)
    return np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=1)


def test_round_trip_direction_highlight_direction():
    d = _dirs()
    h = highlights_from_directions((300.0, 200.0), 80.0, d)
    back = directions_orthographic((300.0, 200.0), 80.0, h)
    ang = np.degrees(np.arccos(np.clip((d * back).sum(1), -1, 1)))
    assert ang.max() < 1e-5  # arccos near 1 resolves ~1e-6°


def test_zenith_and_axes():
    # centre → light from the camera; a point right of the centre → light from the right;
    # a point above (v smaller) → light from the top (y up)
    d = directions_orthographic((10.0, 10.0), 10.0, [(10, 10), (15, 10), (10, 5)])
    np.testing.assert_allclose(d[0], [0, 0, 1], atol=1e-12)
    assert d[1, 0] > 0.8 and abs(d[1, 1]) < 1e-12
    assert d[2, 1] > 0.8 and abs(d[2, 0]) < 1e-12
    # ρ = sin 45° gives a light in the object plane
    r = np.sin(np.radians(45)) * 10
    assert abs(directions_orthographic((0, 0), 10, [(r, 0)])[0, 2]) < 1e-12


def test_jacobian_matches_finite_differences():
    c, r = (50.0, 60.0), 40.0
    h = highlights_from_directions(c, r, _dirs(20, seed=3))
    jac = direction_jacobian_px(c, r, h)
    eps = 1e-5
    for axis in range(2):
        dh = np.zeros(2)
        dh[axis] = eps
        num = (directions_orthographic(c, r, h + dh) - directions_orthographic(c, r, h - dh)) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, axis], num, atol=1e-6)


def test_uncertainty_matches_worked_values():
    # CALIBRATION.md §1e: r = 100 px, σ = 0.5 px → 0.57° at zenith (per axis; ours is the
    # 2-D total, √2 larger), growing toward grazing
    r = 100.0
    el = np.radians([90.0, 30.0, 10.0])
    d = np.stack([np.cos(el), np.zeros(3), np.sin(el)], axis=1)
    h = highlights_from_directions((0, 0), r, d)
    u = direction_uncertainty_deg((0, 0), r, h, highlight_sigma_px=0.5)
    per_axis_zenith = u[0] / np.sqrt(2)
    assert abs(per_axis_zenith - 0.573) < 0.01
    radial_10 = np.degrees(2 * 0.5 / (r * np.cos(np.radians(40))))
    tangential_10 = np.degrees(2 * np.cos(np.radians(40)) * 0.5 / r)
    assert abs(u[2] - np.hypot(radial_10, tangential_10)) < 0.01


def test_perspective_tends_to_orthographic_and_is_exact_on_axis():
    from calibration.reflection import directions_perspective

    c, r = (700.0, 300.0), 60.0
    d = _dirs(30, seed=5)
    h = highlights_from_directions(c, r, d)
    ortho = directions_orthographic(c, r, h)
    errs = [angle_max(directions_perspective(c, r, h, size_px=(1001, 601), f_px=f), ortho)
            for f in (1e3, 1e4, 1e7)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.01
    # a sphere on the optical axis: its centre pixel reflects the camera itself
    on = directions_perspective((500.0, 300.0), r, [(500.0, 300.0)], size_px=(1001, 601),
                                f_px=800.0)
    np.testing.assert_allclose(on[0], [0, 0, 1], atol=1e-12)
    # an off-axis sphere seen by a short lens: the camera's own reflection sits toward the
    # principal point, so the orthographic formula is off by degrees there
    near = directions_perspective(c, r, [c], size_px=(1001, 601), f_px=800.0)
    assert angle_max(near, directions_orthographic(c, r, [c])) > 5.0


def angle_max(a, b):
    return float(np.degrees(np.arccos(np.clip((np.asarray(a) * np.asarray(b)).sum(1), -1, 1))).max())
