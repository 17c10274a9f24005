"""Relight project files (`.relight`, JSON), both schemas (FORMATS.md §6).

*Legacy* (the Relight desktop app 2021-10 … 2023-04; the real test file
``simplertidome/marble_one_sphere/.relight``): per-image ``direction``; dome arrays written with
the x-copy defect (ignored). *Current* (RelightLab): ``application`` key, lights in
``dome.directions``, sphere centres refitted from ``border`` points. A zero vector means "no
value" everywhere; rtiacq turns it into None / NaN.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rtiacq.core.errors import FormatError, InputError, RtiacqWarning


@dataclass(frozen=True, eq=False)
class SphereSpec:
    """A reflective sphere of a project.

    Attributes
    ----------
    center_px : (u, v)
        Centre in full-image pixels (v down).
    radius_px : float
    highlights_px : ndarray
        (N, 2) float64 highlight per image, NaN where none (Relight's ``[0, 0]``).
    directions : ndarray
        (N, 3) float64 unit light direction per image from this sphere (y up), NaN where none.
    border_px : ndarray
        (K, 2) float64 outline points the user clicked.
    """

    center_px: tuple[float, float]
    radius_px: float
    highlights_px: np.ndarray
    directions: np.ndarray
    border_px: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))


@dataclass(frozen=True, eq=False)
class RelightProject:
    """A parsed `.relight` project.

    Attributes
    ----------
    image_size_px : (W, H)
    images : list of (name, direction (3,) ndarray or None, skip)
        In project order; ``direction`` is the image's light (unit, y up) or None.
    spheres : list of SphereSpec
        The fitted spheres (empty entries dropped).
    schema : {"legacy", "current"}
    folder : Path
        The image folder (``folder`` resolved against the project file's folder).
    messages : list of str
        Warnings found while reading (also emitted as :class:`RtiacqWarning`).
    hidden : list of str
        Images marked ``visible: false`` (current schema): kept for calibration, left out
        of fitting.
    """

    image_size_px: tuple[int, int]
    images: list[tuple[str, np.ndarray | None, bool]]
    spheres: list[SphereSpec]
    schema: str = "legacy"
    folder: Path = Path(".")
    messages: list[str] = field(default_factory=list)
    hidden: list[str] = field(default_factory=list)

    def directions(self) -> np.ndarray:
        """(N, 3) light per image, NaN rows where there is none."""
        return np.array([d if d is not None else [np.nan] * 3 for _, d, _ in self.images],
                        dtype=np.float64).reshape(-1, 3)


def _xyz(o) -> list[float]:
    if isinstance(o, dict):
        return [float(o.get("x", 0)), float(o.get("y", 0)), float(o.get("z", 0))]
    return [float(c) for c in o]


def _none_if_zero(v: list[float]) -> np.ndarray | None:
    a = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(a))
    return None if n < 1e-12 or not math.isfinite(n) else a / n


def fit_circle(points: np.ndarray) -> tuple[tuple[float, float], float]:
    """Least-squares (algebraic) circle through (K ≥ 3, 2) points → ((u, v), radius)."""
    p = np.asarray(points, dtype=np.float64)
    a = np.column_stack([2 * p[:, 0], 2 * p[:, 1], np.ones(len(p))])
    b = (p ** 2).sum(axis=1)
    (cu, cv, c), *_ = np.linalg.lstsq(a, b, rcond=None)
    return (float(cu), float(cv)), float(math.sqrt(max(c + cu * cu + cv * cv, 0.0)))


def _refit(border: np.ndarray) -> tuple[tuple[float, float], float]:
    if len(border) >= 5:
        import cv2

        (cu, cv), (a, b), _ = cv2.fitEllipse(border.astype(np.float32))
        return (float(cu), float(cv)), float(math.sqrt(a * b) / 2)
    return fit_circle(border)


def _sphere(s: dict, n_images: int, *, refit: bool, k: int, warn) -> SphereSpec | None:
    border = np.array([[float(c) for c in q] for q in s.get("border", [])],
                      dtype=np.float64).reshape(-1, 2)
    radius = float(s.get("radius", 0) or 0)
    if radius <= 0 or len(border) < 3:
        warn(f"sphere {k} is empty (radius {radius:g}, {len(border)} border points); skipped")
        return None
    if refit:
        center, radius = _refit(border)
    else:
        c = s.get("center", [0, 0])
        center = (float(c[0]), float(c[1]))
    lights = np.full((n_images, 2), np.nan)
    for i, q in enumerate(s.get("lights", [])[:n_images]):
        if q and (float(q[0]) != 0 or float(q[1]) != 0):
            lights[i] = [float(q[0]), float(q[1])]
    dirs = np.full((n_images, 3), np.nan)
    for i, q in enumerate(s.get("directions", [])[:n_images]):
        d = _none_if_zero(_xyz(q))
        if d is not None:
            dirs[i] = d
    return SphereSpec(center, radius, lights, dirs, border)


def read_relight_project(path: str | os.PathLike) -> RelightProject:
    """Read a `.relight` project of either schema (FORMATS.md §6.6).

    Raises
    ------
    InputError
        The file is missing.
    FormatError
        Not JSON or not a Relight project.
    """
    p = Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise InputError("Relight project not found", path=p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read Relight project: {exc}", path=p) from None
    except json.JSONDecodeError as exc:
        raise FormatError(f"not valid JSON: {exc.msg}", path=p, line=exc.lineno) from None
    if not isinstance(doc, dict) or "images" not in doc:
        raise FormatError("not a Relight project (no 'images' list)", path=p)
    messages: list[str] = []

    def warn(text: str) -> None:
        messages.append(text)
        warnings.warn(f"{p}: warning: {text}", RtiacqWarning, stacklevel=3)

    raw_images = doc.get("images") or []
    legacy = "application" not in doc and any(isinstance(i, dict) and "direction" in i
                                              for i in raw_images)
    schema = "legacy" if legacy else "current"
    try:
        size = (int(doc["width"]), int(doc["height"]))
    except (KeyError, TypeError, ValueError):
        raise FormatError("project lacks integer 'width' and 'height'", path=p) from None
    n = len(raw_images)
    spheres = []
    for k, s in enumerate(doc.get("spheres") or []):
        sp = _sphere(s, n, refit=not legacy, k=k, warn=warn)
        if sp is not None:
            spheres.append(sp)
    dome = doc.get("dome") or {}
    if legacy and any(dome.get(key) for key in ("directions", "positions", "ledAdjust")):
        warn("legacy dome arrays are not empty; ignored (the legacy writer copies x into y "
             "and z)")
    if doc.get("whitess"):
        warn("'whitess' white markers present; Relight does not read them back (ignored)")

    dome_dirs = [] if legacy else [_xyz(o) for o in dome.get("directions") or []]
    images = []
    for i, e in enumerate(raw_images):
        if not isinstance(e, dict) or "filename" not in e:
            raise FormatError(f"images[{i}] has no filename", path=p)
        if legacy:
            d = _none_if_zero(_xyz(e.get("direction", [0, 0, 0])))
        elif i < len(dome_dirs):
            d = _none_if_zero(dome_dirs[i])
        else:
            d = _mean_direction([s.directions[i] for s in spheres])
        images.append((str(e["filename"]), d, bool(e.get("skip", False))))
    folder = p.parent / str(doc.get("folder", "."))
    hidden = [str(e["filename"]) for e in raw_images if e.get("visible", True) is False]
    return RelightProject(size, images, spheres, schema, folder, messages, hidden)


def _mean_direction(rows: list[np.ndarray]) -> np.ndarray | None:
    ok = [r for r in rows if np.all(np.isfinite(r))]
    if not ok:
        return None
    return _none_if_zero(list(np.mean(ok, axis=0)))
