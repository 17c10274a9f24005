"""`build_scene` (geometry once) and `render_frame` (per frame only the shading).

A frame is rendered in linear light, in this order: the relief and base plane (Lambertian
plus the material's specular lobe, cast and attached shadows, ambient term), the spheres
composited from their crops (dark diffuse body blurred by the PSF, the LED highlight
splatted through the pixel-integrated PSF), the frame's drift (exact sub-pixel shift), the
camera's vignetting, then noise. Values are not clipped: a value above 1 saturates when
the frame is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from rtiacq.core.geometry import uv_to_xy
from simulators.scene import _fastops, camera, heightfield, layout, perspective, shadows, spheres
from simulators.scene.config import SceneConfig, validate
from simulators.scene.lights import Leds, light_at, make_leds
from simulators.scene.materials import (
    LIBRARY,
    MULTI,
    Material,
    SpecularSetup,
    region_map,
    specular_setup,
    specular_term,
)


@dataclass(frozen=True, eq=False)
class Scene:
    """A scene ready to render; all arrays are in frame 1's pixel grid (H, W)."""

    config: SceneConfig
    leds: Leds
    relief: heightfield.Relief
    height_mm: np.ndarray          # (H, W) float32 relief height on the base grid (no spheres)
    plane_normals: np.ndarray      # (H, W, 3) float32 relief normals seen per pixel
    plane_points_mm: np.ndarray    # (H, W, 3) float32 relief surface point seen per pixel
    points_mm: np.ndarray          # (H, W, 3) float32 surface point per pixel, spheres included
    pinhole: perspective.Pinhole | None  # None: orthographic camera
    view: np.ndarray | None        # (H, W, 3) float32 unit vectors to the camera (perspective)
    base_uv: np.ndarray | None     # (H, W, 2) float32 base-grid position of each pixel's point
    plane_albedo: np.ndarray       # (H, W, 3) float32 diffuse albedo (no spheres)
    specular: SpecularSetup | None  # GGX constants; None when nothing is specular
    materials: tuple[Material, ...]
    material_index: np.ndarray     # (H, W) uint8, spheres and white references included
    spheres: tuple[spheres.SphereGeom, ...]
    sphere_mask: np.ndarray        # (H, W) bool: pixel centre on a sphere
    normals: np.ndarray            # (H, W, 3) float32 truth normals, spheres included
    depth_mm: np.ndarray           # (H, W) float32 truth height, spheres included
    albedo: np.ndarray             # (H, W, 3) float32 truth diffuse albedo
    white_rects: tuple[tuple[int, int, int, int], ...]
    vignetting: np.ndarray | None  # (H, W) float32 or None
    vignetting_focal_px: float | None
    drift_px: np.ndarray           # (N, 2) float64

    @property
    def size_px(self) -> tuple[int, int]:
        return self.config.width_px, self.config.height_px

    @property
    def n_frames(self) -> int:
        return self.leds.n


