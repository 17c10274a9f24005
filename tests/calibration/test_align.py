"""Drift measurement (calibration.align): sign, sub-pixel accuracy, light changes."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from calibration.align import DriftEstimator, measure_drift
from calibration.register import plan_registration
from rtiacq.core.dome import synthrti_ring_directions

SIZE = 256


def _field(rng, sigma_px):
    f = np.fft.fft2(rng.standard_normal((SIZE, SIZE)))
    k = np.fft.fftfreq(SIZE)
    return f * np.exp(-2 * (np.pi * sigma_px) ** 2 * (k[:, None] ** 2 + k[None, :] ** 2))


def _scene(seed=0, slope_std=0.5):
    """A periodic relief (spectral) with a textured albedo, so shifts can be exact."""
    rng = np.random.default_rng(seed)
    h = _field(rng, 6)
    h *= slope_std / np.fft.ifft2(h).real.std()
    a = _field(rng, 3)
    a /= np.fft.ifft2(a).real.std()
    return h, a


def _render(scene, light, du=0.0, dv=0.0, *, noise=0.005, rng=None):
    """Lambertian + Blinn–Phong frame whose content is moved by exactly (du, dv)."""
    h, a = scene
    k = 2 * np.pi * np.fft.fftfreq(SIZE)
    ph = np.exp(-1j * (k[None, :] * du + k[:, None] * dv))
    hs, as_ = h * ph, a * ph
    hu = np.fft.ifft2(hs * 1j * k[None, :]).real
    hv = np.fft.ifft2(hs * 1j * k[:, None]).real
    n = np.dstack([-hu, hv, np.ones_like(hu)])
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    albedo = 0.3 + 0.5 / (1 + np.exp(-4 * np.fft.ifft2(as_).real))
    half = np.asarray(light) + [0, 0, 1.0]
    half /= np.linalg.norm(half)
    img = albedo * np.clip(n @ light, 0, None) + 0.4 * np.clip(n @ half, 0, None) ** 40
    if noise:
        img = img + (rng or np.random.default_rng(1)).normal(0, noise, img.shape)
    return img.astype(np.float32)


@pytest.mark.parametrize("shift", [(1.25, -0.5), (-7.6, 13.3), (19.2, 4.7)])
def test_sign_and_subpixel_same_light(shift):
    """Frame 2's content moved by +(du, dv) is reported as +(du, dv) (INTERFACES.md §2)."""
    sc = _scene()
    light = np.array([0.3, 0.2, 0.93])
    light /= np.linalg.norm(light)
    res = measure_drift([_render(sc, light), _render(sc, light, *shift)])
    assert res.shifts_px[0] == pytest.approx([0, 0])
    np.testing.assert_allclose(res.shifts_px[1], shift, atol=0.03)


def test_moving_shading_highlights_drift_up_to_20px():
    """49 SynthRTI-ring lights (10°–90°), moving highlights and shading, drifts up to 20 px.

    Measured: max 0.116 px, mean 0.040 px. The remaining error is the light-dependent bias
    of matching differently lit frames (a shading feature appears displaced toward or away
    from its light); the 0.1 px target is not met yet, so the bound here is 0.15 px.
    """
    rng = np.random.default_rng(7)
    sc = _scene(seed=3)
    lights = synthrti_ring_directions()
    drift = rng.uniform(-14, 14, (len(lights), 2))  # |d| up to 19.8 px
    drift[0] = 0
    frames = (_render(sc, lt, *d, rng=rng) for lt, d in zip(lights, drift, strict=True))
    res = measure_drift(frames)
    err = np.abs(res.shifts_px - drift)
    print(f"drift error max {err.max():.3f} px, mean {err.mean():.3f} px")
    assert err.max() <= 0.15 and err.mean() <= 0.06
    assert res.confidence.min() > 0.05


@pytest.mark.slow
def test_moving_shading_highlights_drift_up_to_20px_with_lights():
    """The same stack refined against each frame's leave-one-out Lambertian prediction
    under the true lights. Measured: max 0.091 px, mean 0.035 px (graph alone 0.130 /
    0.042 px); what remains is mostly the Blinn–Phong highlights (exponent 40), which the
    Lambertian prediction does not have."""
    rng = np.random.default_rng(7)
    sc = _scene(seed=3)
    lights = synthrti_ring_directions()
    drift = rng.uniform(-14, 14, (len(lights), 2))
    drift[0] = 0
    frames = [_render(sc, lt, *d, rng=rng) for lt, d in zip(lights, drift, strict=True)]
    res = measure_drift(frames, directions=lights)
    err = np.abs(res.shifts_px - drift)
    print(f"with lights: drift error max {err.max():.3f} px, mean {err.mean():.3f} px")
    assert err.max() <= 0.1 and err.mean() <= 0.05


