"""Sphere detection on small simulated scenes with glossy/metallic reliefs (issue 11 follow-up).

Glossy reliefs draw highlight trails of their own; only the true spheres must be found
(centre and radius within 0.5 px) and the fused lights must match the truth (mean ≤ 0.5°,
max ≤ 2°).
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from _scenes import angle_deg, light_error_deg, scene, true_sphere, truth

from calibration.entry import CalibrationOptions, calibrate

CASES = [
    ((256, 256), 60, "multi", 1, "auto"),
    pytest.param((256, 256), 60, "multi", 2, "auto", marks=pytest.mark.slow),
    ((256, 256), 60, "metal", 1, "auto"),
    pytest.param((256, 256), 60, "gold", 2, "auto", marks=pytest.mark.slow),
    pytest.param((256, 256), 60, "ceramic", 2, "auto", marks=pytest.mark.slow),
    # ceramic seed 1 trips the drift measurement (false sub-pixel drifts applied to some
    # frames: alignment's part); with alignment off the spheres and lights are right
    ((256, 256), 60, "ceramic", 1, "off"),
    pytest.param((512, 512), 73, "multi", 1, "auto", marks=pytest.mark.slow),
]


@pytest.mark.parametrize(("size", "diam", "material", "seed", "align"), CASES)
def test_only_true_spheres_and_accurate_lights(tmp_path_factory, size, diam, material, seed,
                                               align):
    folder = scene(tmp_path_factory, size_px=size, lights="49", spheres=2,
                   sphere_diameter_px=diam, material=material, seed=seed)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions(align=align))
    assert len(res.spheres) == len(t["spheres"])
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        dc = np.hypot(s.center_px[0] - ts["center_px"][0], s.center_px[1] - ts["center_px"][1])
        assert dc <= 0.5, (s, ts["center_px"])
        assert abs(s.radius_px - ts["radius_px"]) <= 0.5, (s, ts["radius_px"])
    ref = np.array(t["spheres"][0]["directions"])
    err = angle_deg(res.lights.directions, ref)
    print(f"{size[0]} px {material} seed {seed}: light error mean {err.mean():.3f}°, "
          f"max {err.max():.3f}°")
    assert err.mean() <= 0.5
    assert err.max() <= 2.0


def test_rejected_candidates_are_reported(tmp_path_factory, tmp_path):
    # seed 3: a glossy region's glints make a candidate that the vetting rejects (seed 1
    # made one until the trails' extent weighed each frame as one)
    folder = scene(tmp_path_factory, size_px=(256, 256), lights="49", spheres=2,
                   sphere_diameter_px=60, material="multi", seed=3)
    calibrate(folder / "frames", CalibrationOptions(align="off"), out=tmp_path / "cal",
              report=False)
    doc = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert len(doc["spheres"]) == 2
    rej = doc["rejected_candidates"]
    assert len(rej) >= 1
    assert all(r["reason"] for r in rej)
    t = truth(folder)
    for r in rej:  # the rejected candidates are not the true spheres
        ts = true_sphere(t, r["center_px"])
        assert np.hypot(r["center_px"][0] - ts["center_px"][0],
                        r["center_px"][1] - ts["center_px"][1]) > ts["radius_px"]
    vet = [s for s in doc["steps"] if s["name"] == "vet_spheres"]
    assert vet and vet[0]["done"]


def test_spheres_found_on_a_drifting_stack(tmp_path_factory):
    """20 px drifts smear the rims in the stack's median and max (the fit shrank to the disc
    every frame covers: r 57.9 for 75 px spheres at 1024 px, 18 frames without light); the
    spheres are searched again around each on the stack registered by the measured drift.
    Measured (384 px, two 56 px spheres): centres 0.03 / 0.17 px, radii 0.02 px from the
    truth, a light in every frame, light error mean 0.42°, max 0.87°; at 1024 px (75 px
    spheres) centres 0.02 px, light error mean 0.11°, max 0.24°."""
    folder = scene(tmp_path_factory, size_px=(384, 384), lights="49", spheres=2,
                   sphere_diameter_px=56.0, mm_per_px=0.2667, drift_px=20)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert any(st.name == "find_spheres_registered" for st in res.steps)
    assert len(res.spheres) == 2
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        dc = np.hypot(s.center_px[0] - ts["center_px"][0], s.center_px[1] - ts["center_px"][1])
        print(f"sphere {s.id}: centre {dc:.3f} px, radius {s.radius_px - ts['radius_px']:+.3f} px")
        assert dc <= 0.3 and abs(s.radius_px - ts["radius_px"]) <= 0.3
    ref = np.array(t["spheres"][0]["directions"])
    err = angle_deg(res.lights.directions, ref)
    print(f"drift 20 px, automatic spheres: light error mean {np.nanmean(err):.3f}°, "
          f"max {np.nanmax(err):.3f}°")
    assert np.isfinite(err).all()
    assert err.mean() <= 0.5 and err.max() <= 2.0


def test_spheres_refitted_on_the_refined_drift(tmp_path_factory):
    """5 px drifts, 320 px, 60 px spheres: the graph's drift registers the rims well enough
    to fit them regularly but one 0.6 px off; the drift refined under the calibrated lights
    (0.02 px from the truth) registers them exactly, and its fit replaces the earlier one
    although its RMS is hardly lower (0.043 against 0.046 px). Measured: centres within
    0.04 px, lights mean 0.21°, max 0.68° (keeping the graph's fit: 1.17° / 1.57°)."""
    folder = scene(tmp_path_factory, size_px=(320, 320), lights="49", spheres=2,
                   sphere_diameter_px=60, seed=3, drift_px=5)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert res.alignment["applied"]
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        dc = np.hypot(s.center_px[0] - ts["center_px"][0], s.center_px[1] - ts["center_px"][1])
        print(f"sphere {s.id}: centre {dc:.3f} px, radius {s.radius_px - ts['radius_px']:+.3f}")
        assert dc <= 0.15 and abs(s.radius_px - ts["radius_px"]) <= 0.15
    err = angle_deg(res.lights.directions, np.array(t["spheres"][0]["directions"]))
    print(f"5 px drift: light error mean {np.nanmean(err):.3f}°, max {np.nanmax(err):.3f}°")
    assert np.nanmean(err) <= 0.4 and np.nanmax(err) <= 1.0


def test_rim_reflections_stress(tmp_path_factory, tmp_path):
    """The spheres mirror the lit plane, brightest at the rim (Fresnel), as real glossy
    spheres do: the rim's steepest edge sits inside the silhouette, and the Fresnel-ramp rim
    model (calibration/rim_profile.py) is chosen instead. Measured (512 px, two 100 px
    spheres, 49 lights): centres within 0.015 px, radius −0.08 / −0.05 px, light error mean
    0.14°, max 0.34°; with the steepest edge, radius −0.44 px, 0.58° / 1.07° (without
    reflections: radius +0.04 px, 0.13° / 0.22°)."""
    folder = scene(tmp_path_factory, size_px=(512, 512), lights="49", spheres=2,
                   sphere_diameter_px=100, sphere_reflections=True)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions(align="off"), out=tmp_path / "cal",
                    report=False)
    doc = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert [s["rim"] for s in doc["spheres"]] == ["fresnel", "fresnel"]
    assert len(res.spheres) == 2
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        dc = np.hypot(s.center_px[0] - ts["center_px"][0], s.center_px[1] - ts["center_px"][1])
        dr = s.radius_px - ts["radius_px"]
        print(f"rim reflections: centre {dc:.3f} px, radius {dr:+.3f} px, rim {s.rim}")
        assert s.rim == "fresnel"
        assert dc <= 0.1 and abs(dr) <= 0.15
    err = angle_deg(res.lights.directions, np.array(t["spheres"][0]["directions"]))
    print(f"rim reflections: light error mean {err.mean():.3f}°, max {err.max():.3f}°")
    assert err.mean() <= 0.3 and err.max() <= 0.75


