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


def _spotted_sphere(size: int = 260, c=(74.0, 74.0), radius: float = 54.0, seed: int = 0):
    """The log max image of a black sphere on grey: a dark disc full of 49 bright 5 px
    highlight spots (within 0.64 r, where lights above 10° mirror)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:size, 0:size]
    img = np.where(np.hypot(xx - c[0], yy - c[1]) < radius, 3e-4, 0.4)
    rho = 0.64 * radius * np.sqrt(rng.uniform(0, 1, 49))
    phi = rng.uniform(0, 2 * np.pi, 49)
    for u, v in zip(c[0] + rho * np.cos(phi), c[1] + rho * np.sin(phi), strict=True):
        img[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3] = 1.0
    return np.log(img.astype(np.float32) + 0.01)


def test_a_sharp_rim_missed_in_coarse_steps_is_found_in_fine_ones():
    """Started 6.8 px off the centre with a trail-sized extent, the coarse steps (6.4 px)
    fall 3 px off a sharp rim and a circle through the highlight spots wins (measured:
    r 21.5, 29.3 and 22.0 px on these three seeds); in steps of at most 1.5 px the rim is
    found."""
    for seed in range(3):
        maps = [radial_grad_maps(_spotted_sphere(seed=seed))]
        centre, radius, _ = search_circle(maps, np.array([70.8, 68.0]), 39.1, 21.5, 130.0,
                                          (260, 260), max_step_px=1.5)
        assert abs(radius - 54.0) < 0.6 and np.hypot(*(centre - (74.0, 74.0))) < 0.6
