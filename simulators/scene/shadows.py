"""Cast shadows of the height field by vectorised horizon sweeps.

Directional light: the height map is resampled on a grid rotated to the light's azimuth
(rows run toward the light), ``q = h − a · rise`` (``a`` px toward the light, ``rise`` the
ray's climb per px), and a reverse cumulative maximum along each row gives, for every sample,
the highest blocker ahead of it. A pixel is in cast shadow when that horizon, interpolated
back to the pixel, lies above its own ``q``.

Near light (a point at height ``Lz`` over the foot point F): on a polar grid around F the
ray from a pixel at distance ρ to the LED passes under terrain at ρ' < ρ exactly when
``(Lz − h(ρ'))/ρ' < (Lz − h(ρ))/ρ``, so a cumulative minimum along ρ decides it.

Outside the frame the base plane is flat (height 0). Spheres do not cast shadows here.
"""

from __future__ import annotations

import cv2
import numpy as np

from rtiacq.core.geometry import xy_to_uv

#: a blocker must rise this far (mm) above the ray to count (absorbs interpolation noise)
EPS_MM = 1e-4


def cast_shadow_directional(height_mm: np.ndarray, direction: np.ndarray, *,
                            mm_per_px: float) -> np.ndarray:
    """Cast-shadow mask (H, W) bool for a directional light (x right, y up, z up)."""
    h, w = height_mm.shape
    lx, ly, lz = (float(c) for c in direction)
    rho = np.hypot(lx, ly)
    if lz <= 0:
        return np.ones((h, w), bool)
    hf = np.ascontiguousarray(height_mm, dtype=np.float32)
    box = None if rho < 1e-9 else _relief_box(hf)
    if box is None:
        return np.zeros((h, w), bool)
    rise = mm_per_px * lz / rho                       # mm per px toward the light
    du, dv = lx / rho, -ly / rho                      # toward the light, image axes
    pu, pv = -dv, du
    cu, cv = (w - 1) / 2, (h - 1) / 2
    # only rays that cross the relief's bounding box can be shadowed; the canvas runs from
    # the frame's far side (a0) to just past the box on the light's side (a1)
    c0, c1, r0, r1 = box
    bu = np.array([c0, c1, c0, c1]) - cu
    bv = np.array([r0, r0, r1, r1]) - cv
    ca, cb = bu * du + bv * dv, bu * pu + bv * pv
    a0 = -int(np.ceil(np.hypot(w, h) / 2)) - 2
    a1 = int(np.ceil(ca.max())) + 2
    b0, b1 = int(np.floor(cb.min())) - 2, int(np.ceil(cb.max())) + 2
    size = (a1 - a0 + 1, b1 - b0 + 1)
    # canvas (col, row) = (a − a0, b − b0) samples the frame at c + a·d + b·p
    to_frame = np.array([[du, pu, cu + a0 * du + b0 * pu], [dv, pv, cv + a0 * dv + b0 * pv]])
    hr = cv2.warpAffine(hf, to_frame, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    a = (np.arange(a0, a1 + 1, dtype=np.float32)) * np.float32(rise)
    hr -= a[None, :]                                  # q = h − a · rise
    ahead = np.maximum.accumulate(hr[:, ::-1], axis=1)[:, ::-1]
    horizon = np.empty_like(hr)
    horizon[:, :-1] = ahead[:, 1:]                    # strictly ahead of each sample
    horizon[:, -1] = -1e6
    to_canvas = np.array([[du, dv, -cu * du - cv * dv - a0], [pu, pv, -cu * pu - cv * pv - b0]])
    hz = cv2.warpAffine(horizon, to_canvas, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=-1e6)
    pa = (((np.arange(w) - cu) * du)[None, :] + ((np.arange(h) - cv) * dv)[:, None])
    own = hf - (pa * rise).astype(np.float32)
    return hz > own + np.float32(EPS_MM)


def cast_shadow_near(height_mm: np.ndarray, position_mm: np.ndarray, *,
                     mm_per_px: float) -> np.ndarray:
    """Cast-shadow mask (H, W) bool for a point light at ``position_mm`` (scene mm)."""
    h, w = height_mm.shape
    lx, ly, lz = (float(c) for c in position_mm)
    if lz <= 0:
        return np.ones((h, w), bool)
    hf = np.ascontiguousarray(height_mm, dtype=np.float32)
    box = _relief_box(hf)
    if box is None:
        return np.zeros((h, w), bool)
    cu, cv = (w - 1) / 2, (h - 1) / 2
    fu, fv = cu + lx / mm_per_px, cv - ly / mm_per_px      # foot point, px
    # shadows start at the relief's bounding box and run out to the frame's far corner
    bx0, bx1, by0, by1 = box[0] - 1.0, box[1] + 1.0, box[2] - 1.0, box[3] + 1.0
    box = np.array([[bx0, by0], [bx1, by0], [bx0, by1], [bx1, by1]]) - [fu, fv]
    frame = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
    rho_max = float(np.hypot(*(frame - [fu, fv]).T).max()) + 2
    inside = bx0 - 2 <= fu <= bx1 + 2 and by0 - 2 <= fv <= by1 + 2
    if inside:
        rho_min = 0.5
        t0, t1 = -np.pi, np.pi + 2.0 / rho_max
        tc = 0.0
    else:
        rho_min = max(0.5, float(np.hypot(np.clip(fu, bx0, bx1) - fu,
                                          np.clip(fv, by0, by1) - fv)) - 2)
        tc = float(np.arctan2(0.5 * (by0 + by1) - fv, 0.5 * (bx0 + bx1) - fu))
        trel = _wrap(np.arctan2(box[:, 1], box[:, 0]) - tc)
        t0, t1 = tc + trel.min() - 2.0 / rho_max, tc + trel.max() + 2.0 / rho_max
    n_r = int(np.ceil(rho_max - rho_min)) + 2
    n_t = int(np.ceil((t1 - t0) * rho_max)) + 2
    rr = (rho_min + np.arange(n_r)).astype(np.float32)
    tt = t0 + (t1 - t0) * np.arange(n_t) / (n_t - 1)
    map_u = np.float32(fu) + np.cos(tt).astype(np.float32)[:, None] * rr[None, :]
    map_v = np.float32(fv) + np.sin(tt).astype(np.float32)[:, None] * rr[None, :]
    hp = cv2.remap(hf, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                   borderValue=0)
    tan = (np.float32(lz) - hp) / (rr * np.float32(mm_per_px))[None, :]
    before = np.minimum.accumulate(tan, axis=1)
    horizon = np.empty_like(tan)
    horizon[:, 1:] = before[:, :-1]
    horizon[:, 0] = np.float32(1e30)
    du = (np.arange(w, dtype=np.float32) - np.float32(fu))[None, :]
    dv = (np.arange(h, dtype=np.float32) - np.float32(fv))[:, None]
    prho = np.sqrt(du * du + dv * dv)
    pth = np.arctan2(dv, du)
    if not inside:
        pth = np.float32(tc) + _wrap(pth - np.float32(tc))
    col = prho - np.float32(rho_min)
    row = (pth - np.float32(t0)) * np.float32((n_t - 1) / (t1 - t0))
    hz = cv2.remap(horizon, col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                   borderValue=1e30)
    dist = np.maximum(prho * np.float32(mm_per_px), np.float32(1e-9))
    own = (np.float32(lz) - hf) / dist
    # compare as heights: (own − hz) · ρ is how far the blocker rises above the ray
    return (own - hz) * dist > EPS_MM


def _relief_box(hf: np.ndarray) -> tuple[int, int, int, int] | None:
    """Inclusive pixel bounds ``(col0, col1, row0, row1)`` of the non-zero heights, or None
    where the height map is flat."""
    raised = hf != 0
    rows = np.flatnonzero(np.any(raised, axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(np.any(raised, axis=0))
    return int(cols[0]), int(cols[-1]), int(rows[0]), int(rows[-1])


def _wrap(a):
    """Angles into [−π, π)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def sphere_shadow_box(centre_mm: np.ndarray, radius_mm: float, *, light_dir: np.ndarray | None,
                      light_pos_mm: np.ndarray | None, z_range_mm: tuple[float, float],
                      size_px: tuple[int, int], mm_per_px: float, margin_px: int = 2
                      ) -> tuple[int, int, int, int] | None:
    """Pixel box ``(u0, v0, u1, v1)`` that holds a sphere's cast shadow on heights in
    ``z_range_mm`` (the sphere's bounding cube projected from the light), or None."""
    corners = centre_mm + radius_mm * np.array([[sx, sy, sz] for sx in (-1, 1)
                                                for sy in (-1, 1) for sz in (-1, 1)])
    pts = []
    for z0 in z_range_mm:
        if light_pos_mm is None:
            lx, ly, lz = light_dir
            if lz <= 1e-6:
                return None
            t = (corners[:, 2] - z0) / lz
            pts.append(corners[:, :2] - t[:, None] * np.array([lx, ly]))
        else:
            lp = np.asarray(light_pos_mm)
            if lp[2] <= corners[:, 2].max():
                return None
            s = (lp[2] - z0) / (lp[2] - corners[:, 2])
            pts.append(lp[:2] + (corners[:, :2] - lp[:2]) * s[:, None])
    xy = np.concatenate(pts)
    w, h = size_px
    u, v = xy_to_uv(xy[:, 0], xy[:, 1], size_px, mm_per_px=mm_per_px)
    u0, u1 = max(0, int(np.floor(u.min())) - margin_px), min(w, int(np.ceil(u.max())) + margin_px + 1)
    v0, v1 = max(0, int(np.floor(v.min())) - margin_px), min(h, int(np.ceil(v.max())) + margin_px + 1)
    if u1 <= u0 or v1 <= v0:
        return None
    return u0, v0, u1, v1


def sphere_shadow(points_mm: np.ndarray, centre_mm: np.ndarray, radius_mm: float,
                  light_dirs: np.ndarray) -> np.ndarray:
    """True where the ray from each point along its light direction meets the sphere.

    ``points_mm`` (..., 3), ``light_dirs`` (3,) or (..., 3) unit vectors.
    """
    c = np.asarray(centre_mm, np.float64)
    if np.ndim(light_dirs) == 1:     # one direction: two mat-vec products, no (…, 3) temporaries
        ld = np.asarray(light_dirs, np.float64)
        oc_l = np.float32(c @ ld) - points_mm @ ld.astype(np.float32)
        oc2 = (np.float32(c @ c) - 2 * (points_mm @ c.astype(np.float32))
               + np.einsum("...k,...k->...", points_mm, points_mm))
        return (oc_l > 0) & (oc2 - oc_l * oc_l < np.float32(radius_mm * radius_mm))
    oc = (np.asarray(centre_mm, np.float32) - points_mm)
    tc = np.einsum("...k,...k->...", oc, np.broadcast_to(light_dirs, oc.shape))
    d2 = np.einsum("...k,...k->...", oc, oc) - tc * tc
    return (tc > 0) & (d2 < np.float32(radius_mm * radius_mm))
