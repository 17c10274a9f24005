"""Sub-pixel highlight centres: Gaussian, clipped, in shadow; and against the simulator."""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import scene, truth

from calibration.highlights import find_highlights, locate_highlight
from calibration.scan import scan_frames
from rtiacq.core.imageio import read_image


def _spot(c, sigma, peak, *, size=81, bg=0.01, noise=0.002, seed=0):
    v, u = np.mgrid[0:size, 0:size].astype(np.float64)
    y = bg + peak * np.exp(-((u - c[0]) ** 2 + (v - c[1]) ** 2) / (2 * sigma ** 2))
    y += np.random.default_rng(seed).normal(0, noise, y.shape)
    disc = np.hypot(u - 40, v - 40) <= 38
    return y.astype(np.float32), disc


@pytest.mark.parametrize("c", [(40.3, 37.8), (25.55, 50.1), (52.0, 30.25)])
def test_gaussian_spot_to_a_few_hundredths_of_a_pixel(c):
    y, disc = _spot(c, 2.0, 0.6)
    r = locate_highlight(y, disc, saturated_level=0.98, shadow_level=0.02)
    assert not r["saturated"]
    assert np.hypot(r["position"][0] - c[0], r["position"][1] - c[1]) < 0.05
    assert 0 < r["sigma"] < 0.1


def test_clipped_spot_is_flagged_and_still_centred():
    c = (41.37, 39.62)
    y, disc = _spot(c, 3.0, 3.0)
    y = np.minimum(y, 1.0)
    r = locate_highlight(y, disc, saturated_level=0.98, shadow_level=0.02)
    assert r["saturated"]
    assert np.hypot(r["position"][0] - c[0], r["position"][1] - c[1]) < 0.1


def test_clipped_background_leaking_in_at_the_edge_is_not_the_highlight():
    """A bright background that clips beyond the rim, reached by a search disc a little off
    its place, is a clipped blob many times the LED's, at the disc's edge: the LED's small
    clipped spot inside is the highlight. An LED's own clipped spot at the edge (a grazing
    light), with nothing clipped inside, is still taken."""
    c = (30.4, 44.6)
    y, disc = _spot(c, 1.5, 3.0)
    v, u = np.mgrid[0:81, 0:81]
    y[np.hypot(u - 40, v - 40) >= 36.5] = 1.0     # the clipped background
    y = np.minimum(y, 1.0)
    r = locate_highlight(y, disc, saturated_level=0.98, shadow_level=0.02)
    assert r["saturated"] and not r["on_rim"]
    assert np.hypot(r["position"][0] - c[0], r["position"][1] - c[1]) < 0.15
    edge = (40.0 + 37.0, 40.0)
    y, disc = _spot(edge, 2.0, 3.0)
    r = locate_highlight(np.minimum(y, 1.0), disc, saturated_level=0.98, shadow_level=0.02)
    assert r["on_rim"] and abs(r["position"][1] - 40.0) < 0.2 and r["position"][0] > 74.0


def test_no_spot_means_in_shadow():
    y, disc = _spot((40, 40), 2.0, 0.0)
    r = locate_highlight(y, disc, saturated_level=0.98, shadow_level=0.02)
    assert r["position"] is None


def test_simulated_highlights_against_truth(tmp_path_factory):
    folder = scene(tmp_path_factory, size_px=(512, 512), lights=25, spheres=2,
                   sphere_diameter_px=150.0)
    t = truth(folder)
    paths = sorted((folder / "frames").iterdir())
    sc = scan_frames(lambda i: read_image(paths[i]).pixels, len(paths), encoding="srgb")
    from calibration.spheres import Sphere

    errs = []
    for ts in t["spheres"]:
        s = Sphere(1, tuple(ts["center_px"]), ts["radius_px"])
        for h, th in zip(find_highlights(sc, s), ts["highlights_px"], strict=True):
            assert (h.position_px is None) == (th is None)
            if th is not None:
                errs.append(np.hypot(h.position_px[0] - th[0], h.position_px[1] - th[1]))
    errs = np.array(errs)
    print(f"highlight error vs truth: mean {errs.mean():.3f} px, max {errs.max():.3f} px")
    assert errs.mean() <= 0.2 and errs.max() <= 0.5
