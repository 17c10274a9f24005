"""The renderer is physically right where it can be checked exactly (issue 10, item 3).

Each expected value here is recomputed from the truth files and INTERFACES.md §2's formulas,
not from the renderer's code.
"""

from __future__ import annotations

import numpy as np
import pytest

from simulators.scene import SceneConfig, build_scene, render_frame, simulate
from simulators.scene.truth import lightfield_truth, truth_doc


def _pixel_mm(u, v, size_px, mm_per_px):
    w, h = size_px
    return (np.asarray(u) - (w - 1) / 2) * mm_per_px, -(np.asarray(v) - (h - 1) / 2) * mm_per_px


def _expected_k(doc: dict, i: int, pts: np.ndarray, u, v) -> np.ndarray:
    """k_i(p) of INTERFACES.md §2 from truth.json alone."""
    led = doc["lights"]["leds"][i]
    k = np.full(pts.shape[:-1], led["intensity"], np.float64)
    if doc["lights"]["kind"] == "near":
        pos = np.asarray(led["position_mm"])
        d = pos - pts
        dist = np.linalg.norm(d, axis=-1)
        axis = -pos / np.linalg.norm(pos)
        cos_a = -(d / dist[..., None]) @ axis
        m = doc["lights"]["emission"]["exponent"]
        k = k * cos_a ** m * (doc["lights"]["radius_mm"] / dist) ** 2
    if doc["vignetting"]:
        w, h = doc["size_px"]
        r2 = ((u - (w - 1) / 2) ** 2 + (v - (h - 1) / 2) ** 2) / doc["vignetting"]["focal_px"] ** 2
        k = k / (1 + r2) ** 2
    return k


def _expected_dirs(doc: dict, i: int, pts: np.ndarray) -> np.ndarray:
    led = doc["lights"]["leds"][i]
    if doc["lights"]["kind"] == "near":
        d = np.asarray(led["position_mm"]) - pts
        return d / np.linalg.norm(d, axis=-1, keepdims=True)
    return np.broadcast_to(np.asarray(led["direction"]), pts.shape)


@pytest.mark.parametrize("near, vignetting, spread, m", [(None, False, 0.0, 1.0),
                                                         (3.0, True, 10.0, 1.0),
                                                         (1.2, False, 5.0, 2.5)])
def test_lambertian_pixel_equals_irradiance_model(near, vignetting, spread, m):
    cfg = SceneConfig(size_px=(192, 160), lights=6, spheres=2, sphere_diameter_px=30,
                      material="plaster", near_radius=near, vignetting=vignetting,
                      led_spread_pct=spread, noise=False, shadows=False, white="patches",
                      emission_exponent=m)
    scene = build_scene(cfg)
    names = [f"image{i + 1:02d}.jpg" for i in range(scene.n_frames)]
    doc = truth_doc(scene, names)
    h, w = scene.normals.shape[:2]
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    x, y = _pixel_mm(uu, vv, (w, h), cfg.mm_per_px)
    pts = np.stack([x, y, scene.depth_mm.astype(np.float64)], axis=-1)
    # away from the spheres (their rims are blurred by the PSF)
    far = np.ones((h, w), bool)
    for s in doc["spheres"]:
        cu, cv = s["center_px"]
        far &= np.hypot(uu - cu, vv - cv) > s["radius_px"] + 4
    n = scene.normals.astype(np.float64)
    worst = 0.0
    for i in range(scene.n_frames):
        img = render_frame(scene, i).astype(np.float64)
        ldir = _expected_dirs(doc, i, pts)
        k = _expected_k(doc, i, pts, uu, vv)
        rgb = np.asarray(doc["lights"]["leds"][i]["rgb"])
        ndl = np.maximum(np.einsum("...k,...k->...", n, ldir), 0)
        want = (k * ndl)[..., None] * scene.albedo * rgb
        # float32 precision: 1e-5 relative, 1e-6 absolute (values are O(0.1–1))
        err = np.abs(img - want)[far] / (1e-6 + 1e-5 * want[far])
        worst = max(worst, float(err.max()))
    assert worst <= 1.0, f"error {worst:.2f}× the float32 tolerance"


