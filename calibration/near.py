"""Near lights: 3D positions by ray intersection and per-pixel light fields (§1f).

Scene axes: origin at the image centre on the base plane, x right, y up, z toward the
camera, in pixels (multiply by mm per pixel for mm). A sphere rests on the base plane, so its
centre is at height ``radius``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtiacq.core.geometry import angle_between_deg, uv_to_xy
from rtiacq.core.lightfield import LightField


@dataclass(frozen=True)
class Positions:
    """Least-squares light positions (N, 3) px (NaN where fewer than 2 rays), the RMS angle
    between each ray and the direction from its origin to the position (``residual_deg``),
    and ``conditioning`` = λ_max/λ_min of the normal matrix."""

    positions_px: np.ndarray
    residual_deg: np.ndarray
    conditioning: np.ndarray
    far: np.ndarray

    @property
    def median_residual_deg(self) -> float | None:
        """How closely the rays meet: the median of ``residual_deg`` over the frames with
        two or more rays; None where there is none."""
        ok = np.isfinite(self.residual_deg)
        return float(np.median(self.residual_deg[ok])) if ok.any() else None


def reflection_points_px(center_px, radius_px: float, normals: np.ndarray,
                         size_px: tuple[int, int]) -> np.ndarray:
    """Scene points (N, 3) px where the highlights are reflected (sphere centre at z = r)."""
    x, y = uv_to_xy(center_px[0], center_px[1], size_px)
    c = np.array([float(x), float(y), float(radius_px)])
    return c[None, :] + radius_px * np.asarray(normals, dtype=np.float64)


def ray_origins(spheres, normals: np.ndarray, size_px: tuple[int, int]) -> np.ndarray:
    """(S, N, 3) px where each sphere's ray to each frame's light leaves it: the highlight's
    reflection point (:func:`reflection_points_px`) for the normals (S, N, 3)."""
    return np.stack([reflection_points_px(s.center_px, s.radius_px, normals[k], size_px)
                     for k, s in enumerate(spheres)])


def light_rays(spheres, normals: np.ndarray, directions: np.ndarray,
               size_px: tuple[int, int]) -> Positions:
    """The spheres' rays to each frame's light (:func:`ray_origins`, ``directions``
    (S, N, 3)) intersected by least squares (:func:`intersect_rays`)."""
    return intersect_rays(ray_origins(spheres, normals, size_px), directions)


def intersect_rays(origins: np.ndarray, directions: np.ndarray) -> Positions:
    """Point nearest to S rays for each of N lights.

    Parameters
    ----------
    origins, directions : (S, N, 3); NaN rows are skipped.
    """
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    s_count, n = d.shape[:2]
    pos = np.full((n, 3), np.nan)
    res = np.full(n, np.nan)
    cond = np.full(n, np.inf)
    far = np.zeros(n, bool)
    for i in range(n):
        ok = np.all(np.isfinite(d[:, i]), axis=1) & np.all(np.isfinite(o[:, i]), axis=1)
        if ok.sum() < 2:
            continue
        li = d[ok, i] / np.linalg.norm(d[ok, i], axis=1, keepdims=True)
        oi = o[ok, i]
        proj = np.eye(3)[None] - li[:, :, None] * li[:, None, :]
        m = proj.sum(axis=0)
        b = np.einsum("sij,sj->i", proj, oi)
        ev = np.linalg.eigvalsh(m)
        cond[i] = ev[-1] / max(ev[0], 1e-300)
        far[i] = ev[0] < 1e-4 * ok.sum()
        x = np.linalg.solve(m + 1e-9 * np.eye(3), b)
        if x[2] < 0:
            x = -x
        pos[i] = x
        ang = angle_between_deg(x[None] - oi, li)
        res[i] = float(np.sqrt(np.mean(ang ** 2)))
    return Positions(pos, res, cond, far)


def _normalise_intensity(k: np.ndarray, centre_k: np.ndarray) -> np.ndarray:
    med = float(np.nanmedian(centre_k))
    return k / med if med > 0 else k


def near_lightfield(frames: list[str], positions_px: np.ndarray, size_px: tuple[int, int], *,
                    grid: int = 17, gain: np.ndarray | None = None) -> LightField:
    """Per-pixel directions and 1/d² factors on the base plane from 3D positions (px).

    ``intensity`` is ``(1/d²)·gain``, normalised to a median of 1 over the frames at the
    image centre.
    """
    gu, gv = LightField.grid_nodes(size_px, grid)
    uu, vv = np.meshgrid(gu, gv)
    x, y = uv_to_xy(uu, vv, size_px)
    p = np.stack([x, y, np.zeros_like(x)], axis=-1)
    pos = np.asarray(positions_px, dtype=np.float64)
    vec = pos[:, None, None, :] - p[None]
    dist = np.linalg.norm(vec, axis=-1)
    dirs = vec / dist[..., None]
    k = 1.0 / dist ** 2
    kc = 1.0 / np.sum(pos ** 2, axis=1)
    if gain is not None:
        k = k * np.asarray(gain)[:, None, None]
        kc = kc * np.asarray(gain)
    k = _normalise_intensity(k, kc)
    return LightField(list(frames), gu, gv, dirs.astype(np.float32), k.astype(np.float32))


def affine_lightfield(frames: list[str], sphere_centers_px: np.ndarray, directions: np.ndarray,
                      size_px: tuple[int, int], *, grid: int = 17) -> LightField:
    """RTITool's per-pixel interpolation: per light and component an affine function of
    (u, v) fitted to the sphere centres, then normalised (§1f). Needs ≥ 3 spheres per light;
    a light seen by fewer keeps its mean direction everywhere.

    Parameters
    ----------
    sphere_centers_px : (S, 2); directions : (S, N, 3) NaN where missing.
    """
    gu, gv = LightField.grid_nodes(size_px, grid)
    uu, vv = np.meshgrid(gu, gv)
    c = np.asarray(sphere_centers_px, dtype=np.float64)
    d = np.asarray(directions, dtype=np.float64)
    n = d.shape[1]
    out = np.empty((n, grid, grid, 3))
    design_grid = np.stack([uu, vv, np.ones_like(uu)], axis=-1)
    for i in range(n):
        ok = np.all(np.isfinite(d[:, i]), axis=1)
        if ok.sum() >= 3:
            a = np.column_stack([c[ok, 0], c[ok, 1], np.ones(ok.sum())])
            coef, *_ = np.linalg.lstsq(a, d[ok, i], rcond=None)
            f = design_grid @ coef
        else:
            m = np.nanmean(d[ok, i], axis=0) if ok.any() else np.array([0.0, 0.0, 1.0])
            f = np.broadcast_to(m, (grid, grid, 3))
        out[i] = f / np.linalg.norm(f, axis=-1, keepdims=True)
    k = np.ones((n, grid, grid), np.float32)
    return LightField(list(frames), gu, gv, out.astype(np.float32), k)


def lp_directions_from_positions(positions_px: np.ndarray) -> np.ndarray:
    """Direction from the image centre on the base plane to each position (N, 3)."""
    p = np.asarray(positions_px, dtype=np.float64)
    return p / np.linalg.norm(p, axis=1, keepdims=True)


def near_field(positions: Positions, fused: np.ndarray, names: list[str],
               size_px: tuple[int, int], grid: int) -> LightField:
    """The per-pixel light field of the light positions (:func:`light_rays`).

    ``fused`` (N, 3) the fused directions: a lit frame with fewer than two rays gets its
    fused direction at the median distance, an unlit one the zenith (its field is never
    used).
    """
    ok = np.isfinite(positions.positions_px[:, 0])
    lit = np.isfinite(fused[:, 0])
    fill = positions.positions_px.copy()
    if (~ok & lit).any():
        med_r = float(np.nanmedian(np.linalg.norm(positions.positions_px[ok], axis=1)))
        fill[~ok & lit] = fused[~ok & lit] * med_r
    fill[~lit] = np.array([0.0, 0.0, 1.0]) * float(np.nanmedian(
        np.linalg.norm(fill[lit], axis=1)))
    return near_lightfield(names, fill, size_px, grid=grid)