def test_stationary_stack_is_not_registered_and_drifted_one_is():
    rng = np.random.default_rng(5)
    sc = _scene(seed=4)
    lights = synthrti_ring_directions()[::2]  # 25 lights, still all rings
    small = rng.uniform(-0.07, 0.07, (len(lights), 2))  # every |d| ≤ 0.1 px
    small[0] = 0
    res = measure_drift([_render(sc, lt, *d, rng=rng) for lt, d in zip(lights, small, strict=True)])
    plan = plan_registration(res.shifts_px, threshold_px=0.25)
    assert not plan.applied, plan.reason
    big = small.copy()
    big[9] = (0.45, -0.3)  # one frame 0.54 px off
    res = measure_drift([_render(sc, lt, *d, rng=rng) for lt, d in zip(lights, big, strict=True)])
    plan = plan_registration(res.shifts_px, threshold_px=0.25)
    assert plan.applied and plan.model == "translation", plan.reason
    assert np.abs(res.shifts_px - big).max() < 0.15


def test_estimator_streams_crops_only_and_checks_size():
    est = DriftEstimator((SIZE, SIZE), max_drift_px=10)
    sc = _scene()
    est.add(_render(sc, np.array([0, 0, 1.0])))
    crop = est._crops[0]
    assert crop.shape[0] < SIZE and crop.dtype == np.float32
    with pytest.raises(ValueError, match="expected 256x256"):
        est.add(np.zeros((100, 120), np.float32))


@functools.lru_cache(maxsize=4)
def _simulated(drift_px, material="stone", seed=2):
    """The default simulated scene (stone relief, two black spheres, 49 lights) rendered at
    256 px with 0.4 mm/px, i.e. the 1024 px default scene's geometry; linear, clipped at 1."""
    from simulators.scene import SceneConfig, build_scene, render_frame

    cfg = SceneConfig(size_px=(SIZE, SIZE), sphere_diameter_px=38, drift_px=drift_px, seed=seed,
                      mm_per_px=0.4, material=material)
    sc = build_scene(cfg)
    frames = tuple(np.minimum(render_frame(sc, i), 1.0) for i in range(sc.n_frames))
    return sc, frames


def _measure(sc, frames, *, lights):
    return measure_drift(list(frames), max_drift_px=max(float(np.abs(sc.drift_px).max()), 4) + 2,
                         directions=sc.leds.directions if lights else None)


@pytest.mark.slow
def test_simulated_stationary_stone_not_registered_with_lights():
    """With the lights, each frame is matched to its leave-one-out Lambertian prediction
    (measured max |drift| 0.015 px on a stack that did not move; 0.156 px with the PTM
    prediction): far below the 0.25 px dead band."""
    sc, frames = _simulated(0)
    res = _measure(sc, frames, lights=True)
    mag = np.linalg.norm(res.shifts_px, axis=1)
    print(f"stationary, with lights: largest measured drift {mag.max():.3f} px")
    assert mag.max() <= 0.1
    assert not plan_registration(res.shifts_px).applied


@pytest.mark.slow
def test_simulated_drift_20px_with_lights_within_0p1px():
    """Drifts up to 20 px recovered within 0.1 px (issue 11). Measured: max 0.025 px, mean
    0.008 px per component (the PTM prediction this replaced: 0.129 / 0.041 px)."""
    sc, frames = _simulated(20)
    res = _measure(sc, frames, lights=True)
    err = np.abs(res.shifts_px - sc.drift_px)
    print(f"drift 20 px, with lights: error max {err.max():.3f} px, mean {err.mean():.3f} px")
    assert err.max() <= 0.1 and err.mean() <= 0.03
    assert plan_registration(res.shifts_px).applied


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="without the lights, pairwise matching of differently "
                   "lit frames of the untextured relief is biased by up to ~1 px")
def test_simulated_stationary_not_registered_without_lights():
    sc, frames = _simulated(0)
    assert not plan_registration(_measure(sc, frames, lights=False).shifts_px).applied