@pytest.mark.parametrize("near, vignetting, m", [(None, True, 1.0), (3.0, True, 1.0),
                                                (1.0, False, 4.0)])
def test_truth_intensity_is_k_on_base_plane_at_grid_nodes(near, vignetting, m):
    cfg = SceneConfig(size_px=(200, 150), lights=9, spheres=0, near_radius=near,
                      vignetting=vignetting, led_spread_pct=20.0, noise=False,
                      emission_exponent=m)
    scene = build_scene(cfg)
    names = [f"image{i + 1:02d}.png" for i in range(scene.n_frames)]
    doc = truth_doc(scene, names)
    lf = lightfield_truth(scene, names)
    assert lf.directions.shape == (9, 17, 17, 3)
    uu, vv = np.meshgrid(lf.grid_u, lf.grid_v)
    assert lf.grid_u[0] == 0 and lf.grid_u[-1] == 199 and lf.grid_v[-1] == 149
    x, y = _pixel_mm(uu, vv, (200, 150), cfg.mm_per_px)
    pts = np.stack([x, y, np.zeros_like(x)], axis=-1)
    for i in range(9):
        k = _expected_k(doc, i, pts, uu, vv)
        np.testing.assert_allclose(lf.intensity[i], k, rtol=2e-6)
        np.testing.assert_allclose(lf.directions[i], _expected_dirs(doc, i, pts), atol=2e-7)
    if near is not None:
        assert np.ptp(lf.intensity[0]) > 0.01  # a real field, not a constant


def test_specular_material_adds_to_lambertian_and_is_bounded():
    base = dict(size_px=(128, 128), lights=5, spheres=0, noise=False, shadows=False)
    lam = build_scene(SceneConfig(material="plaster", **base))
    cer = build_scene(SceneConfig(material="ceramic", **base))
    for i in range(5):
        a = render_frame(lam, i) / lam.albedo.clip(1e-6)
        b = render_frame(cer, i) / cer.albedo.clip(1e-6)
        assert np.all(b >= a - 1e-4)           # the lobe only adds light
    # on the flat base plane under the zenith light the lobe peaks: n = l = v = h
    zen = build_scene(SceneConfig(material="ceramic", lights="49", **{k: v for k, v in base.items()
                                                                      if k != "lights"}))
    assert zen.leds.directions[48].tolist() == [0.0, 0.0, 1.0]
    img = render_frame(zen, 48)
    corner = img[2, 2]  # flat base plane
    a2 = (0.2 ** 2) ** 2
    k = 0.2 ** 2 / 2
    # D' = 1/α², G = 1, F = F0, n·v = 1: spec = F0 / (4 α²) · G1(l) G1(v) with G1 = 1
    want = zen.albedo[2, 2] + 0.05 / (4 * a2) * (1 / (1 - k + k)) ** 2
    np.testing.assert_allclose(corner, want, rtol=1e-4)


def test_multi_material_regions_and_materials_png(tmp_path):
    cfg = SceneConfig(size_px=(160, 160), lights=4, spheres=2, sphere_diameter_px=30,
                      material="multi", white="strip", noise=False)
    doc = simulate(cfg, tmp_path / "out")
    from simulators.scene import read_truth
    t = read_truth(tmp_path / "out")
    names = [m["name"] for m in doc["materials"]]
    assert names[:6] == ["stone", "ceramic", "metal", "wood", "gold", "plaster"]
    assert "white" in names and "black_sphere" in names
    used = set(np.unique(t["material_index"]).tolist())
    assert len(used) >= 6
    for m in doc["materials"]:
        sel = t["material_index"] == m["index"]
        if sel.any():
            want = (1 - m["metalness"]) * np.asarray(m["albedo_rgb"])
            np.testing.assert_allclose(t["albedo"][sel], np.broadcast_to(want, (sel.sum(), 3)),
                                       atol=1e-6)
