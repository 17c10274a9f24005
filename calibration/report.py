"""Report images: one overlay per sphere (fitted rim, every highlight labelled by frame) and
the light map (hemisphere seen from above, each light a dot labelled by frame, coloured by
its uncertainty). The one module of ``calibration`` that writes files."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from calibration.silhouette import sphere_outlines
from calibration.spheres import crop_box
from rtiacq.core.imagewrite import write_image

_SUB = 16  # fixed-point shift for sub-pixel drawing


def _colour(unc_deg: float) -> tuple[int, int, int]:
    """RGB: green (≤ 0.2°) → yellow → red (≥ 1°); grey when unknown."""
    if not np.isfinite(unc_deg):
        return (160, 160, 160)
    t = float(np.clip((unc_deg - 0.2) / 0.8, 0, 1))
    return (int(255 * min(1, 2 * t)), int(255 * min(1, 2 * (1 - t))), 0)


def overlay_inputs(scan, spheres, f_px: float | None, cones: dict, *,
                   shifts_px: np.ndarray | None = None) -> dict:
    """{sphere id: (the stack's max over its crop, the crop's origin (u0, v0), the rim used
    as (K, 2) points or None for the circle)}: with a pinhole camera the rim is the outline
    of the cone the directions used (``cones``: the cache of
    :func:`calibration.silhouette.sphere_cones`, ``shifts_px`` the drift it was read at)."""
    out = {}
    for s, rr in zip(spheres, sphere_outlines(scan, spheres, f_px, cache=cones, n=360,
                                              shifts_px=shifts_px), strict=True):
        outline = None
        if rr is not None:
            ang = np.linspace(0.0, 2 * np.pi, len(rr), endpoint=False)
            outline = np.column_stack([s.center_px[0] + np.cos(ang) * rr,
                                       s.center_px[1] + np.sin(ang) * rr])
        reach = s.radius_px if rr is None else float(rr.max())
        box = crop_box(s.center_px, reach, scan.size_px, margin=1.2)
        out[s.id] = (scan.crop_stack(box).max(axis=0), (box[0], box[1]), outline)
    return out


def sphere_overlay(crop_gray: np.ndarray, origin_px, sphere, highlights, names,
                   uncertainty_deg, outline_px: np.ndarray | None = None) -> np.ndarray:
    """(h, w, 3) uint8 RGB overlay of one sphere: its max image, rim (the fitted circle, or
    ``outline_px`` (K, 2), a pinhole camera's cone) and labelled highlights."""
    g = crop_gray.astype(np.float64)
    g = (255 * (g - g.min()) / max(g.max() - g.min(), 1e-9)).astype(np.uint8)
    img = cv2.cvtColor(g, cv2.COLOR_GRAY2RGB)
    scale = max(1, int(round(600 / max(img.shape[:2]))))
    img = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    u0, v0 = origin_px

    def pt(u, v):
        return (int(round(((u - u0) * scale + (scale - 1) / 2) * _SUB)),
                int(round(((v - v0) * scale + (scale - 1) / 2) * _SUB)))

    cu, cv = sphere.center_px
    if outline_px is None:
        cv2.circle(img, pt(cu, cv), int(round(sphere.radius_px * scale * _SUB)), (255, 0, 0),
                   1, cv2.LINE_AA, 4)
    else:
        poly = np.array([pt(u, v) for u, v in outline_px], np.int32).reshape(-1, 1, 2)
        cv2.polylines(img, [poly], True, (255, 0, 0), 1, cv2.LINE_AA, 4)
    cv2.drawMarker(img, tuple(int(round(x / _SUB)) for x in pt(cu, cv)), (255, 0, 0),
                   cv2.MARKER_CROSS, 10, 1)
    for h in highlights:
        if h.position_px is None:
            continue
        p = pt(*h.position_px)
        col = _colour(uncertainty_deg[h.frame])
        cv2.circle(img, p, 3 * _SUB, col, 1, cv2.LINE_AA, 4)
        q = (int(p[0] / _SUB) + 4, int(p[1] / _SUB) - 4)
        cv2.putText(img, str(h.frame + 1), q, cv2.FONT_HERSHEY_SIMPLEX, 0.35, col, 1,
                    cv2.LINE_AA)
    return img


def light_map(directions: np.ndarray, uncertainty_deg: np.ndarray, *, size: int = 600
              ) -> np.ndarray:
    """(size, size, 3) uint8: the hemisphere from above (x right, y up), lights as dots."""
    img = np.full((size, size, 3), 20, np.uint8)
    c = size / 2.0
    r = 0.46 * size
    for e in (0, 30, 60):
        cv2.circle(img, (int(c), int(c)), int(r * np.cos(np.radians(e))), (90, 90, 90), 1,
                   cv2.LINE_AA)
    for i, d in enumerate(np.asarray(directions)):
        if not np.all(np.isfinite(d)):
            continue
        p = (int(round(c + r * d[0])), int(round(c - r * d[1])))
        col = _colour(float(uncertainty_deg[i]))
        cv2.circle(img, p, 5, col, -1, cv2.LINE_AA)
        cv2.putText(img, str(i + 1), (p[0] + 6, p[1] - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                    (230, 230, 230), 1, cv2.LINE_AA)
    return img


def write_report(res, folder: str | os.PathLike, *, scan=None) -> None:
    """``sphere_K.png`` per sphere and ``lightmap.png`` into ``folder``."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    crops = getattr(res, "overlays", None) or {}
    for k, s in enumerate(res.spheres):
        crop, origin, outline = crops.get(s.id, (None, None, None))
        if crop is None:
            box = crop_box(s.center_px, s.radius_px, res.size_px, margin=1.2)
            crop = np.zeros((box[3] - box[1], box[2] - box[0]), np.uint8)
            origin = (box[0], box[1])
        img = sphere_overlay(crop, origin, s, res.highlights[k], res.frames,
                             res.sphere_uncertainty_deg[k], outline)
        write_image(out / f"sphere_{s.id}.png", img, bits=8)
    write_image(out / "lightmap.png", light_map(res.lights.directions,
                                                res.lights.uncertainty_deg), bits=8)