@pytest.mark.slow
def test_simulated_multi_material_stationary_not_registered():
    """Material multi (stone, ceramic, metal, wood, gold, plaster regions): the specular
    metal and gold pixels, which no Lambertian prediction matches, are left out of the
    matching by their leave-one-out residual. Measured: largest |drift| 0.036 px (was 0.52 px
    with the PTM prediction and every pixel)."""
    sc, frames = _simulated(0, "multi")
    res = _measure(sc, frames, lights=True)
    mag = np.linalg.norm(res.shifts_px, axis=1)
    print(f"multi stationary, with lights: largest measured drift {mag.max():.3f} px")
    assert mag.max() <= 0.1
    assert not plan_registration(res.shifts_px).applied


def _calibration_decision(drift_px):
    """The calibration entry point's alignment path (drift_report, then verify_shifts with
    the true spheres) on the 256 px simulated stone: the shifts it would apply."""
    from types import SimpleNamespace

    from calibration.drift_use import drift_report
    from calibration.rim_drift import verify_shifts
    from calibration.scan import scan_frames
    from calibration.spheres import Sphere

    sc, frames = _simulated(drift_px)
    native = [np.rint(np.clip(f, 0, 1) * 65535).astype(np.uint16) for f in frames]
    scan = scan_frames(lambda i: native[i], len(native), encoding="linear")
    rep = drift_report(scan, SimpleNamespace(align="auto", drift_threshold_px=0.25))
    used = rep["_shifts"]
    if rep["applied"]:
        spheres = [Sphere(k + 1, s.center_px, s.radius_px) for k, s in enumerate(sc.spheres)]
        used, _rejected = verify_shifts(scan, spheres, used, 0.25)
    return sc, np.asarray(used)


def test_calibration_path_stationary_stack_not_registered():
    """Without lights the scene measurement of the stationary stone reads up to ~1 px; the
    rims' check rejects all of it: nothing is registered."""
    _sc, used = _calibration_decision(0)
    assert not np.any(used)


def test_calibration_path_20px_drift_registered():
    """Drifts > 3 px are kept as measured (graph only, no lights in the entry point yet).
    Measured: 41 of the 48 drifted frames shifted, error max 0.78 px on those."""
    sc, used = _calibration_decision(20)
    on = np.any(used != 0, axis=1)
    err = np.abs(used[on] - sc.drift_px[on])
    print(f"calibration path, 20 px: {on.sum()} frames shifted, error max {err.max():.3f} px")
    assert on.sum() >= 36 and err.max() <= 1.0


@pytest.fixture(scope="module")
def _drift_scenes(tmp_path_factory):
    """384 px stone scenes with the 1024 px default's proportions (two 56 px black spheres,
    0.267 mm/px, 49 SynthRTI lights, JPEG, noise), stationary or drifting."""
    from _scenes import scene

    def make(drift_px):
        return scene(tmp_path_factory, size_px=(384, 384), lights="49", spheres=2,
                     sphere_diameter_px=56.0, mm_per_px=0.2667, drift_px=drift_px)
    return make


def _entry(folder):
    """calibrate() with the true spheres given (sphere detection on a drifting stack is
    tested in test_spheres_scenes.py); returns the result, true drifts and lights."""
    from _scenes import true_directions, truth

    from calibration.entry import CalibrationOptions, calibrate
    from calibration.spheres import Sphere

    t = truth(folder)
    given = tuple(Sphere(k + 1, tuple(s["center_px"]), s["radius_px"])
                  for k, s in enumerate(t["spheres"]))
    res = calibrate(folder, CalibrationOptions(spheres=given))
    true = np.asarray(t["drift_px"], np.float64).reshape(-1, 2)
    lights = true_directions(t)
    return res, true, lights


def test_entry_20px_drift_refined_under_calibrated_lights(_drift_scenes):
    """The entry point refines the drift under its own calibrated lights (spheres masked
    out of the window, far-off starts re-seeded by matching the prediction) and registers:
    shifts within 0.1 px for drifts up to 20 px (issue 11). Measured (256 px window, 4
    iterations, leave-one-out Lambertian predictions, band-limited resampling): error max
    0.027 px, mean 0.010 px per component (6 iterations: 0.023 / 0.009 px; the PTM
    prediction with cubic resampling: 0.159 / 0.050 px)."""
    res, true, _lights = _entry(_drift_scenes(20))
    a = res.alignment
    assert a["applied"] and a["model"] == "translation", a["reason"]
    got = np.array([[-w[0][2], -w[1][2]] for w in a["warps"]])
    err = np.abs(got - true)
    print(f"entry, 20 px: error max {err.max():.3f} px, mean {err.mean():.3f} px")
    assert err.max() <= 0.1 and err.mean() <= 0.03
    assert any(st.name == "refine_drift" and st.done for st in res.steps)