def build_scene(config: SceneConfig) -> Scene:
    """Geometry, materials and lights of a configuration (no frame rendered).

    Raises
    ------
    InputError
        A bad option (see :func:`simulators.scene.config.validate`).
    """
    validate(config)
    cfg = config
    size = (cfg.width_px, cfg.height_px)
    w, h = size
    leds = make_leds(cfg)
    relief = heightfield.make_relief(cfg.seed, cfg.relief_mm)
    uu, vv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    hmm, gx, gy = heightfield.height_and_gradient(relief, uu, vv, size_px=size,
                                                  mm_per_px=cfg.mm_per_px)
    cam = view = base_uv = None
    if cfg.focal_mm is None:
        n_plane = heightfield.normals_from_gradient(gx, gy).astype(np.float32)
        xs, ys = uv_to_xy(uu, vv, size, mm_per_px=cfg.mm_per_px)
        pts = np.stack([xs, ys, hmm], axis=-1).astype(np.float32)
        del xs, ys
    else:
        cam = perspective.make_pinhole(cfg.focal_mm, cfg.sensor_mm, size, cfg.mm_per_px)
        pts, n_plane, view, base_uv = perspective.surface(cam, relief, hmm)
    del gx, gy

    # materials: scene material(s), then white, then the sphere material
    if cfg.material == "multi":
        mats = [LIBRARY[m] for m in MULTI]
        idx = region_map(size, len(mats), cfg.seed).astype(np.uint8)
        if base_uv is not None:   # materials are painted on the surface
            idx = cv2.remap(idx, base_uv[..., 0], base_uv[..., 1], cv2.INTER_NEAREST,
                            borderMode=cv2.BORDER_REPLICATE)
    else:
        mats = [LIBRARY[cfg.material]]
        idx = np.zeros((h, w), np.uint8)
    rects = layout.white_rects_px(size, cfg.white)
    if rects:
        mats.append(LIBRARY["white"])
        idx[layout.rect_mask(size, rects)] = len(mats) - 1
    albedo_tab = np.array([m.diffuse_rgb for m in mats], np.float32)
    f0_tab = np.array([m.f0_rgb for m in mats], np.float32)
    rough_tab = np.array([m.roughness for m in mats], np.float32)
    plane_albedo = albedo_tab[idx]
    spec_on = np.array([m.specular > 0 or m.metalness > 0 for m in mats], np.float32)
    if spec_on.any():
        single = len(mats) == 1 or not np.any(spec_on[1:])
        ndv = n_plane[..., 2] if view is None else np.einsum("...k,...k->...", n_plane, view)
        spec = specular_setup(ndv, rough_tab[0] if single else rough_tab[idx],
                              f0_tab[0] if single else f0_tab[idx], spec_on[idx])
    else:
        spec = None

    # spheres
    margin = int(np.ceil(4 * cfg.psf_px)) + 2
    centres = layout.sphere_centres_px(size, cfg.sphere_diameter_px, cfg.spheres)
    if cam is None:
        sph = tuple(spheres.make_sphere(c, cfg.sphere_diameter_px / 2, cfg.sphere_kind,
                                        size_px=size, mm_per_px=cfg.mm_per_px,
                                        supersample=cfg.supersample, margin_px=margin)
                    for c in centres)
    else:
        sph = tuple(perspective.make_sphere(cam, c, cfg.sphere_diameter_px / 2, cfg.sphere_kind,
                                            supersample=cfg.supersample, margin_px=margin)
                    for c in centres)
    normals = n_plane.copy()
    points = pts.copy()
    albedo = plane_albedo.copy()
    smask = np.zeros((h, w), bool)
    if sph:
        mats.append(sph[0].material)
        sidx = len(mats) - 1
        for s in sph:
            u0, v0, u1, v1 = s.box
            pu, pv = uu[v0:v1, u0:u1], vv[v0:v1, u0:u1]
            inside, ps, ns = (spheres.sphere_pixels(s, pu, pv) if cam is None
                              else perspective.sphere_pixels(cam, s, pu, pv))
            normals[v0:v1, u0:u1][inside] = ns[inside]
            points[v0:v1, u0:u1][inside] = ps[inside]
            albedo[v0:v1, u0:u1][inside] = s.material.diffuse_rgb
            idx[v0:v1, u0:u1][inside] = sidx
            smask[v0:v1, u0:u1] |= inside

    if cfg.vignetting:
        vfocal = cfg.vignetting_focal_mm if cam is None else cfg.focal_mm
        focal_px = vfocal / cfg.sensor_mm * w
        vig = camera.vignetting_map(size, focal_mm=vfocal, sensor_mm=cfg.sensor_mm)
    else:
        focal_px, vig = None, None
    drift = camera.drift_offsets(leds.n, cfg.drift_px, cfg.seed)
    return Scene(config=cfg, leds=leds, relief=relief, height_mm=hmm.astype(np.float32),
                 plane_normals=n_plane, plane_points_mm=pts, points_mm=points, pinhole=cam,
                 view=view, base_uv=base_uv, plane_albedo=plane_albedo,
                 specular=spec, materials=tuple(mats),
                 material_index=idx, spheres=sph, sphere_mask=smask, normals=normals,
                 depth_mm=points[..., 2].copy(), albedo=albedo, white_rects=tuple(rects), vignetting=vig,
                 vignetting_focal_px=focal_px, drift_px=drift)


