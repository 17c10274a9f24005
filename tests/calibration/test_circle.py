"""Circle fits and sub-pixel rim points on rendered discs."""

from __future__ import annotations

import numpy as np

from calibration.circle import fit_circle, fit_circle_kasa, radial_edge_points


def _disc(size, c, r, *, inside=0.05, outside=0.8, ss=8, noise=0.0, seed=0):
    """Anti-aliased disc by supersampling; pixel (i, j) covers [i−½, i+½]."""
    off = (np.arange(ss) + 0.5) / ss - 0.5
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    acc = np.zeros((size, size))
    for dy in off:
        for dx in off:
            acc += np.hypot(u + dx - c[0], v + dy - c[1]) <= r
    img = outside + (inside - outside) * acc / ss ** 2
    if noise:
        img = img + np.random.default_rng(seed).normal(0, noise, img.shape)
    return img


def test_kasa_and_geometric_exact_on_clean_points():
    t = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    p = np.column_stack([12.3 + 40 * np.cos(t), -7.1 + 40 * np.sin(t)])
    cu, cv, r = fit_circle_kasa(p)
    assert abs(cu - 12.3) < 1e-9 and abs(cv + 7.1) < 1e-9 and abs(r - 40) < 1e-9
    f = fit_circle(p)
    assert abs(f.radius_px - 40) < 1e-9 and f.rms_px < 1e-9


def test_geometric_fit_rejects_outliers_on_a_short_arc():
    rng = np.random.default_rng(4)
    t = rng.uniform(0, np.pi * 0.8, 120)
    p = np.column_stack([100 + 60 * np.cos(t), 80 + 60 * np.sin(t)])
    p += rng.normal(0, 0.1, p.shape)
    p[:10] += rng.uniform(5, 15, (10, 2))  # rays that hit a highlight or the support
    f = fit_circle(p)
    assert np.hypot(f.center_px[0] - 100, f.center_px[1] - 80) < 0.1
    assert abs(f.radius_px - 60) < 0.1
    assert f.inliers[:10].sum() <= 1


def test_rim_points_locate_a_blurred_disc_to_a_small_fraction_of_a_pixel():
    c, r = (80.37, 76.81), 55.4
    img = _disc(160, c, r, noise=0.01)
    pts, _s = radial_edge_points(img, (81.5, 76.0), 54.0, n_rays=180, search=0.15)
    f = fit_circle(pts)
    assert np.hypot(f.center_px[0] - c[0], f.center_px[1] - c[1]) < 0.05
    assert abs(f.radius_px - r) < 0.05
