"""Calibration against the simulator's truth (issue 11, "What must hold").

The acceptance scenes (1024 px frames, 49 lights, 150 px spheres) are ``slow``; the default
suite runs the same checks on smaller scenes with the same tolerances.
"""

from __future__ import annotations

import numpy as np
import pytest
from _scenes import angle_deg, scene, true_directions, true_sphere, truth

from calibration.entry import CalibrationOptions, calibrate
from rtiacq.core.lightfield import read_lightfield


def _check_directional(folder, tmp_path, *, mean_deg=0.3, max_deg=1.0):
    t = truth(folder)
    res = calibrate(folder, CalibrationOptions(), out=tmp_path / "cal")
    assert len(res.spheres) == len(t["spheres"])
    for s in res.spheres:
        ts = true_sphere(t, s.center_px)
        assert np.hypot(s.center_px[0] - ts["center_px"][0],
                        s.center_px[1] - ts["center_px"][1]) < 0.2
        assert abs(s.radius_px - ts["radius_px"]) < 0.2
    true = true_directions(t)
    err = angle_deg(res.lights.directions, true)
    print(f"directional: mean {err.mean():.3f}°, max {err.max():.3f}° over {len(err)} lights")
    assert np.isfinite(err).all()
    assert err.mean() <= mean_deg and err.max() <= max_deg
    # the reported uncertainty is of the size of the actual error
    ratio = float(np.median(err / res.lights.uncertainty_deg))
    assert 0.2 <= ratio <= 2.0, ratio
    assert res.model.chosen == "directional"
    assert "agree" in res.model.reason
    # no drift in the scene (all true drifts 0 ≤ 0.1 px): nothing is registered
    assert max(np.abs(t["drift_px"]).max(), 0) <= 0.1
    assert not res.alignment["applied"], res.alignment["reason"]
    assert res.alignment["measured_drift_px"] is not None
    lf = read_lightfield(tmp_path / "cal" / "lightfield.npz")
    assert lf.is_constant()
    return res


def _check_near(folder, tmp_path, *, pos_rms=2.0, pos_max=4.0, lf_rms=0.3, lf_max=0.75):
    t = truth(folder)
    res = calibrate(folder, CalibrationOptions(), out=tmp_path / "cal")
    assert res.model.chosen == "near"
    assert "lights are near" in res.model.reason
    mm = t["mm_per_px"]
    radius = t["lights"]["radius_mm"]
    true_pos = np.array([led["position_mm"] for led in t["lights"]["leds"]])
    e = np.linalg.norm(res.positions.positions_px * mm - true_pos, axis=1) / radius * 100
    rms = float(np.sqrt(np.mean(e ** 2)))
    tl = read_lightfield(folder / "truth" / "lightfield.npz")
    lf = read_lightfield(tmp_path / "cal" / "lightfield.npz")
    np.testing.assert_allclose(lf.grid_u, tl.grid_u)
    a = angle_deg(lf.directions, tl.directions)
    a_rms = float(np.sqrt(np.mean(a ** 2)))
    print(f"near: positions RMS {rms:.2f} % max {e.max():.2f} % of R; light field RMS "
          f"{a_rms:.3f}° max {a.max():.3f}°")
    assert rms <= pos_rms and e.max() <= pos_max
    assert a_rms <= lf_rms and a.max() <= lf_max
    # the near light field carries 1/d²: normalised to median 1 at the centre, larger nearer
    c = lf.intensity.shape[1] // 2
    assert abs(np.median(lf.intensity[:, c, c]) - 1.0) < 1e-3
    return res


# ---------------------------------------------------------------- default (smaller) scenes

@pytest.fixture(scope="module")
def small_directional(tmp_path_factory):
    return scene(tmp_path_factory, size_px=(512, 512), lights=25, spheres=2,
                 sphere_diameter_px=150.0)


@pytest.fixture(scope="module")
def small_near(tmp_path_factory):
    return scene(tmp_path_factory, size_px=(768, 768), lights=25, spheres=4,
                 sphere_diameter_px=150.0, near_radius=3.0)


def test_directional_small(small_directional, tmp_path):
    _check_directional(small_directional, tmp_path)


