"""Cast-shadow masks agree with an independent ray march on the height field.

The renderer sweeps horizons on a rotated (directional) or polar (near) resampling of the
height map; this test marches rays pixel by pixel through the analytic relief instead.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from simulators.scene import SceneConfig, build_scene
from simulators.scene.render import render_frame_with_mask


def _march(scene, i, u, v, *, step_px=0.2):
    """Clearance (mm) of the most-blocking relief point above the ray to LED i; > 0 = shadow."""
    cfg = scene.config
    size = scene.size_px
    w, h = size
    mm = cfg.mm_per_px

    depth = scene.height_mm.astype(np.float64)

    def height(uq, vq):   # bilinear in the height map, flat base plane outside the frame
        return map_coordinates(depth, [vq, uq], order=1, mode="constant", cval=0.0)

    h0 = height(u, v)
    x0, y0 = (u - (w - 1) / 2) * mm, -(v - (h - 1) / 2) * mm
    top = float(scene.height_mm.max())
    if scene.leds.near:
        lx, ly, lz = scene.leds.positions_mm[i]
        dx, dy = lx - x0, ly - y0
        dist = np.hypot(dx, dy)                        # mm to the foot point, per pixel
        steps = np.arange(1, int(np.ceil(dist.max() / mm / step_px)) + 1) * step_px * mm
        s = np.minimum(steps[None, :] / dist[:, None], 1.0)  # fraction of the way to the LED
        zr = h0[:, None] + s * (lz - h0[:, None])
        xq, yq = x0[:, None] + s * dx[:, None], y0[:, None] + s * dy[:, None]
    else:
        lx, ly, lz = scene.leds.directions[i]
        rho = np.hypot(lx, ly)
        reach = (top - h0.min()) / (lz / rho) / mm + 2
        steps = np.arange(1, int(np.ceil(reach / step_px)) + 1) * step_px * mm
        xq = x0[:, None] + steps[None, :] * lx / rho
        yq = y0[:, None] + steps[None, :] * ly / rho
        zr = h0[:, None] + steps[None, :] * lz / rho
    uq, vq = xq / mm + (w - 1) / 2, -yq / mm + (h - 1) / 2
    return (height(uq, vq) - zr).max(axis=1)


@pytest.mark.parametrize("near, frames", [(None, (0, 5, 20, 33)), (3.0, (0, 9, 21)),
                                          (1.2, (2, 14))])
def test_cast_shadows_match_ray_march(near, frames):
    cfg = SceneConfig(size_px=(320, 288), spheres=0, noise=False, near_radius=near,
                      relief_mm=6.0, mm_per_px=0.1)
    scene = build_scene(cfg)
    rng = np.random.default_rng(7)
    h, w = scene.height_mm.shape
    # pixels over the relief and the plane around it
    u = rng.uniform(0.2 * w, 0.8 * w, 400).round()
    v = rng.uniform(0.2 * h, 0.8 * h, 400).round()
    ui, vi = u.astype(int), v.astype(int)
    shadowed_total = 0
    for i in frames:
        _, lit = render_frame_with_mask(scene, i, noise=False)
        pts = scene.plane_points_mm[vi, ui].astype(np.float64)
        if scene.leds.near:
            ldir = scene.leds.positions_mm[i] - pts
            ldir /= np.linalg.norm(ldir, axis=1, keepdims=True)
        else:
            ldir = np.broadcast_to(scene.leds.directions[i], pts.shape)
        facing = np.einsum("ij,ij->i", scene.plane_normals[vi, ui].astype(np.float64), ldir) > 0
        margin = _march(scene, i, u, v)
        want_shadow = margin > 0
        got_shadow = ~lit[vi, ui]
        sel = facing
        agree = np.mean(want_shadow[sel] == got_shadow[sel])
        # away from grazing: the ray clears or hits the relief by more than 0.03 mm (about
        # 2 px along the ray at 10° elevation at 0.1 mm/px); nearer than that the two
        # resamplings of the height map (renderer: rotated or polar grid) may disagree
        clear = sel & (np.abs(margin) > 0.03)
        agree_clear = np.mean(want_shadow[clear] == got_shadow[clear])
        assert agree >= 0.95, f"frame {i}: {agree:.3f} agreement"
        assert agree_clear >= 0.995, f"frame {i}: {agree_clear:.4f} agreement away from edges"
        shadowed_total += int(want_shadow[sel].sum())
        # attached shadow is in the mask too
        assert not np.any(lit[vi, ui][~facing])
    assert shadowed_total > 40  # the test sees real shadows


def test_shadows_off_means_only_attached_shadow():
    cfg = SceneConfig(size_px=(160, 160), spheres=1, sphere_diameter_px=30, noise=False,
                      shadows=False, lights=4)
    scene = build_scene(cfg)
    for i in range(4):
        _, lit = render_frame_with_mask(scene, i)
        ndl = scene.normals @ scene.leds.directions[i].astype(np.float32)
        np.testing.assert_array_equal(lit, ndl > 0)


@pytest.mark.parametrize("near", [None, 3.0])
def test_spheres_cast_shadows_on_the_scene(near):
    cfg = SceneConfig(size_px=(256, 256), spheres=4, sphere_diameter_px=40, noise=False,
                      near_radius=near, lights="49", white="patches")
    scene = build_scene(cfg)
    rng = np.random.default_rng(3)
    h, w = scene.height_mm.shape
    u = rng.integers(0, w, 1000)
    v = rng.integers(0, h, 1000)
    keep = ~scene.sphere_mask[v, u]
    u, v = u[keep], v[keep]
    pts = scene.points_mm[v, u].astype(np.float64)
    n_shadow = 0
    no_sphere_shadows = build_scene(SceneConfig(**{**cfg.__dict__, "sphere_shadows": False}))
    for i in (0, 9, 20):
        _, lit = render_frame_with_mask(scene, i)
        if near is None:
            ldir = np.broadcast_to(scene.leds.directions[i], pts.shape)
        else:
            ldir = scene.leds.positions_mm[i] - pts
            ldir = ldir / np.linalg.norm(ldir, axis=1, keepdims=True)
        # march each ray in 0.1 mm steps; its clearance is the closest approach to a sphere
        clearance = np.full(len(pts), np.inf)
        steps = np.arange(0.0, 40.0, 0.1)   # the frame's diagonal is 36 mm
        for s in scene.spheres:
            c = s.center_mm
            q = pts[:, None, :] + steps[None, :, None] * ldir[:, None, :]
            clearance = np.minimum(clearance,
                                   (np.linalg.norm(q - c, axis=2) - float(c[2])).min(axis=1))
        blocked = clearance < 0
        # pixels the relief shadows, or that face away, are dark either way
        relief_dark = ~render_frame_with_mask(no_sphere_shadows, i)[1][v, u]
        sel = ~relief_dark & (np.abs(clearance) > 0.1)   # not grazing the silhouette
        np.testing.assert_array_equal((~lit[v, u])[sel], blocked[sel])
        n_shadow += int(blocked[sel].sum())
    assert n_shadow > 30
