"""The procedural relief: exact analytic normals, its height range, a flat border."""

from __future__ import annotations

import numpy as np
import pytest

from simulators.scene import SceneConfig, build_scene
from simulators.scene.heightfield import height_and_gradient, make_relief, normals_from_gradient


@pytest.mark.parametrize("seed", [0, 7])
def test_gradient_matches_central_differences(seed):
    rel = make_relief(seed, 2.0)
    rng = np.random.default_rng(seed)
    u = rng.uniform(150, 360, 2000)
    v = rng.uniform(150, 360, 2000)
    size, mm = (512, 512), 0.1
    _, gx, gy = height_and_gradient(rel, u, v, size_px=size, mm_per_px=mm)
    e = 1e-4
    hp = height_and_gradient(rel, u + e, v, size_px=size, mm_per_px=mm)[0]
    hm = height_and_gradient(rel, u - e, v, size_px=size, mm_per_px=mm)[0]
    np.testing.assert_allclose((hp - hm) / (2 * e * mm), gx, atol=1e-6)
    hp = height_and_gradient(rel, u, v - e, size_px=size, mm_per_px=mm)[0]   # y is up
    hm = height_and_gradient(rel, u, v + e, size_px=size, mm_per_px=mm)[0]
    np.testing.assert_allclose((hp - hm) / (2 * e * mm), gy, atol=1e-6)
    n = normals_from_gradient(gx, gy)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1, atol=1e-12)
    assert np.all(n[:, 2] > 0)


@pytest.mark.parametrize("relief_mm", [2.0, 5.0])
def test_height_range_and_flat_border(relief_mm):
    sc = build_scene(SceneConfig(size_px=(401, 401), spheres=0, relief_mm=relief_mm, lights=3))
    h = sc.height_mm
    assert np.ptp(h) == pytest.approx(relief_mm, rel=0.02)
    border = np.ones_like(h, bool)
    border[60:341, 60:341] = False                 # beyond |s| > 0.35 of the frame
    assert np.abs(h[border]).max() == 0
    assert np.abs(sc.normals[border] - [0, 0, 1]).max() < 1e-7
    assert np.abs(h[150:250, 150:250]).max() > 0.2 * relief_mm   # the centre holds relief


def test_normals_png_convention_y_up(tmp_path):
    """A slope rising to the right has a normal with x < 0; rising to the top, y < 0."""
    rel = make_relief(0, 2.0)
    _, gx, gy = height_and_gradient(rel, np.array([256.0]), np.array([256.0]),
                                    size_px=(512, 512), mm_per_px=0.1)
    n = normals_from_gradient(gx, gy)
    assert np.sign(n[0, 0]) == -np.sign(gx[0]) and np.sign(n[0, 1]) == -np.sign(gy[0])
