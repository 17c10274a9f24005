"""Automatic white references on the simulator's mean image (calibration.white)."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.white import find_white_references
from simulators.scene import SceneConfig, build_scene, render_frame


def _iou(a, b):
    au0, av0, aw, ah = a
    bu0, bv0, bw, bh = b
    iw = max(0, min(au0 + aw, bu0 + bw) - max(au0, bu0))
    ih = max(0, min(av0 + ah, bv0 + bh) - max(av0, bv0))
    inter = iw * ih
    return inter / (aw * ah + bw * bh - inter)


@pytest.mark.parametrize(("white", "material"), [("patches", "stone"), ("strip", "stone"),
                                                 ("patches", "multi"), ("none", "plaster")])
def test_finds_the_simulated_white_references(white, material):
    sc = build_scene(SceneConfig(size_px=(256, 256), material=material, white=white, lights=12,
                                 seed=1, sphere_diameter_px=40, near_radius=3, vignetting=True))
    mean = np.mean([np.minimum(render_frame(sc, i), 1) for i in range(sc.n_frames)], axis=0)
    found = find_white_references(mean)
    assert len(found) == len(sc.white_rects)
    for truth in sc.white_rects:
        assert max(_iou(truth, f) for f in found) > 0.7
        # every rectangle found lies inside a true one (safe to sample)
    for f in found:
        u0, v0, w, h = f
        assert any(t[0] <= u0 and t[1] <= v0 and u0 + w <= t[0] + t[2] and v0 + h <= t[1] + t[3]
                   for t in sc.white_rects)
