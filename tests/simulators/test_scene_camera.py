"""Camera model: noise statistics on a flat patch, drift as an exact sub-pixel shift."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from simulators.scene import SceneConfig, build_scene, render_frame
from simulators.scene.layout import rect_mask


@pytest.mark.parametrize("full_well, read", [(20000.0, 8.0), (3000.0, 40.0)])
def test_noise_has_configured_mean_and_variance_on_white_patches(full_well, read):
    cfg = SceneConfig(size_px=(400, 400), lights=6, spheres=0, white="patches",
                      full_well_e=full_well, read_noise_e=read)
    scene = build_scene(cfg)
    patch = rect_mask(scene.size_px, list(scene.white_rects))
    zs, levels = [], []
    for i in range(6):
        clean = render_frame(scene, i, noise=False)[patch].astype(np.float64)
        noisy = render_frame(scene, i)[patch].astype(np.float64)
        var = clean / full_well + (read / full_well) ** 2     # the configured model
        zs.append(((noisy - clean) / np.sqrt(var)).ravel())
        levels.append(clean.mean())
    z = np.concatenate(zs)
    n = z.size
    assert n > 20000
    assert abs(z.mean()) < 4 / np.sqrt(n), f"mean {z.mean():.4f} in units of σ"
    assert abs(z.var() - 1) < 4 * np.sqrt(2 / n), f"variance ratio {z.var():.4f}"
    assert np.ptp(levels) > 0.1  # several signal levels went into it
    # frames differ in noise (independent per frame), and it is reproducible
    a = render_frame(scene, 0) - render_frame(scene, 0, noise=False)
    b = render_frame(scene, 1) - render_frame(scene, 1, noise=False)
    assert abs(np.corrcoef(a[patch].ravel(), b[patch].ravel())[0, 1]) < 0.05
    np.testing.assert_array_equal(render_frame(scene, 3), render_frame(scene, 3))


def _estimate_shift(ref: np.ndarray, moved: np.ndarray, border: int = 24) -> np.ndarray:
    """Gauss–Newton on moved(u, v) ≈ ref(u − du, v − dv), cubic-spline resampling of ref."""
    h, w = ref.shape
    vv, uu = np.mgrid[border:h - border, border:w - border].astype(np.float64)
    target = moved[border:h - border, border:w - border].astype(np.float64)
    gv, gu = np.gradient(ref.astype(np.float64))
    import cv2
    win = cv2.createHanningWindow((w, h), cv2.CV_64F)
    (su, sv), _ = cv2.phaseCorrelate(ref.astype(np.float64), moved.astype(np.float64), win)
    d = np.array([su, sv])                      # coarse, then refined
    for _ in range(12):
        cu, cv = uu - d[0], vv - d[1]
        r = map_coordinates(ref, [cv, cu], order=3) - target
        ju = -map_coordinates(gu, [cv, cu], order=3)
        jv = -map_coordinates(gv, [cv, cu], order=3)
        jac = np.stack([ju.ravel(), jv.ravel()], axis=1)
        step = np.linalg.lstsq(jac, -r.ravel(), rcond=None)[0]
        d += step
        if np.abs(step).max() < 1e-5:
            break
    return d


@pytest.mark.parametrize("drift", [0.4, 12.0])
def test_drift_is_an_exact_subpixel_shift(drift):
    base = dict(size_px=(256, 224), lights=4, spheres=0, noise=False, material="plaster",
                psf_px=0.7, seed=3)
    still = build_scene(SceneConfig(**base))
    moving = build_scene(SceneConfig(drift_px=drift, **base))
    d = moving.drift_px
    assert d[0].tolist() == [0.0, 0.0]
    mags = np.hypot(d[:, 0], d[:, 1])
    assert mags.max() <= drift + 1e-12 and mags[1:].max() > 0.3 * drift
    for i in range(1, 4):
        ref = render_frame(still, i).mean(axis=2)
        mov = render_frame(moving, i).mean(axis=2)
        est = _estimate_shift(ref, mov)
        assert np.abs(est - d[i]).max() < 0.03, f"frame {i}: measured {est}, truth {d[i]}"


def test_vignetting_is_cos4_and_one_at_centre():
    cfg = SceneConfig(size_px=(201, 151), lights=3, spheres=0, vignetting=True, noise=False,
                      material="plaster", relief_mm=0.0)
    scene = build_scene(cfg)
    flat = build_scene(SceneConfig(**{**cfg.__dict__, "vignetting": False}))
    ratio = render_frame(scene, 0)[..., 1] / render_frame(flat, 0)[..., 1]
    f = cfg.vignetting_focal_mm / cfg.sensor_mm * 201
    vv, uu = np.mgrid[0:151, 0:201]
    want = np.cos(np.arctan(np.hypot(uu - 100, vv - 75) / f)) ** 4
    np.testing.assert_allclose(ratio, want, rtol=1e-5)
    assert ratio[75, 100] == pytest.approx(1.0)


def test_ambient_adds_albedo_times_ambient():
    base = dict(size_px=(96, 96), lights=3, spheres=0, noise=False, material="plaster")
    a = render_frame(build_scene(SceneConfig(**base)), 1)
    b = render_frame(build_scene(SceneConfig(ambient=0.05, **base)), 1)
    sc = build_scene(SceneConfig(**base))
    np.testing.assert_allclose(b - a, 0.05 * sc.albedo, atol=1e-6)
