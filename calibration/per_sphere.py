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
from calibration.silhouette import sphere_outlines
from calibration.spheres import Sphere
from rtiacq.core.geometry import image_centre_px


def search_tilt_deg(sphere: Sphere, max_tilt_deg: float, f_px: float | None,
                    size_px: tuple[int, int]) -> float:
    """The normal tilt up to which a sphere's highlight is searched.

    ``max_tilt_deg`` is measured from the sphere's own line of sight. Under a pinhole camera
    that line is ``θ`` off the optical axis, so a light at a given elevation above the base
    plane mirrors on the far side at up to ``θ/2`` more tilt: the search disc grows by that
    (a 10° light seen 19° off axis sits at 49.6°, on the rim of a 50° disc, and the disc
    clipped its highlight by ~1 px).
    """
    if f_px is None:
        return max_tilt_deg
    cu, cv = image_centre_px(size_px)
    off_axis = np.degrees(np.arctan2(np.hypot(sphere.center_px[0] - cu,
                                              sphere.center_px[1] - cv), f_px))
    return float(min(max_tilt_deg + off_axis / 2.0, 75.0))


def sphere_highlights(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray, opt,
                      f_px: float | None = None, *,
                      cones: dict | None = None) -> list[list[Highlight]]:
    """Highlights of every sphere, searched where it sits in each frame (``shifts``: the
    drift, (N, 2), or each sphere's own, (S, N, 2)) within :func:`search_tilt_deg`;
    positions in each frame's own pixels. With a pinhole camera the search region follows
    the rim's cone (:func:`calibration.silhouette.sphere_cones`, ``cones`` its cache): off
    axis the rim is an ellipse reaching past the circle."""
    shifts = np.asarray(shifts, np.float64)
    per = shifts if shifts.ndim == 3 else [shifts] * len(spheres)
    outlines = sphere_outlines(scan, spheres, f_px, cache=cones, n=180, shifts_px=shifts)
    return [find_highlights(scan, s, offsets_px=offs if np.any(offs) else None,
                            max_tilt_deg=search_tilt_deg(s, opt.max_tilt_deg, f_px,
                                                         scan.size_px),
                            outline_px=outline)
            for s, offs, outline in zip(spheres, per, outlines, strict=True)]


def sphere_directions(spheres: list[Sphere], all_hl: list[list[Highlight]], shifts: np.ndarray,
                      n: int, f_px: float | None, size_px: tuple[int, int], *,
                      cones=None, warps: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(S, N, 3) directions, (S, N) uncertainties (deg), (S, N, 3) normals from the
    highlights mapped to frame 1's grid by ``shifts`` (N, 2), or by ``warps`` (N, 2, 3,
    each frame's pixel to frame 1's) when given. With a pinhole camera, ``cones`` (one
    :class:`calibration.silhouette.SphereCone` or None per sphere) place each sphere by the
    cone fitted to its rim."""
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
        if warps is None:
            pos = pos - shifts[ok]
        else:
            w = np.asarray(warps, np.float64)[ok]
            pos = np.einsum("nij,nj->ni", w[:, :, :2], pos) + w[:, :, 2]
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
