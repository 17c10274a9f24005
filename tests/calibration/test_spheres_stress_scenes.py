"""Scenes of the stress benchmark (``python -m rtiacq.bench stress``, seed 2) that calibration
once failed, each with its figures before and after the change that fixed it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _scenes import angle_deg, light_error_deg, scene, true_directions, true_sphere, truth

from calibration.entry import CalibrationOptions, calibrate


def _light_errors(tmp_path_factory, *, centre_px: float, radius_px: float,
                  model: str | None = None, **cfg):
    """Calibrate the scene ``cfg``; check that every sphere was found within ``centre_px``
    and ``radius_px`` of the truth and nothing else (and the light ``model``, if given);
    the fused lights' errors (deg)."""
    folder = scene(tmp_path_factory, **cfg)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert model is None or res.model.chosen == model, res.model.reason
    assert len(res.spheres) == cfg["spheres"]
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        assert np.hypot(*np.subtract(s.center_px, ts["center_px"])) < centre_px
        assert abs(s.radius_px - ts["radius_px"]) < radius_px
    return light_error_deg(res, t)


def test_spheres_on_a_gilded_relief(tmp_path_factory):
    """Stress scene 2_33: two 61.5 px black spheres on a gold relief, whose frames show a
    median of 369 glints; the spheres' highlights were not among the 16 largest spots kept
    and no sphere was found. Found from trails of lone spots, and none of the relief's
    ringed patches taken: fused lights 0.66° / 1.41° mean / max, radii −0.29 px. The gold
    beside the spheres clips in 4 of the 48 frames, which dominated the silhouette (the
    linear mean here) and pulled the rims inward; read without them (unclipped
    silhouette): measured fused lights 0.16° / 0.35°."""
    err = _light_errors(tmp_path_factory, centre_px=0.2, radius_px=0.15, size_px=(640, 640),
                        lights=48, spheres=2, sphere_diameter_px=61.5, material="gold",
                        mm_per_px=0.0328, relief_mm=3.15, seed=33)
    print(f"gilded relief: lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert err.mean() <= 0.3 and err.max() <= 0.6


def test_chrome_spheres_off_axis_under_a_pinhole(tmp_path_factory):
    """Stress scene 2_6: four 52 px chrome spheres mirroring a wood relief, 85 mm lens, at
    the frame's corners (17° off axis). Each was taken at its mirrored horizon (radius 19.3
    for 25.8 px) and the search outside it ran along the horizon's edge: lights 23.3° /
    43.3° mean / max per sphere. With the rim where the camera model puts it outside the
    horizon: measured 1.06° / 2.37° per sphere, fused 0.45° / 0.89°; the rims are faint
    against the plane they mirror, and their fits come out 1.1–1.5 px large. Those fits
    make the spheres disagree by 2.1° (4.2× their spread), which took the lights for near;
    their rays miss each other by as much (2.1° at the point nearest them), so they are
    directional, as they are."""
    err = _light_errors(tmp_path_factory, centre_px=1.0, radius_px=2.0, model="directional",
                        size_px=(640, 640),
                        lights=36, spheres=4, sphere_diameter_px=52.4, sphere_kind="chrome",
                        material="wood", vignetting=True, focal_mm=85.0, led_spread_pct=10.0,
                        ambient=0.02, mm_per_px=0.1719, relief_mm=3.72, seed=6,
                        sphere_reflections=True)
    print(f"chrome off axis: lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert err.mean() <= 0.8 and err.max() <= 1.5


def test_drifting_spheres_refitted_where_the_registered_rim_is_steeper(tmp_path_factory):
    """Stress scene 2_26: two 61.4 px chrome spheres on a multi-material relief, drifting up
    to 5.7 px. Decoded from the JPEGs' luma, the corner sphere's smeared rim on the
    unregistered stack fitted a clean but small circle (r 28.9 px for 30.7, RMS 0.044 px),
    and the fit on the registered stack (r 30.9, RMS 0.053 px) did not replace it, since only
    a markedly lower RMS could: the lights read 5.8° and 2.7° mean per sphere, and near. The
    registered rim is 2.2× steeper, which now replaces it: measured fused 0.28° / 0.58° mean
    / max, directional."""
    folder = scene(tmp_path_factory, size_px=(800, 600), lights=48, sphere_diameter_px=61.4,
                   sphere_kind="chrome", material="multi", vignetting=True, drift_px=5.67,
                   led_spread_pct=10.0, mm_per_px=0.0621, relief_mm=1.52, seed=26)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert len(res.spheres) == 2
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        assert abs(s.radius_px - ts["radius_px"]) < 0.4
    err = light_error_deg(res, t)
    print(f"drifting chrome: lights mean {err.mean():.3f}° max {err.max():.3f}°, "
          f"{res.model.chosen}")
    assert res.model.chosen == "directional"
    assert err.mean() <= 0.5 and err.max() <= 1.0


def test_drift_confirmed_by_rims_that_read_it(tmp_path_factory):
    """Stress scene 2_30: three 45 px black spheres at the corners of a ceramic relief, 35 mm
    lens, near lights, drifting up to 3.1 px. The scene is not Lambertian enough for the
    refinement under the lights, so the rims' check decides which of the graph's shifts
    apply. It read them by phase correlation of the spheres' crops, which the cast shadows
    and highlights threw 15–30 px off: 35 good shifts were rejected, and the frames used
    were 1.54 px off (median; lights 8.7° / 93.6° mean / max per sphere). Read from each
    sphere's rim edges, the rims confirm 40 of 40 checked frames: measured 0.16 px median
    off, and 0.13 px once the rim cones are read on the registered stack."""
    folder = scene(tmp_path_factory, size_px=(640, 640), lights="49", spheres=3,
                   sphere_diameter_px=45.0, material="ceramic", near_radius=4.12,
                   vignetting=True, drift_px=3.12, focal_mm=35.0, led_spread_pct=10.0,
                   ambient=0.02, mm_per_px=0.1261, relief_mm=2.1, seed=30)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    al = res.alignment
    assert al["applied"], al["reason"]
    drift = np.asarray(t["drift_px"], np.float64)
    used = -np.asarray(al["warps"], np.float64)[:, :, 2]
    err = np.hypot(*(used - (drift - drift[0])).T)
    print(f"2_30 drift used: median {np.median(err):.3f} px, max {err.max():.3f} px")
    assert np.median(err) <= 0.3


def test_pinhole_cone_read_on_the_registered_stack(tmp_path_factory):
    """Stress scene 2_8: one 35 px black sphere 11 px from a corner of the frame, 35 mm lens
    (31° off axis), drifting up to 5.5 px. Its highlights were right (0.04 px median), but
    its rim cone was fitted on the unregistered stack, whose smeared rim put the cone's axis
    1.6 px off: lights 9.26° / 12.9° mean / max at ≥ 10° elevation. Read on the stack
    registered by the drift in use: 0.83° / 1.76°; with one Fresnel offset for the whole
    rim (see the 2_36 test), measured 0.57° / 1.38°."""
    folder = scene(tmp_path_factory, size_px=(800, 600), lights="49", spheres=1,
                   sphere_diameter_px=35.0, material="plaster", drift_px=5.49, focal_mm=35.0,
                   led_spread_pct=10.0, ambient=0.02, mm_per_px=0.065, relief_mm=1.14,
                   sphere_reflections=True, seed=8)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert len(res.spheres) == 1
    true = true_directions(t)
    err = angle_deg(res.lights.directions, true)[np.degrees(np.arcsin(true[:, 2])) >= 10.0]
    print(f"2_8 corner sphere, 35 mm: lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert err.mean() <= 1.5 and err.max() <= 3.0


def test_rims_read_every_frame_where_the_scene_vouches_for_none(tmp_path_factory):
    """Stress scene 2_16: two 103 px black spheres on a gold relief, drifting up to 2.5 px.
    Gold is not Lambertian enough for the refinement under the lights, and the graph's
    readings were inconsistent in most frames, which stayed unshifted: shifts used 0.41 px
    off (median; 1.36 px max), lights 0.97° / 3.15° mean / max. Once the rims' check says
    the stack drifts, every frame is shifted as its spheres' rims moved: 0.375 px median
    (0.86 px max), lights 0.569° / 1.015°. With the rims read without the frames that clip
    the gold beside them (radii −0.36 → +0.07 px): measured 0.262 px median, lights
    0.308° / 2.095°. The max is frame 2 (75° elevation), one of the three whose gold clips
    beside the rims: its rims read 1.2 px off in both spheres alike (0.76 px before, when
    the too-small radius made up for it)."""
    folder = scene(tmp_path_factory, size_px=(640, 640), lights=36, spheres=2,
                   sphere_diameter_px=102.7, material="gold", drift_px=2.46,
                   mm_per_px=0.1295, relief_mm=2.59, seed=16)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    al = res.alignment
    assert al["applied"] and "every frame shifted as its spheres' rims moved" in al["reason"]
    drift = np.asarray(t["drift_px"], np.float64)
    used = -np.asarray(al["warps"], np.float64)[:, :, 2]
    shift_err = np.hypot(*(used - (drift - drift[0])).T)
    true = true_directions(t)
    err = angle_deg(res.lights.directions, true)[np.degrees(np.arcsin(true[:, 2])) >= 10.0]
    print(f"2_16 drift used: median {np.median(shift_err):.3f} px, max {shift_err.max():.3f} "
          f"px; lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert np.median(shift_err) <= 0.4 and shift_err.max() <= 1.4
    assert err.mean() <= 0.45 and err.max() <= 2.3


def _per_sphere_errors(res, t) -> np.ndarray:
    """(S, N) each found sphere's light errors against the directions it truly sees, over
    the lights at ≥ 10° elevation (as the stress benchmark scores them)."""
    high = true_directions(t)[:, 2] >= np.sin(np.radians(10.0))
    return np.stack([angle_deg(res.sphere_directions[k],
                               np.array(true_sphere(t, s.center_px)["directions"]))[high]
                     for k, s in enumerate(res.spheres)])


def test_chrome_sphere_whose_horizon_holds_a_stray_glint(tmp_path_factory):
    """Stress scene 2_34: four 60 px chrome spheres mirroring a relief under a near dome.
    In one sphere's trail a single frame's only spot is the relief's glint mirrored on the
    ring between horizon and rim (1.18 r out), so its horizon circle (r 20.6 for 30) did not
    count as one; taken for the rim, its lights disagreed with the others' and the vet
    dropped it: 3 of 4 spheres. One such frame is now allowed where the rim found further
    out holds it. Measured: 4 spheres, circles within 0.08 px, lights 0.27–0.45° mean,
    1.06° max per sphere."""
    folder = scene(tmp_path_factory, size_px=(640, 640), lights=48, spheres=4,
                   sphere_diameter_px=60.1, sphere_kind="chrome", material="multi",
                   near_radius=3.12, ambient=0.02, mm_per_px=0.1709, relief_mm=1.75,
                   sphere_reflections=True, seed=34)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert len(res.spheres) == 4
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        assert np.hypot(*np.subtract(s.center_px, ts["center_px"])) < 0.2
        assert abs(s.radius_px - ts["radius_px"]) < 0.15
    err = _per_sphere_errors(res, t)
    print(f"2_34: per-sphere means {np.round(np.nanmean(err, axis=1), 3)}, max "
          f"{np.nanmax(err):.3f}°")
    assert np.nanmean(err, axis=1).max() <= 0.6 and np.nanmax(err) <= 1.5
    assert res.model.chosen == "near"


def test_a_metal_facets_glints_are_not_a_second_sphere(tmp_path_factory, tmp_path):
    """Stress scene 2_22: one 68 px black sphere beside a relief whose dark metal facet
    draws a highlight trail and a circle (r 38.7, RMS 0.39 px). The two candidates' lights
    disagree by 63° and their rays miss each other by 20° (median), so at most one is a
    sphere; the facet's lights explain the relief's shading far worse (Lambertian residual
    5.1 against 0.87 of the sphere's), and it is rejected. Before: both kept, near lights
    triangulated from a glint, the facet's lights 64° off."""
    folder = scene(tmp_path_factory, size_px=(800, 600), lights=48, spheres=1,
                   sphere_diameter_px=67.9, material="multi", near_radius=5.66,
                   mm_per_px=0.0363, relief_mm=1.95, seed=22)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions(), out=tmp_path / "cal",
                    report=False)
    doc = json.loads((tmp_path / "cal" / "calibration.json").read_text())
    assert len(doc["spheres"]) == 1
    assert any("shading" in r["reason"] for r in doc["rejected_candidates"])
    err = _per_sphere_errors(res, t)
    print(f"2_22: lights mean {np.nanmean(err):.3f}° max {np.nanmax(err):.3f}°")
    assert np.nanmean(err) <= 0.3 and np.nanmax(err) <= 0.6


@pytest.mark.slow
def test_glossy_corner_sphere_cone_read_with_one_fresnel_offset(tmp_path_factory):
    """Stress scene 2_36: one 45 px glossy black sphere mirroring a wood relief, 33 px from
    a corner of the frame, 105 mm lens, near lights, drifting 0.8 px. Its rim is a Fresnel
    ramp; read ray by ray, the ramps on the corner's side (which mirror plane far off or past
    the frame's edge) put the cone's axis 0.2 px off and its half-angle 1.5 % large: lights
    1.34° / 2.38° mean / max. With one offset for the whole rim beyond its steepest edge:
    measured 0.29° / 0.70°."""
    folder = scene(tmp_path_factory, size_px=(640, 640), lights=48, spheres=1,
                   sphere_diameter_px=44.7, material="wood", near_radius=5.68, drift_px=0.82,
                   focal_mm=105.0, mm_per_px=0.0512, relief_mm=1.96, sphere_reflections=True,
                   seed=36)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert len(res.spheres) == 1 and res.spheres[0].rim == "fresnel"
    err = _per_sphere_errors(res, t)
    print(f"2_36 glossy corner sphere: lights mean {np.nanmean(err):.3f}° max "
          f"{np.nanmax(err):.3f}°")
    assert np.nanmean(err) <= 0.5 and np.nanmax(err) <= 1.2


@pytest.mark.slow
def test_no_provisional_near_field_from_spheres_whose_rays_miss(tmp_path_factory):
    """Stress scene 2_1: four 125 px chrome spheres on a wood relief, 105 mm lens,
    drifting 4.4 px. The first pass's spheres disagree beyond their spread by a bias of
    their fits, and the drift refinement was given a near field built from them; its
    shifts left one circle 1.6 px off its visible outline: fused lights 0.17° / 2.83°
    mean / max. Their rays do not meet, so the refinement gets no near field either:
    measured circles within 0.05 px, lights 0.11° / 1.12°."""
    from rtiacq.bench.stress import visible_circle_px

    folder = scene(tmp_path_factory, size_px=(640, 640), lights="49", spheres=4,
                   sphere_diameter_px=125.5, sphere_kind="chrome", material="wood",
                   drift_px=4.4, focal_mm=105.0, mm_per_px=0.0324, relief_mm=3.73,
                   vignetting=True, seed=1)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions())
    assert len(res.spheres) == 4 and res.model.chosen == "directional"
    for s in res.spheres:
        seen_c, seen_r = visible_circle_px(true_sphere(t, s.center_px), t)
        assert np.hypot(*np.subtract(s.center_px, seen_c)) < 0.2
        assert abs(s.radius_px - seen_r) < 0.2
    err = light_error_deg(res, t)
    print(f"2_1 chrome drifting: lights mean {err.mean():.3f}° max {err.max():.3f}°")
    assert err.mean() <= 0.2 and err.max() <= 1.6
