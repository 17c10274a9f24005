"""Dome geometry: `dome.json`, `.lp`, bare `x y z`, Relight `.dome`, RTI Acquire light files.

INTERFACES.md §6: positions are in mm with the origin at the dome centre on the base plane,
axes as the lights (x right, y up, z toward the camera). LED ``index`` is 0-based and unique
over the whole dome; a multi-band dome lists each LED of each band as its own entry.
Sources that hold only directions give positions on a sphere of ``radius_mm`` (the caller's,
else 1 with ``radius_mm`` None: directions are then all that is known).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from rtiacq.core.errors import FormatError, InputError, RtiacqWarning
from rtiacq.core.jsonio import read_json, write_json


@dataclass(frozen=True)
class Led:
    """One LED: 0-based ``index``, ``band`` name, ``position_mm`` (x, y, z) tuple."""

    index: int
    band: str
    position_mm: tuple[float, float, float]


@dataclass(frozen=True)
class DomeGeometry:
    """A dome: ``model`` name, ``nominal`` (reconstructed from documentation, not measured),
    ``radius_mm`` (None when only directions are known), ``leds`` in index order."""

    model: str
    nominal: bool
    radius_mm: float | None
    leds: tuple[Led, ...]

    def positions_mm(self) -> np.ndarray:
        """(N, 3) float64 LED positions."""
        return np.array([led.position_mm for led in self.leds], dtype=np.float64).reshape(-1, 3)

    def directions(self) -> np.ndarray:
        """(N, 3) float64 unit vectors from the dome centre to each LED."""
        p = self.positions_mm()
        return p / np.linalg.norm(p, axis=1, keepdims=True)

    def bands(self) -> list[str]:
        """Band names in first-seen order."""
        return list(dict.fromkeys(led.band for led in self.leds))

    def band(self, name: str) -> DomeGeometry:
        """The sub-dome of one band (indices kept)."""
        leds = tuple(led for led in self.leds if led.band == name)
        if not leds:
            raise InputError(f"dome {self.model!r} has no band {name!r}; bands: "
                             f"{', '.join(self.bands())}")
        return DomeGeometry(self.model, self.nominal, self.radius_mm, leds)


def from_directions(directions: np.ndarray, *, model: str, radius_mm: float | None = None,
                    band: str = "white", nominal: bool = False) -> DomeGeometry:
    """A dome from (N, 3) directions placed on a sphere of ``radius_mm`` (1 when None)."""
    d = np.asarray(directions, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    r = 1.0 if radius_mm is None else float(radius_mm)
    leds = tuple(Led(i, band, tuple(float(c) for c in p * r)) for i, p in enumerate(d))
    return DomeGeometry(model, nominal, radius_mm, leds)


# ---------------------------------------------------------------- layouts

def synthrti_ring_directions() -> np.ndarray:
    """The SynthRTI 49-light layout (`Dome/dirs.lp` order), (49, 3) float64.

    Rings of 18, 12, 10, 8 lights at elevations 10°, 30°, 50°, 70°, then the zenith; in each
    ring of n the k-th light (k = 0 …) has azimuth 90° − (k + 1)·360°/n (clockwise, the ring
    ending at 90°).
    """
    from rtiacq.core.geometry import direction_from_angles

    out = []
    for n, el in ((18, 10.0), (12, 30.0), (10, 50.0), (8, 70.0)):
        az = 90.0 - (np.arange(n) + 1) * 360.0 / n
        out.append(direction_from_angles(az % 360.0, np.full(n, el)))
    out.append(np.array([[0.0, 0.0, 1.0]]))
    return np.concatenate(out)


def even_directions(n: int, *, min_elevation_deg: float = 10.0) -> np.ndarray:
    """``n`` nearly evenly spread directions above ``min_elevation_deg`` (golden spiral).

    Returns (n, 3) float64, ordered from the zenith down.
    """
    if n < 1:
        raise ValueError("n must be at least 1")
    z_min = math.sin(math.radians(min_elevation_deg))
    k = np.arange(n) + 0.5
    z = 1.0 - (1.0 - z_min) * k / n  # equal area bands between z_min and 1
    r = np.sqrt(np.clip(1 - z * z, 0, None))
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


# ---------------------------------------------------------------- readers

def read_dome(path: str | os.PathLike, *, radius_mm: float | None = None,
              model: str | None = None) -> DomeGeometry:
    """Read dome geometry from any supported file.

    Parameters
    ----------
    path : path-like
        ``dome.json`` (INTERFACES.md §6); ``.lp`` (incl. the RTI Acquire light-position file,
        DEVICES.md §1.1); a bare ``x y z`` list (unit directions; non-unit rows are taken as
        positions in mm); a Relight ``.dome`` (FORMATS.md §6.5).
    radius_mm : float, optional
        Dome radius to place direction-only sources on.
    model : str, optional
        Model name (default: the file's stem).

    Raises
    ------
    InputError, FormatError
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("dome geometry file not found", path=p)
    name = model or p.stem
    text = p.read_bytes()[:64].lstrip(b"\xef\xbb\xbf").lstrip()
    if text.startswith(b"{"):
        doc = read_json(p)
        if "leds" in doc:
            return _from_dome_json(p, doc)
        if any(k in doc for k in ("directions", "positionsSphere", "positions3d",
                                  "lightConfiguration")):
            return _from_relight_dome(p, doc, name, radius_mm)
        raise FormatError("JSON without 'leds' (dome.json) or 'directions' (Relight .dome)",
                          path=p)
    return _from_text(p, name, radius_mm)


def _from_dome_json(p: Path, doc: dict) -> DomeGeometry:
    try:
        leds = []
        for k, e in enumerate(doc["leds"]):
            pos = tuple(float(c) for c in e["position_mm"])
            if len(pos) != 3 or not all(map(math.isfinite, pos)):
                raise FormatError(f"leds[{k}].position_mm must be 3 finite numbers", path=p)
            leds.append(Led(int(e["index"]), str(e.get("band", "white")), pos))
        radius = doc.get("radius_mm")
        geom = DomeGeometry(str(doc.get("model", p.stem)), bool(doc.get("nominal", False)),
                            None if radius is None else float(radius),
                            tuple(sorted(leds, key=lambda led: led.index)))
    except (KeyError, TypeError, ValueError) as exc:
        raise FormatError(f"bad dome.json entry ({type(exc).__name__}: {exc}); each LED "
                          f"needs index, band, position_mm", path=p) from None
    idx = [led.index for led in geom.leds]
    if len(set(idx)) != len(idx):
        dup = sorted({i for i in idx if idx.count(i) > 1})
        raise FormatError(f"duplicate LED index {dup[0]}; indices must be unique over the dome",
                          path=p)
    if not geom.leds:
        raise FormatError("dome.json lists no LEDs", path=p)
    if np.any(np.linalg.norm(geom.positions_mm(), axis=1) <= 0):
        raise FormatError("an LED sits at the dome centre (position 0, 0, 0)", path=p)
    return geom


def _vec(o, p: Path, key: str) -> list[float]:
    try:
        return [float(o["x"]), float(o["y"]), float(o["z"])]
    except (KeyError, TypeError, ValueError):
        raise FormatError(f"{key} entries must be {{x, y, z}} objects", path=p) from None


def _from_relight_dome(p: Path, doc: dict, name: str, radius_mm: float | None) -> DomeGeometry:
    config = str(doc.get("lightConfiguration", "directional"))
    diameter = float(doc.get("domeDiameter", 0) or 0)
    radius = radius_mm if radius_mm is not None else (diameter / 2 if diameter > 0 else None)
    label = str(doc.get("label") or name)
    pos3d = [_vec(o, p, "positions3d") for o in doc.get("positions3d", [])]
    possph = [_vec(o, p, "positionsSphere") for o in doc.get("positionsSphere", [])]
    dirs = [_vec(o, p, "directions") for o in doc.get("directions", [])]
    if config == "lights3d" and pos3d:
        pts = np.array(pos3d)
        leds = tuple(Led(i, "white", tuple(map(float, q))) for i, q in enumerate(pts))
        r = float(np.median(np.linalg.norm(pts, axis=1)))
        return DomeGeometry(label, False, r, leds)
    if config == "spherical" and possph:
        pts = np.array(possph)
        leds = tuple(Led(i, "white", tuple(map(float, q))) for i, q in enumerate(pts))
        return DomeGeometry(label, False, radius, leds)
    if not dirs:
        raise FormatError(f"Relight dome has no directions (lightConfiguration {config!r})",
                          path=p)
    d = np.array(dirs)
    if np.any(np.linalg.norm(d, axis=1) < 1e-4):
        raise FormatError("Relight dome has a zero direction", path=p)
    return from_directions(d, model=label, radius_mm=radius)


def _from_text(p: Path, name: str, radius_mm: float | None) -> DomeGeometry:
    from rtiacq.core.lp import read_lp

    try:
        lp = read_lp(p, check_names=False, emit_warnings=False)
    except FormatError:
        if p.suffix.lower() == ".lp":
            raise
        raise FormatError("not a dome file rtiacq reads (dome.json, .lp, bare 'x y z' lines, "
                          "Relight .dome)", path=p) from None
    for m in lp.messages:
        if m.level == "warning" and "non-unit" not in m.text:
            warnings.warn(m.format(p), RtiacqWarning, stacklevel=3)
    if lp.directions_only:
        raw = np.loadtxt(p, ndmin=2)
        norms = np.linalg.norm(raw, axis=1)
        if np.any(np.abs(norms - 1) > 1e-3):  # positions, not directions
            leds = tuple(Led(i, "white", tuple(map(float, q))) for i, q in enumerate(raw))
            return DomeGeometry(name, False, float(np.median(norms)), leds)
    return from_directions(lp.directions, model=name, radius_mm=radius_mm)


# ---------------------------------------------------------------- writer, package data

def dome_to_doc(dome: DomeGeometry) -> dict:
    """The `dome.json` document of ``dome``."""
    return {"format_version": "1.0", "model": dome.model, "nominal": dome.nominal,
            "radius_mm": dome.radius_mm,
            "leds": [{"index": led.index, "band": led.band,
                      "position_mm": [float(c) for c in led.position_mm]}
                     for led in dome.leds]}


def write_dome_json(path: str | os.PathLike, dome: DomeGeometry) -> None:
    """Write ``dome.json`` atomically (INTERFACES.md §6)."""
    write_json(path, dome_to_doc(dome))


def builtin_domes() -> list[str]:
    """Names of the domes shipped as package data (``rtiacq/core/domes/<name>.json``)."""
    folder = resources.files("rtiacq.core").joinpath("domes")
    try:
        return sorted(e.name[:-5] for e in folder.iterdir() if e.name.endswith(".json"))
    except (FileNotFoundError, NotADirectoryError):
        return []


def builtin_dome(name: str) -> DomeGeometry:
    """The geometry of a supported dome, from package data."""
    entry = resources.files("rtiacq.core").joinpath("domes", f"{name}.json")
    if not entry.is_file():
        raise InputError(f"no built-in dome {name!r}; known: "
                         f"{', '.join(builtin_domes()) or 'none'}")
    with resources.as_file(entry) as path:
        return read_dome(path)
