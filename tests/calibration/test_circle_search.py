"""Unit checks of calibration.circle_search: the strongest radial edge, and the masked
search outside a known edge."""

from __future__ import annotations

import numpy as np

from calibration.circle_search import radial_grad_maps, search_circle, without_disc


def _two_rings(size: int = 200, inner: float = 30.0, outer: float = 44.0) -> np.ndarray:
    """A dark disc of ``inner`` px inside a mid-grey ring out to ``outer`` px, on a
    slightly brighter background: the strong edge is the inner one (a mirrored horizon)."""
    yy, xx = np.mgrid[0:size, 0:size]
    rho = np.hypot(xx - 100.3, yy - 99.6)
    img = np.where(rho < inner, 0.02, np.where(rho < outer, 0.6, 0.8))
    return np.log(img.astype(np.float32))


def test_without_disc_zeroes_the_disc_only_and_leaves_the_maps_alone():
    maps = [radial_grad_maps(_two_rings())]
    masked = without_disc(maps, (100.3, 99.6), 33.0)
    yy, xx = np.mgrid[0:200, 0:200]
    disc = np.hypot(xx - 100.3, yy - 99.6) <= 33.0
    for (gx, gy), (mx, my) in zip(maps, masked, strict=True):
        assert not mx[disc].any() and not my[disc].any()
        np.testing.assert_array_equal(mx[~disc], gx[~disc])
        np.testing.assert_array_equal(my[~disc], gy[~disc])
        assert np.abs(gx[disc]).max() > 0.5  # the originals keep the inner edge


def test_the_weaker_outer_rim_is_found_outside_the_masked_inner_edge():
    maps = [radial_grad_maps(_two_rings())]
    c0 = np.array([100.3, 99.6])
    centre, radius, _ = search_circle(maps, c0, 6.0, 20.0, 60.0, (200, 200))
    assert abs(radius - 30.0) < 0.6  # unmasked: the strong inner edge
    # searched over 1.25-1.6× unmasked, the circle slides 8.6 px off to run along the
    # inner edge on one side (r 37.5, the range's floor); masked, it finds the rim
    centre, radius, _ = search_circle(without_disc(maps, c0, 1.05 * 30.0), c0, 4.5,
                                      1.25 * 30.0, 1.6 * 30.0, (200, 200))
    assert abs(radius - 44.0) < 0.6 and np.hypot(*(centre - c0)) < 0.6
