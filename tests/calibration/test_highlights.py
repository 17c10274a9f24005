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