def test_near_small(small_near, tmp_path):
    res = _check_near(small_near, tmp_path)
    # with the dome radius the positions are written in mm, on the truth's scale
    t = truth(small_near)
    scaled = calibrate(small_near, CalibrationOptions(
        align="off", dome_radius_mm=t["lights"]["radius_mm"]), out=tmp_path / "mm")
    assert scaled.mm_per_px is not None
    assert abs(scaled.mm_per_px / t["mm_per_px"] - 1.0) < 0.03
    import json

    doc = json.loads((tmp_path / "mm" / "calibration.json").read_text())
    assert "position_mm" in doc["positions"][0]
    assert res.positions is not None


def test_over_the_memory_budget_the_same_lights(small_directional):
    """A stack whose full-resolution gray exceeds the memory budget is memory-mapped on a
    temporary file and calibrates to the same lights, bit for bit."""
    kw = dict(align="off")
    ram = calibrate(small_directional, CalibrationOptions(**kw))
    disk = calibrate(small_directional, CalibrationOptions(memory_budget_mb=0, **kw))
    decode = next(s for s in disk.steps if s.name == "decode")
    assert "memory-mapped" in decode.reason
    assert "memory-mapped" not in next(s for s in ram.steps if s.name == "decode").reason
    assert np.array_equal(disk.lights.directions, ram.lights.directions)


def test_chrome_spheres_small(tmp_path_factory, tmp_path):
    folder = scene(tmp_path_factory, size_px=(512, 512), lights=25, spheres=2,
                   sphere_diameter_px=150.0, sphere_kind="chrome")
    _check_directional(folder, tmp_path)


def test_manual_spheres_override(small_directional, tmp_path):
    import json

    t = truth(small_directional)
    f = tmp_path / "spheres.json"
    f.write_text(json.dumps({"format_version": "1.0", "spheres": [
        {"center_px": s["center_px"], "radius_px": s["radius_px"], "kind": "black"}
        for s in t["spheres"]]}))
    from calibration.given import read_spheres

    res = calibrate(small_directional, CalibrationOptions(spheres=read_spheres(f)))
    assert [s.source for s in res.spheres] == ["file", "file"]
    assert any(st.name == "find_spheres" and not st.done and "given" in st.reason
               for st in res.steps)
    true = true_directions(t)
    assert angle_deg(res.lights.directions, true).mean() <= 0.3


def test_a_calibration_json_serves_as_spheres_file(tmp_path):
    """``--spheres`` takes an earlier calibration.json: centres, radii and how each rim
    was read; a rim that is neither edge nor fresnel is refused with its sphere named."""
    import json

    from calibration.given import read_spheres
    from rtiacq.core.errors import FormatError

    f = tmp_path / "calibration.json"
    f.write_text(json.dumps({"spheres": [
        {"id": 1, "center_px": [60.5, 70.25], "radius_px": 40.0, "kind": "black",
         "fit_rms_px": 0.05, "source": "auto", "rim": "fresnel"},
        {"id": 2, "center_px": [300.0, 310.0], "radius_px": 41.0, "kind": "chrome"}]}))
    a, b = read_spheres(f)
    assert (a.center_px, a.radius_px, a.rim, a.source) == ((60.5, 70.25), 40.0, "fresnel",
                                                           "file")
    assert (b.kind, b.rim) == ("chrome", "edge")
    f.write_text(json.dumps({"spheres": [{"center_px": [1, 2], "radius_px": 9, "rim": "x"}]}))
    with pytest.raises(FormatError, match="sphere 1: rim must be edge or fresnel"):
        read_spheres(f)


def test_affine_model_on_request(small_near):
    res = calibrate(small_near, CalibrationOptions(light_model="affine", align="off"))
    assert res.model.chosen == "affine" and "asked" in res.model.reason
    assert not res.lightfield.is_constant()
    tl = read_lightfield(small_near / "truth" / "lightfield.npz")
    a = angle_deg(res.lightfield.directions, tl.directions)
    rms = float(np.sqrt(np.mean(a ** 2)))
    const = np.broadcast_to(res.lights.directions[:, None, None, :], tl.directions.shape)
    c = angle_deg(const, tl.directions)
    c_rms = float(np.sqrt(np.mean(c ** 2)))
    print(f"affine: light field RMS {rms:.3f}° (one direction per frame: {c_rms:.3f}°)")
    # a plane through four spheres only approximates a near light's field, but it must be
    # far better than one direction per frame
    assert rms <= 0.5 * c_rms


# ---------------------------------------------------------------- acceptance scenes

