"""The dome's LEDs and the irradiance model of INTERFACES.md §2.

``k_i(p) = gain_i · emission_i(α) · (R / d_i(p))² · vignetting(p)``; for directional lights
``(R / d)²`` and ``emission`` are 1. Vignetting is a camera effect and is applied by
:mod:`simulators.scene.camera` on the camera's pixel grid; the functions here give the
scene part ``k_i(p) / vignetting(p)``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from rtiacq.core.geometry import normalize
from simulators.scene.config import SceneConfig, light_count


@dataclass(frozen=True)
class Leds:
    """The light set of a scene.

    Attributes
    ----------
    kind : ``"directional"`` or ``"near"``.
    radius_mm : dome radius (nominal for directional lights: it sets the LED's angular size).
    led_diameter_mm : physical LED disc diameter.
    directions : (N, 3) float64 unit vectors from the scene origin to the LED centres.
    positions_mm : (N, 3) float64 LED centres, origin at the dome centre on the base plane.
    gains : (N,) float64 relative output (1 ± spread).
    rgb : (N, 3) float64 relative colour (mean 1 per LED).
    bands : list of band names per LED.
    """

    kind: str
    radius_mm: float
    led_diameter_mm: float
    directions: np.ndarray
    positions_mm: np.ndarray
    gains: np.ndarray
    rgb: np.ndarray
    bands: tuple[str, ...]
    emission_exponent: float = 1.0

    @property
    def n(self) -> int:
        return len(self.directions)

    @property
    def near(self) -> bool:
        return self.kind == "near"

    def radiance(self, i: int) -> float:
        """Radiance of LED i's disc, consistent with ``k = 1`` meaning unit irradiance / π.

        A Lambertian disc of radius a at distance R gives ``E⊥ = L·π a² / R²``; with
        ``E⊥ / π = gain`` this is ``L = gain · (R / a)²``.
        """
        a = self.led_diameter_mm / 2
        return float(self.gains[i] * (self.radius_mm / a) ** 2)


def make_leds(cfg: SceneConfig) -> Leds:
    """Directions, positions, gains and colours of the configured light set."""
    from rtiacq.core import dome as core_dome

    lights = cfg.lights
    bands: list[str] | None = None
    positions = None
    n = light_count(lights)
    if n is not None:
        dirs = core_dome.synthrti_ring_directions() if n == 49 else core_dome.even_directions(n)
    else:
        geom = core_dome.read_dome(os.fspath(lights))
        dirs = geom.directions()
        bands = [led.band for led in geom.leds]
        if cfg.near_radius == "dome":
            from rtiacq.core.errors import InputError
            positions = geom.positions_mm()
            radius = geom.radius_mm or float(np.median(np.linalg.norm(positions, axis=1)))
            if geom.radius_mm is None and np.allclose(np.linalg.norm(positions, axis=1), 1):
                raise InputError("this geometry file holds directions only; give --near "
                                 "RADIUS in field widths", path=os.fspath(lights))
    dirs = normalize(dirs)
    n = len(dirs)
    if cfg.directional:
        kind, radius = "directional", float(cfg.dome_radius_mm)
    elif positions is not None:
        kind = "near"
    else:
        kind, radius = "near", float(cfg.near_radius) * cfg.field_width_mm
    rng = np.random.default_rng([int(cfg.seed), 2002])
    spread = cfg.led_spread_pct / 100.0
    gains = 1.0 + spread * rng.uniform(-1.0, 1.0, n)
    rgb = 1.0 + spread * rng.uniform(-0.5, 0.5, (n, 3))
    rgb /= rgb.mean(axis=1, keepdims=True)
    return Leds(kind=kind, radius_mm=radius, led_diameter_mm=float(cfg.led_mm),
                directions=dirs, positions_mm=dirs * radius if positions is None else positions,
                gains=gains, rgb=rgb, bands=tuple(bands or ["white"] * n),
                emission_exponent=float(cfg.emission_exponent))


def light_at(leds: Leds, i: int, points_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit direction to LED i and the scene factor ``gain · emission · (R/d)²`` at points.

    Parameters
    ----------
    leds : Leds
    i : int
        LED index.
    points_mm : ndarray (..., 3)
        Scene points (mm; origin at the dome centre on the base plane).

    Returns
    -------
    l : ndarray (..., 3), same float dtype as ``points_mm``
    k : ndarray (...) — without vignetting.
    """
    p = np.asarray(points_mm)
    dt = p.dtype if p.dtype in (np.float32, np.float64) else np.float64
    if not leds.near:
        ldir = np.broadcast_to(leds.directions[i].astype(dt), p.shape)
        return ldir, np.full(p.shape[:-1], leds.gains[i], dt)
    pos = leds.positions_mm[i].astype(dt)
    d = pos - p
    dist = np.sqrt(np.einsum("...k,...k->...", d, d))
    ldir = d / dist[..., None]
    # emission: cos of the angle between the LED axis (towards the dome centre) and -l
    axis = -pos / np.linalg.norm(pos)
    cos_a = np.maximum(-np.einsum("...k,k->...", ldir, axis), 0)
    if leds.emission_exponent != 1.0:
        cos_a = cos_a ** dt.type(leds.emission_exponent)
    k = (dt.type(leds.gains[i]) * cos_a * (dt.type(leds.radius_mm) / dist) ** 2).astype(dt)
    return ldir, k