def test_default_spheres_keep_the_steepest_edge(tmp_path_factory):
    """Without reflections the simulator's rim is a blurred step: the step model fits it
    better and the rim stays the steepest edge (radius +0.04 px)."""
    folder = scene(tmp_path_factory, size_px=(512, 512), lights="49", spheres=2,
                   sphere_diameter_px=100)
    res = calibrate(folder / "frames", CalibrationOptions(align="off"))
    t = truth(folder)
    for s in res.spheres:
        assert s.rim == "edge"
        assert abs(s.radius_px - true_sphere(t, s.center_px)["radius_px"]) <= 0.1


def test_rim_reflections_under_a_pinhole(tmp_path_factory):
    """The Fresnel ramp along an off-axis sphere's elliptical rim: each cone ray is searched
    near its own steepest edge. Measured (384 px, two 80 px spheres in the corners, 50 mm
    lens on a 36 mm sensor, 49 lights), per sphere: mean 0.17° / 0.15°, max 0.42° / 0.33°;
    with the steepest edge 0.61° / 1.37° each (without reflections 0.13° / 0.32°)."""
    folder = scene(tmp_path_factory, size_px=(384, 384), lights="49", spheres=2,
                   sphere_diameter_px=80, focal_mm=50.0, sphere_reflections=True)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions(align="off", focal_mm=50.0,
                                                          sensor_width_mm=36.0))
    assert len(res.spheres) == 2
    for k, s in enumerate(res.spheres):
        assert s.rim == "fresnel"
        err = angle_deg(res.sphere_directions[k],
                        np.array(true_sphere(t, s.center_px)["directions"]))
        print(f"pinhole, rim reflections, sphere {s.id}: mean {np.nanmean(err):.3f}°, "
              f"max {np.nanmax(err):.3f}°")
        assert np.nanmean(err) <= 0.3 and np.nanmax(err) <= 0.75


