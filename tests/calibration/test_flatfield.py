"""Flat field from white patches against the simulator's true k_i (INTERFACES.md §2–3)."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.flatfield import (
    fit_flat_field,
    geometry_intensity_grid,
    intensity_grid,
    sample_white,
)
from calibration.intensity import normalise_intensity
from rtiacq.core.errors import CalibrationError
from simulators.scene import SceneConfig, build_scene, render_frame
from simulators.scene.truth import lightfield_truth


@pytest.fixture(scope="module")
def near_scene():
    """Near dome (3 field widths), cos⁴ vignetting, ±15 % LED gains, four white patches."""
    cfg = SceneConfig(size_px=(256, 256), lights=25, spheres=0, near_radius=3, vignetting=True,
                      led_spread_pct=15, white="patches", seed=5)
    sc = build_scene(cfg)
    samples = []
    for i in range(sc.n_frames):
        pts, vals = sample_white(render_frame(sc, i), list(sc.white_rects))
        samples.append(vals)
    lf = lightfield_truth(sc, [f"image{i + 1:02d}" for i in range(sc.n_frames)])
    truth = normalise_intensity(lf.intensity, lf.grid_u, lf.grid_v, sc.size_px)
    gu, gv = lf.grid_u, lf.grid_v
    iu, iv = np.meshgrid(np.round(gu).astype(int), np.round(gv).astype(int))
    obj = (sc.material_index[iv, iu] == 0) & ~sc.sphere_mask[iv, iu]  # the relief's pixels
    return sc, pts, np.array(samples), truth, gu, gv, obj


def _residual(est, truth, obj):
    rel = (est / truth - 1.0)[:, obj]
    return float(np.sqrt(np.mean(rel ** 2))), float(np.abs(rel).max())


def test_flat_field_with_true_positions_meets_1pct_rms_2pct_max(near_scene):
    sc, pts, vals, truth, gu, gv, obj = near_scene
    ff = fit_flat_field(vals, pts, sc.size_px, positions_mm=sc.leds.positions_mm,
                        mm_per_px=sc.config.mm_per_px, radius_mm=sc.leds.radius_mm)
    est = intensity_grid(ff, gu, gv)
    rms, mx = _residual(est, truth, obj)
    print(f"flat field, true positions: rms {rms:.4%} max {mx:.4%}")
    assert rms <= 0.01 and mx <= 0.02, (rms, mx)
    # the fitted vignetting focal is the simulator's cos⁴ focal within 2 %
    assert ff.focal_px == pytest.approx(sc.vignetting_focal_px, rel=0.02)
    # normalisation: median over frames at the centre node is 1
    c = len(gu) // 2
    assert np.median(est[:, c, c]) == pytest.approx(1.0, abs=1e-6)


def test_flat_field_with_calibration_sized_position_errors(near_scene):
    """Positions off by 0.3° in direction and 2 % in distance (the calibration's targets)."""
    sc, pts, vals, truth, gu, gv, obj = near_scene
    rng = np.random.default_rng(11)
    pos = sc.leds.positions_mm
    d = pos / np.linalg.norm(pos, axis=1, keepdims=True)
    tilt = rng.normal(0, np.radians(0.3) / np.sqrt(2), (len(d), 3))
    tilt -= (tilt * d).sum(1, keepdims=True) * d
    d2 = d + tilt
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    pos2 = d2 * np.linalg.norm(pos, axis=1, keepdims=True) * (1 + rng.normal(0, 0.02, (len(d), 1)))
    ff = fit_flat_field(vals, pts, sc.size_px, positions_mm=pos2, mm_per_px=sc.config.mm_per_px,
                        radius_mm=sc.leds.radius_mm, tilt=True)
    rms, mx = _residual(intensity_grid(ff, gu, gv), truth, obj)
    print(f"flat field, perturbed positions: rms {rms:.4%} max {mx:.4%}")
    # k_i is observed only through k_i·l_z on the white: an elevation error δe changes l_z by
    # δe/tan(e), 3 % at 10°; so this bound is looser than the exact-position one
    assert rms <= 0.02 and mx <= 0.06, (rms, mx)


def test_without_white_geometry_alone_misses_gain_spread(near_scene):
    """The LED gain spread is only visible on the white: geometry alone is off by ~±15 %."""
    sc, pts, vals, truth, gu, gv, obj = near_scene
    est = geometry_intensity_grid(sc.leds.positions_mm, gu, gv, sc.size_px,
                                  mm_per_px=sc.config.mm_per_px, radius_mm=sc.leds.radius_mm,
                                  focal_px=sc.vignetting_focal_px)
    rms, mx = _residual(est, truth, obj)
    assert mx > 0.05
    # and dividing the gains out recovers the truth (the geometry part itself is exact)
    g = sc.leds.gains / np.median(sc.leds.gains)
    est_g = normalise_intensity(est * g[:, None, None], gu, gv, sc.size_px)
    assert _residual(est_g, truth, obj)[1] < 1e-4


def test_dark_white_sample_frame_raises():
    vals = np.ones((3, 4))
    vals[1] = 0.0
    pts = np.array([[10.0, 10], [50, 10], [10, 50], [50, 50]])
    with pytest.raises(CalibrationError, match="frame 2"):
        fit_flat_field(vals, pts, (64, 64))


def test_directional_flat_field_recovers_gain_and_vignetting():
    """Directional lights: k_i = gain_i·V; samples from a known field are fitted back."""
    rng = np.random.default_rng(2)
    size = (320, 200)
    n = 12
    gains = rng.uniform(0.85, 1.15, n)
    f = 400.0
    uu, vv = np.meshgrid(np.arange(size[0]), np.arange(size[1]))
    r2 = (uu - 159.5) ** 2 + (vv - 99.5) ** 2
    vig = 1 / (1 + r2 / f ** 2) ** 2
    dirs = np.column_stack([np.zeros(n), np.zeros(n), np.linspace(0.3, 1.0, n)])
    rects = [(140, 4, 40, 20), (140, 176, 40, 20), (4, 80, 20, 40), (296, 80, 20, 40)]
    vals = []
    for i in range(n):
        img = 0.9 * gains[i] * vig * dirs[i, 2] * (1 + rng.normal(0, 0.003, vig.shape))
        pts, v = sample_white(img, rects)
        vals.append(v)
    ff = fit_flat_field(np.array(vals), pts, size, directions=dirs)
    assert ff.focal_px == pytest.approx(f, rel=0.05)
    k = ff.evaluate(uu[::20, ::20], vv[::20, ::20])
    truth = gains[:, None, None] * vig[None, ::20, ::20]
    ratio = k / truth
    ratio /= np.median(ratio)
    assert np.abs(ratio - 1).max() < 0.01


@pytest.mark.slow
def test_flat_field_acceptance_scene_with_auto_white():
    """Issue 11 scene at 512 px: near 3, vignetting, ±15 % gains, 49 lights, two spheres;
    white found automatically on the mean image, then fitted with the true positions."""
    from calibration.white import find_white_references

    cfg = SceneConfig(size_px=(512, 512), near_radius=3, vignetting=True, led_spread_pct=15,
                      white="patches", sphere_diameter_px=75, seed=9)
    sc = build_scene(cfg)
    frames = [np.minimum(render_frame(sc, i), 1.0) for i in range(sc.n_frames)]
    rects = find_white_references(np.mean(frames, axis=0))
    assert len(rects) == 4
    pts, _v = sample_white(frames[0], rects)
    vals = np.array([sample_white(f, rects)[1] for f in frames])
    ff = fit_flat_field(vals, pts, sc.size_px, positions_mm=sc.leds.positions_mm,
                        mm_per_px=cfg.mm_per_px, radius_mm=sc.leds.radius_mm)
    lf = lightfield_truth(sc, [f"image{i + 1:02d}" for i in range(sc.n_frames)])
    truth = normalise_intensity(lf.intensity, lf.grid_u, lf.grid_v, sc.size_px)
    iu, iv = np.meshgrid(np.round(lf.grid_u).astype(int), np.round(lf.grid_v).astype(int))
    obj = (sc.material_index[iv, iu] == 0) & ~sc.sphere_mask[iv, iu]
    rms, mx = _residual(intensity_grid(ff, lf.grid_u, lf.grid_v), truth, obj)
    print(f"flat field 512 px, auto white: rms {rms:.4%} max {mx:.4%}")
    assert rms <= 0.01 and mx <= 0.02


def test_white_target_frames_give_k():
    """A white board under each light (a·k·l_z, rendered from the simulator's model)."""
    from calibration.flatfield import white_frame_intensity
    from calibration.intensity import light_z_components
    from simulators.scene.camera import vignetting_at
    from simulators.scene.lights import light_at

    cfg = SceneConfig(size_px=(160, 120), lights=9, spheres=0, near_radius=2,
                      led_spread_pct=15, vignetting=True)
    sc = build_scene(cfg)
    uu, vv = np.meshgrid(np.arange(160.0), np.arange(120.0))
    from rtiacq.core.geometry import uv_to_xy
    x, y = uv_to_xy(uu, vv, sc.size_px, mm_per_px=cfg.mm_per_px)
    pts = np.stack([x, y, np.zeros_like(x)], axis=-1)
    vig = vignetting_at(uu, vv, size_px=sc.size_px, focal_px=sc.vignetting_focal_px)
    lf = lightfield_truth(sc, [f"f{i}" for i in range(sc.n_frames)])
    gpts = np.stack(np.meshgrid(lf.grid_u, lf.grid_v), -1)
    gx, gy = uv_to_xy(gpts[..., 0], gpts[..., 1], sc.size_px, mm_per_px=cfg.mm_per_px)
    lz = light_z_components(sc.leds.positions_mm, np.stack([gx, gy, np.zeros_like(gx)], -1))
    est = []
    for i in range(sc.n_frames):
        ldir, k = light_at(sc.leds, i, pts)
        board = 0.9 * k * vig * ldir[..., 2]
        board = board * (1 + np.random.default_rng(i).normal(0, 0.01, board.shape))
        est.append(white_frame_intensity(board, lf.grid_u, lf.grid_v, lz=lz[i]))
    est = normalise_intensity(np.array(est), lf.grid_u, lf.grid_v, sc.size_px)
    truth = normalise_intensity(lf.intensity, lf.grid_u, lf.grid_v, sc.size_px)
    err = np.abs(est / truth - 1)
    print(f"white-target frames: max {err.max():.4%}, rms {np.sqrt(np.mean(err ** 2)):.4%}")
    assert err.max() < 0.005
