"""Per-sphere highlights and light directions at given drift offsets (the entry point
calls these once at the graph's drifts and again at the refined ones)."""

from __future__ import annotations

import numpy as np

from calibration.highlights import Highlight, find_highlights
from calibration.reflection import (
    direction_uncertainty_deg,
    directions_orthographic,
    directions_perspective,
    sphere_normals,
)
from calibration.scan import StackScan
from calibration.spheres import Sphere


def sphere_highlights(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray, opt
                      ) -> list[list[Highlight]]:
    """Highlights of every sphere, searched where it sits in each frame (``shifts`` (N, 2),
    the drift); positions in each frame's own pixels."""
    offs = shifts if np.any(shifts) else None
    return [find_highlights(scan, s, max_tilt_deg=opt.max_tilt_deg, offsets_px=offs)
            for s in spheres]


def sphere_directions(spheres: list[Sphere], all_hl: list[list[Highlight]], shifts: np.ndarray,
                      n: int, f_px: float | None, size_px: tuple[int, int], *,
                      cones=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(S, N, 3) directions, (S, N) uncertainties (deg), (S, N, 3) normals from the
    highlights mapped to frame 1's grid by ``shifts`` (N, 2). With a pinhole camera,
    ``cones`` (one :class:`calibration.silhouette.SphereCone` or None per sphere) place each
    sphere by the cone fitted to its rim."""
    s_count = len(spheres)
    dirs = np.full((s_count, n, 3), np.nan)
    unc = np.full((s_count, n), np.inf)
    normals = np.full((s_count, n, 3), np.nan)
    for k, s in enumerate(spheres):
        hl = all_hl[k]
        ok = np.array([h.position_px is not None for h in hl])
        if not ok.any():
            continue
        pos = np.array([h.position_px for h in hl if h.position_px is not None])
        pos = pos - shifts[ok]
        if f_px is not None:
            cone = cones[k] if cones else None
            dirs[k, ok] = directions_perspective(
                s.center_px if cone is None else cone.axis_px, s.radius_px, pos,
                size_px=size_px, f_px=f_px,
                half_angle_rad=None if cone is None else cone.half_angle_rad)
        else:
            dirs[k, ok] = directions_orthographic(s.center_px, s.radius_px, pos)
        normals[k, ok] = sphere_normals(s.center_px, s.radius_px, pos)
        sig = np.array([h.sigma_px for h in hl if h.position_px is not None])
        unc[k, ok] = direction_uncertainty_deg(
            s.center_px, s.radius_px, pos, highlight_sigma_px=sig,
            center_sigma_px=s.center_sigma_px, radius_sigma_px=s.radius_sigma_px)
    return dirs, unc, normals