def _shade_plane(scene: Scene, i: int, shadows_on: bool) -> tuple[np.ndarray, np.ndarray]:
    """Relief and base plane in frame 1's grid: radiance (H, W, 3) and the lit mask."""
    cfg = scene.config
    leds = scene.leds
    n = scene.plane_normals
    if leds.near:
        ldir, k = light_at(leds, i, scene.plane_points_mm)
        ndl = np.einsum("...k,...k->...", n, ldir)
    else:
        ldir = leds.directions[i].astype(np.float32)
        ndl = n @ ldir
        k = np.float32(leds.gains[i])
    lit = ndl > 0
    if shadows_on and cfg.shadows:
        if leds.near:
            cast = shadows.cast_shadow_near(scene.height_mm, leds.positions_mm[i],
                                            mm_per_px=cfg.mm_per_px)
        else:
            cast = shadows.cast_shadow_directional(scene.height_mm, leds.directions[i],
                                                   mm_per_px=cfg.mm_per_px)
        if scene.base_uv is not None:   # the mask lives on the base grid
            cast = cv2.remap(cast.astype(np.uint8), scene.base_uv[..., 0], scene.base_uv[..., 1],
                             cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT,
                             borderValue=0).astype(bool)
        lit &= ~cast
        if cfg.sphere_shadows:
            _sphere_cast_shadows(scene, i, lit, ldir)
    ndl_lit = np.where(lit, ndl, np.float32(0))
    shade = _fastops.times_map(scene.plane_albedo, ndl_lit)
    if scene.specular is not None:
        if scene.view is not None:
            hv = ldir + scene.view
            hv /= np.linalg.norm(hv, axis=-1, keepdims=True)
            ndh = np.einsum("...k,...k->...", n, hv)
            vdh = np.einsum("...k,...k->...", scene.view, hv)
        elif leds.near:
            hv = ldir + np.array([0, 0, 1], np.float32)
            hv /= np.linalg.norm(hv, axis=-1, keepdims=True)
            ndh = np.einsum("...k,...k->...", n, hv)
            vdh = hv[..., 2]
        else:
            hv = ldir + np.array([0, 0, 1], np.float32)
            hv /= np.linalg.norm(hv)
            ndh = n @ hv
            vdh = float(hv[2])
        cv2.add(shade, specular_term(scene.specular, ndl_lit, ndh, vdh), dst=shade)
    rgb = leds.rgb[i].astype(np.float64)
    if leds.near:
        img = _fastops.scale_channels(_fastops.times_map(shade, k), rgb)
    else:
        img = _fastops.scale_channels(shade, float(np.float32(k)) * rgb)
    if cfg.ambient:
        img += np.float32(cfg.ambient) * scene.plane_albedo
    return img.astype(np.float32, copy=False), lit


def _sphere_cast_shadows(scene: Scene, i: int, lit: np.ndarray, ldir: np.ndarray) -> None:
    """Clear ``lit`` where a sphere blocks LED i (in place; sphere pixels untouched)."""
    cfg = scene.config
    leds = scene.leds
    z = (float(scene.height_mm.min()), float(scene.height_mm.max()))
    margin = 2
    if scene.pinhole is not None:   # raised points move outward by up to z/(D − z)·r
        w, h = scene.size_px
        margin += int(np.ceil(max(abs(z[0]), abs(z[1])) / scene.pinhole.distance_mm
                              * np.hypot(w, h) / 2))
    for s in scene.spheres:
        r_mm = float(s.center_mm[2])
        box = shadows.sphere_shadow_box(
            s.center_mm, r_mm, light_dir=None if leds.near else leds.directions[i],
            light_pos_mm=leds.positions_mm[i] if leds.near else None, z_range_mm=z,
            size_px=scene.size_px, mm_per_px=cfg.mm_per_px, margin_px=margin)
        if box is None:
            continue
        u0, v0, u1, v1 = box
        ld = ldir[v0:v1, u0:u1] if np.ndim(ldir) == 3 else ldir
        hit = shadows.sphere_shadow(scene.plane_points_mm[v0:v1, u0:u1], s.center_mm, r_mm, ld)
        lit[v0:v1, u0:u1] &= ~hit


