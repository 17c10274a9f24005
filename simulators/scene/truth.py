"""The truth of a scene: ``truth.json`` and the arrays of INTERFACES.md §2.

Grids: normals, albedo, depth, materials and the shadow masks are in frame 1's pixel grid
(the scene itself); ``highlights_px`` are where each highlight appears in its own frame
(the analytic mirror point plus that frame's drift); the light field is on the camera's
grid at the base plane.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rtiacq.core.errors import InputError
from rtiacq.core.geometry import uv_to_xy
from simulators.scene import camera, perspective, spheres
from simulators.scene.lights import light_at
from simulators.scene.render import Scene


def frame_names(n: int, ext: str) -> list[str]:
    """``image01.jpg`` … (two digits, three past 99)."""
    digits = max(2, len(str(n)))
    return [f"image{i + 1:0{digits}d}{ext}" for i in range(n)]


def sphere_truth(scene: Scene) -> list[dict]:
    """Per sphere: centre, radius, kind, highlight per frame and the direction it sees."""
    out = []
    for s in scene.spheres:
        hl, dirs = [], []
        for i in range(scene.n_frames):
            if scene.leds.directions[i][2] <= 0:
                hl.append(None)
                dirs.append(scene.leds.directions[i].tolist())
                continue
            if scene.pinhole is None:
                (u, v), d, _ = spheres.mirror_point(s, scene.leds, i,
                                                    mm_per_px=scene.config.mm_per_px)
            else:
                (u, v), d, _ = perspective.mirror_point(scene.pinhole, s, scene.leds, i)
            du, dv = scene.drift_px[i]
            hl.append([u + float(du), v + float(dv)])
            dirs.append([float(c) for c in d])
        out.append({"center_px": list(s.center_px), "radius_px": s.radius_px, "kind": s.kind,
                    "center_mm": s.center_mm.tolist(), "highlights_px": hl, "directions": dirs})
    return out


def lightfield_truth(scene: Scene, names: list[str]):
    """The true light field on the base plane z = 0 (INTERFACES.md §3 schema)."""
    from rtiacq.core.lightfield import LightField

    cfg = scene.config
    gu, gv = LightField.grid_nodes(scene.size_px, cfg.grid)
    uu, vv = np.meshgrid(gu, gv)
    x, y = uv_to_xy(uu, vv, scene.size_px, mm_per_px=cfg.mm_per_px)
    pts = np.stack([x, y, np.zeros_like(x)], axis=-1)
    vig = (camera.vignetting_at(uu, vv, size_px=scene.size_px,
                                focal_px=scene.vignetting_focal_px)
           if scene.vignetting is not None else 1.0)
    dirs = np.empty((scene.n_frames, len(gv), len(gu), 3), np.float32)
    inten = np.empty((scene.n_frames, len(gv), len(gu)), np.float32)
    for i in range(scene.n_frames):
        ldir, k = light_at(scene.leds, i, pts)
        dirs[i] = ldir
        inten[i] = k * vig
    return LightField(list(names), gu, gv, dirs, inten)


def truth_doc(scene: Scene, names: list[str]) -> dict:
    """The ``truth.json`` document."""
    cfg = scene.config
    leds = scene.leds
    return {
        "format_version": "1.0",
        "seed": cfg.seed,
        "size_px": list(scene.size_px),
        "mm_per_px": cfg.mm_per_px,
        "frames": names,
        "format": cfg.format,
        "camera": ({"model": "orthographic", "focal_mm": None,
                    "sensor_width_mm": cfg.sensor_mm, "distance_mm": None}
                   if scene.pinhole is None else
                   {"model": "perspective", "focal_mm": cfg.focal_mm,
                    "sensor_width_mm": cfg.sensor_mm, "distance_mm": scene.pinhole.distance_mm,
                    "focal_px": scene.pinhole.focal_px}),
        "lights": {
            "kind": leds.kind, "radius_mm": leds.radius_mm,
            "led_diameter_mm": leds.led_diameter_mm,
            "emission": ({"model": "cos^m", "exponent": leds.emission_exponent}
                         if leds.near else None),
            "leds": [{"index": i, "band": leds.bands[i],
                      "position_mm": leds.positions_mm[i].tolist(),
                      "direction": leds.directions[i].tolist(),
                      "intensity": float(leds.gains[i]), "rgb": leds.rgb[i].tolist()}
                     for i in range(leds.n)],
        },
        "spheres": sphere_truth(scene),
        "white": [{"rect_px": list(r), "albedo": 0.9} for r in scene.white_rects],
        "materials": [m.to_json(j) for j, m in enumerate(scene.materials)],
        "drift_px": scene.drift_px.tolist(),
        "noise": {"enabled": bool(cfg.noise), "model": "shot (Gaussian approximation of "
                  "Poisson) + read", "full_well_e": cfg.full_well_e,
                  "read_noise_e": cfg.read_noise_e,
                  "gain_e_per_dn": cfg.full_well_e / (2 ** cfg.bits - 1)},
        "blur_sigma_px": cfg.psf_px,
        "vignetting": ({"model": "cos4", "focal_px": scene.vignetting_focal_px}
                       if scene.vignetting is not None else None),
        "relief_mm": cfg.relief_mm,
        "ambient": cfg.ambient,
        "shadows": bool(cfg.shadows),
        "sphere_reflections": bool(cfg.sphere_reflections),
        "grids": {"scene": "normals, albedo, depth, materials and shadow masks: frame 1's "
                  "pixel grid", "highlights_px": "each frame's own pixel grid (mirror point "
                  "plus drift)", "lightfield": "camera grid on the base plane z = 0",
                  "spheres": "center_px is the image of the sphere's centre and radius_px its "
                  "radius in px (perspective: the apparent angular radius in px); center_mm "
                  "is the centre in scene mm (z = the radius)"},
    }


def read_truth(out_dir: str | os.PathLike, *, shadows: bool = False) -> dict:
    """Read a simulated folder's truth.

    Returns
    -------
    dict
        ``truth.json`` plus ``normals`` (H, W, 3) float32, ``albedo`` (H, W, 3) float32,
        ``depth_mm`` (H, W) float32, ``material_index`` (H, W) uint8, ``lightfield``
        (:class:`rtiacq.core.lightfield.LightField`) and, with ``shadows=True``, ``lit``
        (N, H, W) bool (True = lit).

    Raises
    ------
    InputError
        ``out_dir/truth`` is missing.
    """
    from rtiacq.core.imageio import read_image
    from rtiacq.core.jsonio import read_json
    from rtiacq.core.lightfield import read_lightfield

    t = Path(out_dir) / "truth"
    if not (t / "truth.json").is_file():
        raise InputError("no truth/truth.json here; is this a folder written by "
                         "rtiacq simulate?", path=t)
    doc = read_json(t / "truth.json")
    doc["normals"] = np.load(t / "normals.npy")
    doc["albedo"] = np.load(t / "albedo.npy")
    doc["depth_mm"] = np.load(t / "depth.npy")
    doc["material_index"] = read_image(t / "materials.png").pixels[..., 0].copy()
    doc["lightfield"] = read_lightfield(t / "lightfield.npz")
    if shadows:
        names = doc["frames"]
        doc["lit"] = np.stack([read_image(t / "shadow" / (Path(n).stem + ".png")).pixels[..., 0]
                               > 127 for n in names])
    return doc