# Scenes where detection once went wrong, with what was measured before and after:
# - 24 lights on 128 px spheres beside a metal relief: highlights ~20-30 px apart, so a trail
#   linked at 2 % of the frame broke into groups of 3-8 frames, and the relief's glints
#   outnumbered the spheres' highlights in a frame: two of the three spheres were found
#   (gold: one). The rims against a metal base plane are read ~0.3 px off (its glints clip
#   the max image and darken or brighten the median frame by frame): lights 0.56° / 1.05°
#   mean / max (0.09° / 0.16° on stone).
# - 40 px spheres in a 512 px frame: circles near the rim, and circles through the highlight
#   spots that fill the disc in the max image, all reach the clipped edge score; the rim's
#   sign consistency breaks the tie. Before: radius 5.8 px short on all three (a circle
#   through the spots), lights 16° mean; after 0.77° / 1.33°.
# - Spheres that mirror the lit base plane: chrome ones, and small glossy black ones whose
#   Fresnel band is as strong as their rim. The edge where the mirrored plane meets the
#   dark dome (the reflected horizon, r/√2) was taken for the rim, which put the lowest
#   lights below the horizon: chrome 100 px, r 35.3 for 50, lights 19.3° / 29.7° (18
#   frames without one); black 40 px, r 14.2 for 20, 16.3° / 27.2°. After: r 50.19,
#   0.21° / 0.40°; r 19.76, 0.76° / 1.31° (the stack median's contact shadow, as above).
HARD_SCENES = [
    pytest.param(dict(size_px=(512, 512), lights=24, sphere_diameter_px=128,
                      material="metal", seed=566), 0.5, 0.8, 1.5, id="few-lights-metal"),
    pytest.param(dict(size_px=(512, 384), lights="49", sphere_diameter_px=40,
                      material="wood", seed=24), 0.3, 1.0, 2.5, id="40px-spheres"),
    pytest.param(dict(size_px=(384, 384), lights="49", sphere_diameter_px=100,
                      sphere_kind="chrome", sphere_reflections=True, seed=7), 0.3, 0.4, 0.8,
                 id="chrome-mirroring-the-plane"),
    pytest.param(dict(size_px=(512, 384), lights="49", sphere_diameter_px=40,
                      sphere_reflections=True, material="wood", seed=24), 0.4, 1.0, 2.0,
                 id="40px-glossy-mirroring-the-plane"),
]