@pytest.mark.slow
def test_acceptance_directional_49_lights_two_spheres(tmp_path_factory, tmp_path):
    folder = scene(tmp_path_factory, size_px=(1024, 1024), lights="49", spheres=2,
                   sphere_diameter_px=150.0)
    _check_directional(folder, tmp_path)


@pytest.mark.slow
def test_acceptance_near_dome_four_spheres(tmp_path_factory, tmp_path):
    folder = scene(tmp_path_factory, size_px=(1024, 1024), lights="49", spheres=4,
                   sphere_diameter_px=150.0, near_radius=3.0)
    _check_near(folder, tmp_path)


@pytest.mark.slow
def test_near_dome_with_rim_reflections(tmp_path_factory, tmp_path):
    """The near-dome acceptance scene with the spheres mirroring the lit plane: every rim is
    read as a Fresnel ramp and the acceptance figures hold. Measured: positions RMS 0.60 %,
    max 0.83 % of R; light field RMS 0.056°, max 0.119°; per-sphere directions 0.08° mean,
    0.23° max. With the steepest edge (radii −0.44 px): positions 0.84 % / 1.32 %, light
    field 0.45° / 0.85°, beyond the 0.3° / 0.75° acceptance."""
    folder = scene(tmp_path_factory, size_px=(1024, 1024), lights="49", spheres=4,
                   sphere_diameter_px=150.0, near_radius=3.0, sphere_reflections=True)
    res = _check_near(folder, tmp_path)
    assert [s.rim for s in res.spheres] == ["fresnel"] * 4


@pytest.mark.slow
def test_flat_field_from_white_regions_is_wired_in(tmp_path_factory):
    """Near dome, vignetting, ±15 % LED gains, white patches given as --white-region: the
    flat-field fit (calibration.flatfield, tested with its own module) replaces the
    geometric intensity, normalised as INTERFACES.md §3 says."""
    folder = scene(tmp_path_factory, size_px=(768, 768), lights=25, spheres=4,
                   sphere_diameter_px=150.0, near_radius=3.0, white="patches",
                   vignetting=True, led_spread_pct=15.0)
    t = truth(folder)
    rects = tuple(tuple(w["rect_px"]) for w in t["white"])
    plain = calibrate(folder, CalibrationOptions(align="off"))
    res = calibrate(folder, CalibrationOptions(white_regions=rects, align="off"))
    step = next(s for s in res.steps if s.name == "flat_field")
    assert step.done and "4 white region(s)" in step.reason
    assert not next(s for s in plain.steps if s.name == "flat_field").done
    k = res.lightfield.intensity
    c = k.shape[1] // 2
    assert abs(np.median(k[:, c, c]) - 1.0) < 1e-3
    # the white patches see the ±15 % LED gains that geometry alone cannot know
    gain_spread = np.std(np.log(k[:, c, c]))
    geom_spread = np.std(np.log(plain.lightfield.intensity[:, c, c]))
    print(f"log-intensity spread at the centre: {gain_spread:.3f} with white, "
          f"{geom_spread:.3f} from geometry alone")
    assert gain_spread > geom_spread + 0.02


@pytest.mark.slow
def test_white_auto_finds_the_patches(tmp_path_factory):
    folder = scene(tmp_path_factory, size_px=(768, 768), lights=25, spheres=4,
                   sphere_diameter_px=150.0, near_radius=3.0, white="patches",
                   vignetting=True, led_spread_pct=15.0)
    pytest.importorskip("calibration.white")
    t = truth(folder)
    res = calibrate(folder, CalibrationOptions(white="auto", align="off"))
    found = res.intensity["flat_field"]["regions_px"]
    assert len(found) == len(t["white"])
    for w in t["white"]:
        u0, v0, rw, rh = w["rect_px"]
        best = min(found, key=lambda r: abs(r[0] - u0) + abs(r[1] - v0))
        assert abs(best[0] - u0) <= 2 and abs(best[1] - v0) <= 2
        assert abs(best[2] - rw) <= 4 and abs(best[3] - rh) <= 4


