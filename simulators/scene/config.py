"""`SceneConfig`: one field per ``rtiacq simulate`` option (CLI.md), with its checks."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from rtiacq.core.errors import InputError

#: Single materials ``--material`` accepts; ``multi`` lays several out in regions.
MATERIAL_NAMES = ("stone", "metal", "ceramic", "wood", "plaster", "gold")
FORMATS = {"jpg": (".jpg", 8), "png16": (".png", 16), "tiff16": (".tif", 16)}


def light_count(lights: str | int | os.PathLike) -> int | None:
    """N when ``lights`` names a count (``49`` or an int N), None for a geometry file."""
    if isinstance(lights, int) or (isinstance(lights, str) and lights.isdigit()):
        return int(lights)
    return None


@dataclass(frozen=True)
class SceneConfig:
    """Everything that defines a simulated MLIC (defaults as CLI.md).

    Attributes
    ----------
    size_px : (W, H)
    lights : ``"49"`` (SynthRTI ring), an int N (even spread), or a dome geometry file path.
    spheres : 0–4 spheres at the corners, order TL, BR, TR, BL.
    sphere_diameter_px, sphere_kind : ``"black"`` (glossy) or ``"chrome"``.
    material : one of :data:`MATERIAL_NAMES` or ``"multi"``.
    near_radius : dome radius in field widths for near lights; None = directional lights;
        ``"dome"`` = near lights at the geometry file's own LED positions (mm).
    noise, vignetting, shadows : switches (``shadows``: cast shadows of the relief and, with
        ``sphere_shadows``, of the spheres). ``sphere_reflections``: the spheres mirror the
        lit base plane (Fresnel-weighted, brightest at the rim) as real glossy spheres do;
        off by default (a stress test: the rim's steepest edge moves inside the silhouette).
    drift_px : maximum frame drift in px (0 = none).
    white : ``"none"``, ``"patches"`` (edge midpoints) or ``"strip"`` (bottom edge).
    format : ``"jpg"`` (8-bit sRGB), ``"png16"`` or ``"tiff16"`` (16-bit linear).
    focal_mm : perspective camera focal length; None = orthographic.
    sensor_mm : sensor width for the perspective camera (and the vignetting model).
    led_mm : LED disc diameter; led_spread_pct : per-LED gain and colour spread (±%).
    psf_px : Gaussian PSF sigma (px), applied to the spheres (their highlights and rims);
        with ``psf_scene`` to the whole frame too (off by default, so that a relief pixel
        equals the irradiance model exactly); ambient : ambient term as a fraction of unit irradiance.
    mm_per_px : scale on the base plane; relief_mm : height range of the relief.
    seed : random seed (relief, spreads, noise, drift).
    full_well_e, read_noise_e : sensor noise model (electrons at value 1.0; read-noise σ).
    emission_exponent : LED emission pattern ``cos^m α`` (m = 1: Lambertian LED).
    dome_radius_mm : nominal dome radius for directional lights (LED angular size).
    vignetting_focal_mm : focal length of the natural (cos⁴) vignetting of an orthographic view.
    supersample : sub-samples per pixel side for sphere bodies; highlight_supersample likewise
        for the LED reflection.
    jpeg_quality : JPEG quality (≥ 95).
    grid : light-field grid nodes per side in the truth.
    """

    size_px: tuple[int, int] = (1024, 1024)
    lights: str | int = "49"
    spheres: int = 2
    sphere_diameter_px: float = 150.0
    sphere_kind: str = "black"
    material: str = "stone"
    near_radius: float | str | None = None
    noise: bool = True
    vignetting: bool = False
    drift_px: float = 0.0
    white: str = "none"
    format: str = "jpg"
    focal_mm: float | None = None
    sensor_mm: float = 36.0
    led_mm: float = 5.0
    led_spread_pct: float = 0.0
    psf_px: float = 0.7
    ambient: float = 0.0
    mm_per_px: float = 0.1
    relief_mm: float = 2.0
    seed: int = 0
    shadows: bool = True
    sphere_shadows: bool = True
    sphere_reflections: bool = False
    psf_scene: bool = False
    full_well_e: float = 20000.0
    read_noise_e: float = 8.0
    emission_exponent: float = 1.0
    dome_radius_mm: float = 300.0
    vignetting_focal_mm: float = 50.0
    supersample: int = 4
    highlight_supersample: int = 16
    jpeg_quality: int = 95
    grid: int = 17

    @property
    def width_px(self) -> int:
        return int(self.size_px[0])

    @property
    def height_px(self) -> int:
        return int(self.size_px[1])

    @property
    def field_width_mm(self) -> float:
        return self.width_px * self.mm_per_px

    @property
    def directional(self) -> bool:
        return self.near_radius is None

    @property
    def extension(self) -> str:
        return FORMATS[self.format][0]

    @property
    def bits(self) -> int:
        return FORMATS[self.format][1]


def validate(cfg: SceneConfig) -> None:
    """Check a configuration; a bad option raises :class:`InputError` with a one-line hint."""
    w, h = cfg.size_px
    if int(w) != w or int(h) != h or w < 32 or h < 32 or w * h > 64e6:
        raise InputError(f"--size {w}x{h} is out of range; give 32 to 8000 px per side")
    if not 0 <= cfg.spheres <= 4 or int(cfg.spheres) != cfg.spheres:
        raise InputError(f"--spheres {cfg.spheres} is out of range; give 0 to 4")
    if cfg.sphere_kind not in ("black", "chrome"):
        raise InputError(f"--sphere-kind {cfg.sphere_kind!r} is unknown; use black or chrome")
    if cfg.spheres and not 8 <= cfg.sphere_diameter_px <= min(w, h) / 3:
        raise InputError(f"--sphere-diameter {cfg.sphere_diameter_px:g} does not fit a {w}x{h} "
                         f"frame; give 8 to {min(w, h) / 3:.0f} px")
    if cfg.material not in (*MATERIAL_NAMES, "multi"):
        raise InputError(f"--material {cfg.material!r} is unknown; use one of "
                         f"{', '.join(MATERIAL_NAMES)} or multi")
    if cfg.near_radius == "dome":
        if light_count(cfg.lights) is not None:
            raise InputError("near lights at the dome's own positions need a geometry file "
                             "as --lights")
    elif isinstance(cfg.near_radius, str):
        raise InputError(f"--near {cfg.near_radius!r} is not a radius in field widths (or 'dome')")
    elif cfg.near_radius is not None and not 0.6 <= cfg.near_radius <= 1000:
        raise InputError(f"--near {cfg.near_radius:g} is out of range; give the dome radius in "
                         f"field widths, 0.6 to 1000")
    if not 0 <= cfg.drift_px <= min(w, h) / 8:
        raise InputError(f"--drift {cfg.drift_px:g} is out of range; give 0 to {min(w, h) / 8:.0f} px")
    if cfg.white not in ("none", "patches", "strip"):
        raise InputError(f"--white {cfg.white!r} is unknown; use patches, strip or none")
    if cfg.format not in FORMATS:
        raise InputError(f"--format {cfg.format!r} is unknown; use jpg, png16 or tiff16")
    if cfg.focal_mm is not None and not 4 <= cfg.focal_mm <= 2000:
        raise InputError(f"--perspective {cfg.focal_mm:g} is out of range; give 4 to 2000 mm")
    if not 1 <= cfg.sensor_mm <= 200:
        raise InputError(f"--sensor-mm {cfg.sensor_mm:g} is out of range; give 1 to 200 mm")
    if not 0 <= cfg.emission_exponent <= 100:
        raise InputError(f"LED emission exponent {cfg.emission_exponent:g} is out of range; "
                         f"give 0 to 100")
    if not 0 < cfg.led_mm <= 50:
        raise InputError(f"--led-mm {cfg.led_mm:g} is out of range; give more than 0, up to 50")
    if not 0 <= cfg.led_spread_pct < 100:
        raise InputError(f"--led-spread {cfg.led_spread_pct:g} is out of range; give 0 to 99 %")
    if not 0 <= cfg.psf_px <= 10:
        raise InputError(f"--psf {cfg.psf_px:g} is out of range; give 0 to 10 px")
    if not 0 <= cfg.ambient <= 1:
        raise InputError(f"--ambient {cfg.ambient:g} is out of range; give 0 to 1")
    if not 0 < cfg.mm_per_px <= 100:
        raise InputError(f"--mm-per-px {cfg.mm_per_px:g} must be positive")
    if not 0 <= cfg.relief_mm <= 1000:
        raise InputError(f"--relief-mm {cfg.relief_mm:g} is out of range; give 0 to 1000")
    if not 95 <= cfg.jpeg_quality <= 100:
        raise InputError(f"JPEG quality {cfg.jpeg_quality} is out of range; give 95 to 100")
    if cfg.supersample < 1 or cfg.highlight_supersample < 1 or cfg.grid < 2:
        raise InputError("supersample factors must be ≥ 1 and the light-field grid ≥ 2")
    lights = cfg.lights
    n = light_count(lights)
    if n is not None:
        if not 1 <= n <= 999:
            raise InputError(f"--lights {n} is out of range; give 1 to 999 or a geometry file")
    elif not Path(os.fspath(lights)).is_file():
        raise InputError(f"--lights {lights}: no such dome geometry file; give 49, N or a file",
                         path=os.fspath(lights))