def _composite_spheres(scene: Scene, i: int, img: np.ndarray, lit: np.ndarray) -> None:
    """Paint the sphere bodies into ``img`` (in place) and their attached shadow into ``lit``;
    the highlights come after the drift (:func:`_add_highlights`)."""
    cfg = scene.config
    plane = img.copy() if cfg.sphere_reflections and scene.spheres else None
    for s in scene.spheres:
        u0, v0, u1, v1 = s.box
        body = spheres.shade_body(s, scene.leds, i, cfg.ambient)
        if plane is not None:
            eye = None if scene.pinhole is None else scene.pinhole.origin
            body += spheres.reflect_plane(s, plane, size_px=scene.size_px,
                                          mm_per_px=cfg.mm_per_px, eye_mm=eye)
        cov = s.coverage
        if cfg.psf_px > 0:
            body = cv2.GaussianBlur(body, (0, 0), cfg.psf_px, borderType=cv2.BORDER_CONSTANT)
            cov = cv2.GaussianBlur(cov, (0, 0), cfg.psf_px, borderType=cv2.BORDER_CONSTANT)
        crop = img[v0:v1, u0:u1]
        crop *= (1 - cov)[..., None]
        crop += body
        # attached shadow on the sphere, at pixel centres
        sm = scene.sphere_mask[v0:v1, u0:u1]
        ldir, _ = light_at(scene.leds, i, scene.points_mm[v0:v1, u0:u1])
        ndl = np.einsum("...k,...k->...", scene.normals[v0:v1, u0:u1], ldir.astype(np.float32))
        lc = lit[v0:v1, u0:u1]
        lc[sm] = (ndl > 0)[sm]


def _add_highlights(scene: Scene, i: int, img: np.ndarray, offset_px: tuple[float, float]
                    ) -> None:
    """Add every sphere's LED highlight, moved by the frame's drift (in place)."""
    cfg = scene.config
    w, h = scene.size_px
    for s in scene.spheres:
        if scene.pinhole is None:
            hl = spheres.render_highlight(s, scene.leds, i, mm_per_px=cfg.mm_per_px,
                                          supersample=cfg.highlight_supersample,
                                          psf_px=cfg.psf_px, offset_px=offset_px)
        else:
            hl = perspective.render_highlight(scene.pinhole, s, scene.leds, i,
                                              supersample=cfg.highlight_supersample,
                                              psf_px=cfg.psf_px, offset_px=offset_px)
        if hl is None:
            continue
        patch, (pu, pv) = hl
        a0, b0 = max(pu, 0), max(pv, 0)
        a1, b1 = min(pu + patch.shape[1], w), min(pv + patch.shape[0], h)
        if a1 > a0 and b1 > b0:
            img[b0:b1, a0:a1] += patch[b0 - pv:b1 - pv, a0 - pu:a1 - pu].astype(np.float32)


def noise_seed(seed: int, i: int) -> int:
    """The noise seed of frame i (deterministic per scene seed and frame)."""
    return int(np.random.SeedSequence([int(seed), 5005, int(i)]).generate_state(1)[0])


def render_frame_with_mask(scene: Scene, i: int, *, noise: bool | None = None,
                           shadows_on: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Frame i and its lit mask (H, W) bool in frame 1's grid (False = cast/attached shadow)."""
    cfg = scene.config
    if not 0 <= i < scene.n_frames:
        raise IndexError(f"frame {i} out of range 0..{scene.n_frames - 1}")
    img, lit = _shade_plane(scene, i, shadows_on)
    if cfg.psf_scene and cfg.psf_px > 0:   # the optics blur the relief too (spheres: below)
        img = cv2.GaussianBlur(img, (0, 0), cfg.psf_px, borderType=cv2.BORDER_REFLECT)
    _composite_spheres(scene, i, img, lit)
    du, dv = scene.drift_px[i]
    img = camera.shift_image(img, float(du), float(dv))
    # highlights are splatted at their drifted position (no resampling of their peaks)
    _add_highlights(scene, i, img, (float(du), float(dv)))
    if scene.vignetting is not None:
        img = _fastops.times_map(img, scene.vignetting)
    if cfg.noise if noise is None else noise:
        img = camera.add_noise(img, full_well_e=cfg.full_well_e, read_noise_e=cfg.read_noise_e,
                               seed=noise_seed(cfg.seed, i))
    return img, lit


def render_frame(scene: Scene, i: int, *, noise: bool | None = None) -> np.ndarray:
    """Frame i (lit by LED i): float32 (H, W, 3), linear, not clipped.

    Parameters
    ----------
    scene : Scene
    i : int
        0-based frame / LED index.
    noise : bool or None
        Add camera noise (None: as the scene's configuration says).
    """
    return render_frame_with_mask(scene, i, noise=noise)[0]
