"""The perspective camera: pixels see the true surface point along their ray; highlights
sit at the mirror point where the normal bisects the light and the (per-point) view."""

from __future__ import annotations

import numpy as np

from rtiacq.bench.render import highlight_centroid
from simulators.scene import SceneConfig, build_scene, render_frame
from simulators.scene.truth import frame_names, truth_doc


def _camera_points(doc, depth):
    """Surface points from the truth depth along each pixel's ray (camera model of the truth)."""
    w, h = doc["size_px"]
    mm = doc["mm_per_px"]
    dist = doc["camera"]["distance_mm"]
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    scale = (dist - depth) / dist       # the ray through (u, v) meets height z at this fraction
    x = (uu - (w - 1) / 2) * mm * scale
    y = -(vv - (h - 1) / 2) * mm * scale
    return np.stack([x, y, depth], axis=-1), uu, vv


def test_perspective_lambertian_pixels_and_geometry():
    cfg = SceneConfig(size_px=(160, 144), lights=5, spheres=0, material="plaster", noise=False,
                      shadows=False, focal_mm=35.0, near_radius=3.0, relief_mm=4.0)
    scene = build_scene(cfg)
    doc = truth_doc(scene, frame_names(5, ".png"))
    assert doc["camera"]["model"] == "perspective"
    assert doc["camera"]["distance_mm"] == 35.0 * 160 * 0.1 / 36.0
    pts, uu, vv = _camera_points(doc, scene.depth_mm.astype(np.float64))
    np.testing.assert_allclose(pts, scene.points_mm, atol=2e-4)   # mm
    for i in range(5):
        led = doc["lights"]["leds"][i]
        pos = np.asarray(led["position_mm"])
        d = pos - pts
        dist = np.linalg.norm(d, axis=-1)
        ldir = d / dist[..., None]
        axis = -pos / np.linalg.norm(pos)
        k = led["intensity"] * (-(ldir @ axis)) * (doc["lights"]["radius_mm"] / dist) ** 2
        ndl = np.maximum(np.einsum("...k,...k->...", scene.normals.astype(np.float64), ldir), 0)
        want = (k * ndl)[..., None] * scene.albedo * np.asarray(led["rgb"])
        got = render_frame(scene, i)
        assert np.all(np.abs(got - want) <= 1e-6 + 1e-4 * want)


def test_perspective_highlights_and_mirror_law():
    cfg = SceneConfig(size_px=(256, 256), lights=8, spheres=4, sphere_diameter_px=56,
                      noise=False, shadows=False, focal_mm=50.0, near_radius=3.0)
    scene = build_scene(cfg)
    doc = truth_doc(scene, frame_names(8, ".jpg"))
    cam = np.array([0.0, 0.0, doc["camera"]["distance_mm"]])
    for i in range(8):
        img = render_frame(scene, i)
        for s in doc["spheres"]:
            want = s["highlights_px"][i]
            got = highlight_centroid(img, want)
            assert np.hypot(got[0] - want[0], got[1] - want[1]) <= 0.05
    for s in doc["spheres"]:
        c = np.asarray(s["center_mm"])
        for i, led in enumerate(doc["lights"]["leds"]):
            ldir = np.asarray(s["directions"][i])
            # the point on the sphere where the LED direction from it is ldir
            pos = np.asarray(led["position_mm"])
            # p = c + r n with n = normalize(l + v): solve by the truth's own direction
            r = c[2]
            p_guess = c + r * (ldir + (cam - c) / np.linalg.norm(cam - c))
            for _ in range(200):
                n = (p_guess - c) / np.linalg.norm(p_guess - c)
                p = c + r * n
                v = (cam - p) / np.linalg.norm(cam - p)
                lp = (pos - p) / np.linalg.norm(pos - p)
                p_guess = c + r * (lp + v) / np.linalg.norm(lp + v)
            np.testing.assert_allclose(ldir, lp, atol=1e-6)
            # and it projects to highlights_px
            s_ = doc["camera"]["distance_mm"] / (doc["camera"]["distance_mm"] - p[2])
            u = p[0] * s_ / 0.1 + 127.5
            vpx = -p[1] * s_ / 0.1 + 127.5
            np.testing.assert_allclose(s["highlights_px"][i], [u, vpx], atol=1e-6)


def test_perspective_frames_state_the_lens_in_exif(tmp_path):
    """As a camera does: calibration then takes the pinhole without --focal."""
    from rtiacq.core.imagefacts import lens_mm
    from simulators.scene import simulate

    for fmt, focal, lens in (("jpg", 35.0, (35.0, 23.5)), ("png16", 50.0, (50.0, 23.5)),
                             ("jpg", None, None), ("tiff16", 35.0, None)):
        out = tmp_path / f"{fmt}_{focal}"
        simulate(SceneConfig(size_px=(96, 64), lights=2, spheres=0, focal_mm=focal,
                             sensor_mm=23.5, format=fmt, noise=False), out)
        got = [lens_mm(p) for p in sorted((out / "frames").iterdir())]
        assert len(got) == 2
        for g in got:
            assert (g is None) if lens is None else np.allclose(g, lens, rtol=1e-6)