def test_wide_lens_corner_spheres_follow_the_elongated_rim(tmp_path_factory):
    """24 mm on a 36 mm sensor (74° field), 80 px spheres in the corners of 384 px: the rim
    is an ellipse 1.4× longer than wide, reaching past the first ±30 % search from the
    circle's centre; the cone is refitted near the rim each cone predicts until it settles
    (axis within 0.1 px, half-angle 8.62° as the truth), and the highlights are searched
    inside the cone's outline, not the circle's disc. Measured per sphere: mean 0.23°,
    max 0.57° / 0.58° (0.22° at ≥ 20° elevation). Before: 22.8° / 23.9° mean; with the
    cone but the circle's disc, 0.66° / 0.56° mean, the far side's 10° lights up to 6° off
    or not found. The report draws the cone's outline, on the true rim within 0.5 px."""
    from calibration.silhouette import SphereCone, rim_radii_on_rays

    folder = scene(tmp_path_factory, size_px=(384, 384), lights="49", spheres=2,
                   sphere_diameter_px=80, focal_mm=24.0)
    t = truth(folder)
    res = calibrate(folder / "frames", CalibrationOptions(align="off", focal_mm=24.0,
                                                          sensor_width_mm=36.0))
    assert len(res.spheres) == 2
    for k, s in enumerate(res.spheres):
        err = angle_deg(res.sphere_directions[k],
                        np.array(true_sphere(t, s.center_px)["directions"]))
        print(f"24 mm, sphere {s.id}: mean {np.mean(err):.3f}°, max {np.max(err):.3f}°")
        assert np.isfinite(err).all()
        assert np.mean(err) <= 0.3 and np.max(err) <= 1.0
        # the report draws the cone's outline: on the true rim to a fraction of a pixel
        ts = true_sphere(t, s.center_px)
        centre_mm = np.array(ts["center_mm"])
        eye = np.array([0.0, 0.0, t["camera"]["distance_mm"]])
        true_cone = SphereCone(tuple(ts["center_px"]), float(np.arcsin(
            centre_mm[2] / np.linalg.norm(centre_mm - eye))), 0.0)
        outline = res.overlays[s.id][2]
        d = outline - np.asarray(s.center_px)
        ang = np.arctan2(d[:, 1], d[:, 0])
        want = rim_radii_on_rays(true_cone, s.center_px, ang, (384, 384),
                                 t["camera"]["focal_px"], 200.0)
        gap = np.hypot(d[:, 0], d[:, 1]) - want
        print(f"24 mm, sphere {s.id}: outline against the true rim max {np.abs(gap).max():.3f} px")
        assert np.abs(gap).max() <= 0.5


@pytest.mark.parametrize("focal_mm, mean_deg, max_deg", [(100.0, 0.3, 1.0), (50.0, 0.3, 1.0), (35.0, 0.3, 1.0)])
def test_perspective_from_exif(tmp_path_factory, tmp_path, focal_mm, mean_deg, max_deg):
    """Frames whose EXIF gives the focal length and focal-plane resolution (the simulator
    writes them, as a camera does) get the pinhole reflection without any option, each
    sphere placed by the cone fitted to its rim rays (off axis the rim is an ellipse: a
    circle reads the sphere's direction and size wrong).
    384 px, two 80 px spheres in the corners, 49 directional lights, 36 mm sensor.
    Measured per sphere, mean / max: 100 mm (20° field): 0.12° / 0.28° (circle: 0.23° /
    0.80°; orthographic ``--focal 0``: 8.1° / 12.9°); 50 mm (40° field): 0.13° / 0.32°
    (circle: 5.0° / 14°; with a search disc not widened off axis 0.47° / 5.2°, the 10°
    lights' highlights on the far side clipped by ~1 px); 35 mm (54° field): 0.13° / 0.35°."""
    folder = scene(tmp_path_factory, size_px=(384, 384), lights="49", spheres=2,
                   sphere_diameter_px=80, focal_mm=focal_mm)
    shots = folder / "frames"
    t = truth(folder)
    errs = {}
    for label, focal in (("exif", None), ("orthographic", 0)):
        res = calibrate(shots, CalibrationOptions(align="off", focal_mm=focal))
        step = next(s for s in res.steps if s.name == "perspective")
        assert step.done == (focal is None) and ("EXIF" in step.reason) == (focal is None)
        errs[label] = [angle_deg(res.sphere_directions[k],
                                 np.array(true_sphere(t, s.center_px)["directions"]))
                       for k, s in enumerate(res.spheres)]
    for label, e in errs.items():
        print(f"{focal_mm:g} mm lens, {label}: " + ", ".join(
            f"mean {np.nanmean(x):.2f}° max {np.nanmax(x):.2f}°" for x in e))
    assert all(np.nanmean(x) <= mean_deg and np.nanmax(x) <= max_deg for x in errs["exif"])
    assert all(np.nanmean(x) >= 5.0 for x in errs["orthographic"])