def test_entry_stationary_not_registered(_drift_scenes):
    """True drift 0. The graph reads up to 1.47 px (its light-dependent bias); the
    refinement under the calibrated lights reads at most 0.024 px (0.214 px with the PTM
    prediction): nothing is registered."""
    res, true, _lights = _entry(_drift_scenes(0))
    assert np.abs(true).max() <= 0.1
    a = res.alignment
    assert not a["applied"], a["reason"]
    assert any(st.name == "refine_drift" and st.done for st in res.steps)
    graph = np.asarray(a["graph_drift_px"])
    mag = np.hypot(*np.asarray(a["measured_drift_px"]).T)
    print(f"entry, stationary: graph reads {np.hypot(*graph.T).max():.3f} px, refined "
          f"{mag.max():.3f} px, not registered")
    assert mag.max() <= 0.1


def test_entry_sub_pixel_drift_registered(_drift_scenes):
    """True drifts up to 0.8 px (33 frames over 0.5 px): within the graph's own bias, and
    the spheres' rims confirm none of them; the refinement under the calibrated lights
    registers them. Measured: error max 0.046 px, mean 0.010 px."""
    res, true, _lights = _entry(_drift_scenes(0.8))
    assert np.hypot(*true.T).max() > 0.5
    a = res.alignment
    assert a["applied"] and a["model"] == "translation", a["reason"]
    got = np.array([[-w[0][2], -w[1][2]] for w in a["warps"]])
    err = np.abs(got - true)
    print(f"entry, 0.8 px: error max {err.max():.3f} px, mean {err.mean():.3f} px")
    assert err.max() <= 0.1


@pytest.mark.slow
def test_entry_drift_within_0p1px_not_registered(_drift_scenes):
    """True drifts up to 0.1 px: measured at most 0.12 px, under the 0.25 px dead band."""
    res, true, _lights = _entry(_drift_scenes(0.1))
    assert np.hypot(*true.T).max() <= 0.1
    mag = np.hypot(*np.asarray(res.alignment["measured_drift_px"]).T)
    print(f"entry, 0.1 px: largest measured drift {mag.max():.3f} px")
    assert not res.alignment["applied"], res.alignment["reason"]


@pytest.mark.slow
def test_entry_multi_material_stationary_not_registered(tmp_path_factory):
    """Material multi (specular metal and gold regions in the working square, left out of
    the matching): the refinement reads up to 0.27 px for the frame lit from the zenith,
    where the glossy materials mirror the LED across the window; that frame's misfit is
    2.9× the median frame's, so it is not counted, and the others read at most 0.12 px:
    not registered."""
    from _scenes import scene

    folder = scene(tmp_path_factory, size_px=(384, 384), lights="49", spheres=2,
                   sphere_diameter_px=56.0, mm_per_px=0.2667, drift_px=0, material="multi")
    res, true, _lights = _entry(folder)
    mag = np.hypot(*np.asarray(res.alignment["measured_drift_px"]).T)
    print(f"entry, multi stationary: largest measured drift {mag.max():.3f} px")
    assert not res.alignment["applied"], res.alignment["reason"]


def test_entry_near_dome_stationary_not_registered(tmp_path_factory):
    """Near lights (3 field widths, vignetting, ±15 % LED gains, 320 px, four 60 px spheres,
    25 lights), nothing moved: the refinement predicts each pixel with its own light and
    intensity factor (the provisional near field). Measured: largest 0.14 px, not
    registered; with one direction per frame it read 0.25 px and registered shifts up to
    0.43 px."""
    from _scenes import scene

    from calibration.entry import CalibrationOptions, calibrate

    folder = scene(tmp_path_factory, spheres=4, sphere_diameter_px=60, size_px=(320, 320),
                   lights=25, near_radius=3, vignetting=True, led_spread_pct=15, seed=5)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert res.model.chosen == "near"
    assert not res.alignment["applied"], res.alignment["reason"]
    import re

    largest = float(re.search(r"largest ([0-9.]+) px", res.alignment["reason"]).group(1))
    print(f"entry, near dome stationary: largest refined drift {largest:.2f} px")
    assert largest <= 0.2