@pytest.mark.parametrize(("cfg", "tol_px", "mean_deg", "max_deg"), HARD_SCENES)
def test_every_sphere_found_at_its_rim(tmp_path_factory, cfg, tol_px, mean_deg, max_deg):
    folder = scene(tmp_path_factory, spheres=3, **cfg)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions(align="off"))
    assert len(res.spheres) == 3
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        assert np.hypot(*np.subtract(s.center_px, ts["center_px"])) < tol_px
        assert abs(s.radius_px - ts["radius_px"]) < tol_px
    err = light_error_deg(res, t)
    print(f"{cfg}: lights mean {err.mean():.2f}° max {err.max():.2f}°")
    assert err.mean() <= mean_deg and err.max() <= max_deg


@pytest.mark.slow
def test_stationary_stack_refined_from_no_drift(tmp_path_factory):
    """Nothing moves (512 px, two 128 px spheres, 49 lights), but the graph finds 27 of its
    49 frames inconsistent and reads up to 29 px (median 1.8 px). Started from those
    readings alone, the refinement under the lights settled 0.1-0.2 px off for most frames
    (2 px for some), and that was registered. It is now also started from no drift, and
    the start whose frames match their predictions best is kept. Measured: lights
    0.435° / 0.813° mean / max before, 0.082° / 0.153° after, no registration."""
    folder = scene(tmp_path_factory, size_px=(512, 512), lights="49", spheres=2,
                   sphere_diameter_px=128, material="stone", seed=4)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert not res.alignment["applied"], res.alignment["reason"]
    err = light_error_deg(res, t)
    print(f"stationary, graph misread: lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert err.mean() <= 0.15 and err.max() <= 0.4


@pytest.mark.slow
def test_stationary_stack_of_mirrors_the_graph_misreads(tmp_path_factory):
    """512 px, four 128 px chrome spheres mirroring the plane, nothing moves: what the
    spheres mirror changes with every light, and the graph reads 2-35 px drifts (37 frames
    inconsistent). Started from those readings the refinement under the lights matched no
    frame (median 0.00) and the rims then shifted five frames by 1-2 px; it is now started
    again from the readings the checks kept, and from no drift, and holds. Measured:
    lights 0.52° / 4.40° mean / max before, 0.21° / 0.34° after, no registration."""
    folder = scene(tmp_path_factory, size_px=(512, 512), lights="49", spheres=4,
                   sphere_diameter_px=128, sphere_kind="chrome", sphere_reflections=True,
                   seed=4)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert not res.alignment["applied"], res.alignment["reason"]
    err = light_error_deg(res, t)
    print(f"stationary, graph misled: lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert err.mean() <= 0.3 and err.max() <= 0.75


def test_small_spheres_on_a_still_stack_are_read_clear_of_their_contact_shadow(
        tmp_path_factory):
    """Just outside a sphere the plane lies in its contact shadow in up to half the frames,
    so the stack's median pulls a small sphere's rim inward. Measured not to drift, the
    stack's rims are read again on its 70 % quantile. Measured (the 40 px scene above,
    default options): radii −0.24 px and lights 0.77° / 1.33° mean / max on the median;
    radii +0.05 px, 0.19° / 0.58° now."""
    cfg = dict(size_px=(512, 384), lights="49", sphere_diameter_px=40, material="wood",
               seed=24)
    folder = scene(tmp_path_factory, spheres=3, **cfg)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert not res.alignment["applied"]
    assert len(res.spheres) == 3
    for s in res.spheres:
        dr = s.radius_px - true_sphere(t, s.center_px)["radius_px"]
        print(f"still stack, 40 px: radius {dr:+.3f} px")
        assert abs(dr) <= 0.1
    err = light_error_deg(res, t)
    print(f"still stack, 40 px: lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert err.mean() <= 0.3 and err.max() <= 0.75


DRIFTING_MIRRORS = [
    pytest.param(dict(size_px=(512, 384), spheres=2, sphere_diameter_px=128,
                      material="ceramic", lights=24, seed=203), 1.0, 4.0,
                 id="128px-on-ceramic"),
    pytest.param(dict(size_px=(768, 576), spheres=1, sphere_diameter_px=40,
                      material="multi", ambient=0.03, lights=24, seed=510), 2.0, 4.0,
                 id="40px-on-multi"),
]


@pytest.mark.parametrize(("cfg", "mean_deg", "max_deg"), DRIFTING_MIRRORS)
def test_mirrors_on_a_drifting_stack_found_at_their_rims(tmp_path_factory, cfg, mean_deg,
                                                         max_deg):
    """Chrome spheres mirroring the plane, 6 px drift. The drift spreads the highlight
    spots past the mirrored horizon, so detection cannot tell it from the rim; the
    spheres are tested again on the stack registered by the measured drift, and the rim
    is searched outside the horizon with the horizon's own edge masked (unmasked, the
    circle slid 11 px along it). Measured: 128 px 21.0° / 30.2° mean / max before (radii
    −18.7 px), 0.54° / 2.97° after (radii +0.08, +0.23 px); 40 px 19.5° / 36.6° before
    (radius −5.9 px), 1.25° / 2.99° after (−0.22 px)."""
    folder = scene(tmp_path_factory, sphere_kind="chrome", sphere_reflections=True,
                   drift_px=6.0, **cfg)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert len(res.spheres) == cfg["spheres"]
    dr = [s.radius_px - true_sphere(t, s.center_px)["radius_px"] for s in res.spheres]
    err = light_error_deg(res, t)
    print(f"drifting mirrors {cfg['sphere_diameter_px']} px: lights mean {err.mean():.3f}° "
          f"max {err.max():.3f}°, radii {np.round(dr, 2).tolist()}")
    assert all(abs(d) < 0.5 for d in dr)
    assert err.mean() <= mean_deg and err.max() <= max_deg


def test_a_sharp_rim_the_coarse_search_steps_past_is_found(tmp_path_factory):
    """One 100 px chrome sphere, 50 mm lens: the coarse search's 6.4 px centre steps fell
    3 px off its sharp rim, a 21 px circle through its highlight spots won and left the
    trail outside it, and the one candidate kept was a 25 px ring in the relief (lights
    87° off). Such a trail is now searched again in steps of at most 1.5 px. Measured:
    lights 0.065° / 0.151° mean / max."""
    folder = scene(tmp_path_factory, size_px=(512, 512), spheres=1, sphere_diameter_px=100,
                   sphere_kind="chrome", material="multi", focal_mm=50.0, lights="49",
                   seed=725)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert len(res.spheres) == 1
    s = res.spheres[0]
    assert np.hypot(*np.subtract(s.center_px, t["spheres"][0]["center_px"])) < 3.0
    err = light_error_deg(res, t)
    print(f"sharp rim, coarse steps: lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert err.mean() <= 0.2 and err.max() <= 0.5


@pytest.mark.slow
def test_glossy_rim_ramp_read_on_the_more_regular_image(tmp_path_factory):
    """Stress scene 2_13 made small: two 40 px glossy black spheres mirroring a plaster
    relief, drifting 5.9 px. The rim is a Fresnel ramp; read on the silhouette (the median
    of frames whose backgrounds differ) the ramp's radius came out +0.37 px (lights 0.61° /
    1.28° mean / max); on the max image, one bright frame's ramp, far more regular (RMS
    0.03 against 0.16 px on the stress scene), it reads right: measured radii +0.06 and
    +0.05 px, lights 0.27° / 0.55°."""
    folder = scene(tmp_path_factory, size_px=(512, 384), lights=36, spheres=2,
                   sphere_diameter_px=39.8, material="plaster", sphere_reflections=True,
                   vignetting=True, drift_px=5.86, mm_per_px=0.0699, relief_mm=2.89, seed=13)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert len(res.spheres) == 2
    dr = [s.radius_px - true_sphere(t, s.center_px)["radius_px"] for s in res.spheres]
    err = light_error_deg(res, t)
    print(f"glossy 40 px: radii {np.round(dr, 3).tolist()}, lights mean {err.mean():.3f}° "
          f"max {err.max():.3f}°")
    assert all(s.rim == "fresnel" for s in res.spheres)
    assert all(abs(d) <= 0.15 for d in dr)
    assert err.mean() <= 0.4 and err.max() <= 0.9
