"""Spheres given by the user: ``SPHERES.json`` (INTERFACES.md §6) or a RelightLab ``.relight``
project (FORMATS.md §6)."""

from __future__ import annotations

import os
from pathlib import Path

from calibration.spheres import Sphere
from rtiacq.core.errors import FormatError


def read_spheres(path: str | os.PathLike, *, size_px: tuple[int, int] | None = None
                 ) -> tuple[Sphere, ...]:
    """Spheres from a ``SPHERES.json`` or a ``.relight`` project. A ``calibration.json``
    serves as a ``SPHERES.json``; its optional ``rim`` (``"edge"`` or ``"fresnel"``) says
    how the rim was read, for the cone of a pinhole camera.

    Raises
    ------
    FormatError
        Missing keys, non-positive radius, a sphere outside the frame.
    InputError
        The file is missing.
    """
    p = Path(path)
    if p.name.lower().endswith(".relight"):
        from rtiacq.core.relight_project import read_relight_project

        proj = read_relight_project(p)
        out = tuple(Sphere(k + 1, (float(s.center_px[0]), float(s.center_px[1])),
                           float(s.radius_px), "black", source="relight")
                    for k, s in enumerate(proj.spheres))
        if not out:
            raise FormatError("the project has no fitted sphere", path=p)
        return _check(out, p, size_px)
    from rtiacq.core.jsonio import read_json

    doc = read_json(p)
    items = doc.get("spheres")
    if not isinstance(items, list) or not items:
        raise FormatError('expected {"spheres": [{"center_px": [u, v], "radius_px": r}]}',
                          path=p)
    out = []
    for k, s in enumerate(items):
        try:
            c = s["center_px"]
            sph = Sphere(k + 1, (float(c[0]), float(c[1])), float(s["radius_px"]),
                         str(s.get("kind", "black")), source="file",
                         rim=str(s.get("rim", "edge")))
        except (KeyError, TypeError, ValueError, IndexError):
            raise FormatError(f"sphere {k + 1} needs center_px [u, v] and radius_px",
                              path=p) from None
        if sph.kind not in ("black", "chrome"):
            raise FormatError(f"sphere {k + 1}: kind must be black or chrome", path=p)
        if sph.rim not in ("edge", "fresnel"):   # calibration.json's spheres say how
            raise FormatError(f"sphere {k + 1}: rim must be edge or fresnel", path=p)
        out.append(sph)
    return _check(tuple(out), p, size_px)


def _check(spheres: tuple[Sphere, ...], p: Path, size_px) -> tuple[Sphere, ...]:
    for s in spheres:
        if not s.radius_px > 2:
            raise FormatError(f"sphere {s.id}: radius_px must be > 2 px", path=p)
        if size_px is not None:
            w, h = size_px
            if not (0 <= s.center_px[0] < w and 0 <= s.center_px[1] < h):
                raise FormatError(f"sphere {s.id} centre ({s.center_px[0]:.0f}, "
                                  f"{s.center_px[1]:.0f}) is outside the {w}x{h} frames",
                                  path=p)
    return spheres
