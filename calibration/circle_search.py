"""Searching the circle with the strongest radial edge around a point (CALIBRATION.md §1a):
the coarse step of sphere detection, before rays on full-resolution crops refine it.

The edge maps are the x and y gradients of an image, normalised by its 99th-percentile
gradient magnitude (:func:`radial_grad_maps`); a circle's score is read from one or more
such maps at once, in the maps' pixels.
"""

from __future__ import annotations

import cv2
import numpy as np


def radial_grad_maps(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sm = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 1.0)
    gx = cv2.Sobel(sm, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(sm, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    mag = np.hypot(gx, gy)
    norm = float(np.percentile(mag, 99.0)) or 1.0
    return gx / norm, gy / norm


def edge_maps(mx: np.ndarray, med: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The edge maps of a stack's max and median images, taken on their logs: a rim is as
    strong against a dark background as against a bright one."""
    eps = 0.01 * max(float(np.percentile(mx, 99.5)), 1e-4)
    return [radial_grad_maps(np.log(mx + eps)), radial_grad_maps(np.log(med + eps))]


def without_disc(maps, centre, radius: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The edge maps with a disc zeroed (copies): a circle searched outside an edge that is
    known not to be the rim must not gain by running along it on one side (outside a
    chrome sphere's mirrored horizon, a circle slid 11 px off a 64 px sphere that way)."""
    h, w = maps[0][0].shape
    m = int(np.ceil(radius)) + 1
    u0, v0 = max(0, int(centre[0]) - m), max(0, int(centre[1]) - m)
    u1, v1 = min(w, int(centre[0]) + m + 1), min(h, int(centre[1]) + m + 1)
    yy, xx = np.mgrid[v0:v1, u0:u1]
    disc = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= radius ** 2
    out = []
    for gx, gy in maps:
        gx, gy = gx.copy(), gy.copy()
        gx[v0:v1, u0:u1][disc] = 0.0
        gy[v0:v1, u0:u1][disc] = 0.0
        out.append((gx, gy))
    return out


def circle_scores(maps, centres: np.ndarray, radii: np.ndarray, n_ang: int = 72) -> np.ndarray:
    """Score (C, R): mean over angles of the clipped radial gradient magnitude, plus a
    tie-break of at most 0.01.

    The clip (at the frame's 99th-percentile gradient) keeps one glint's edge from making a
    circle; but a small sphere's whole rim is above it, and so are the highlight spots that
    fill its disc in the max image: circles inside the rim or a few px off it then tie with
    it (the search drifted along such a tie 9 px off a 40 px sphere, or settled on a
    circle through the spots). The tie-break is the rim's consistency: in each of 8
    sectors the signed radial gradient keeps one sign along a rim (dark inside, or bright
    inside; the sign may change between sectors, against a background partly darker and
    partly brighter than the sphere) and cancels across spots: |sum| / sum of |values|.
    """
    ang = np.linspace(0, 2 * np.pi, n_ang, endpoint=False)
    ca, sa = np.cos(ang), np.sin(ang)
    uu = centres[:, 0, None, None] + radii[None, :, None] * ca[None, None, :]
    vv = centres[:, 1, None, None] + radii[None, :, None] * sa[None, None, :]
    best = None
    mu = uu.reshape(-1, n_ang).astype(np.float32)
    mv = vv.reshape(-1, n_ang).astype(np.float32)
    sectors = 8 if n_ang % 8 == 0 else 1
    for gx, gy in maps:
        sx = cv2.remap(gx, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        sy = cv2.remap(gy, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        signed = sx.reshape(uu.shape) * ca + sy.reshape(uu.shape) * sa
        by_sector = signed.reshape(*uu.shape[:2], sectors, -1)
        consistency = (np.abs(by_sector.sum(axis=3))
                       / (np.abs(by_sector).sum(axis=3) + 1e-9)).mean(axis=2)
        s = np.clip(np.abs(signed), 0, 1).mean(axis=2) + 0.01 * consistency
        best = s if best is None else np.maximum(best, s)
    return best


_MAX_SAMPLES_ROWS = 30000


def search_circle(maps, c0: np.ndarray, extent: float, r_lo: float, r_hi: float,
                  shape: tuple[int, int], *, max_step_px: float | None = None
                  ) -> tuple[np.ndarray, float, float]:
    """Coarse-to-fine search of the circle with the strongest radial edge, over centres
    within about ``extent`` of ``c0`` (first in steps of a quarter of that, at most
    ``max_step_px``) and radii ``r_lo``..``r_hi``."""
    half = 0.6 * extent + 2.0
    step = max(0.5, half / 4.0)
    if max_step_px is not None:
        step = min(step, max_step_px)
    rstep = max(0.5, r_lo / 20.0)
    centre = c0.astype(np.float64)
    radii = np.arange(r_lo, r_hi + rstep, rstep)
    score = 0.0
    r_best = float(radii[0])
    for _ in range(4):
        offs = np.arange(-half, half + 1e-9, step)
        cu, cv = np.meshgrid(centre[0] + offs, centre[1] + offs)
        cs = np.column_stack([cu.ravel(), cv.ravel()])
        per = max(1, _MAX_SAMPLES_ROWS // len(radii))  # remap's rows stay under 2^15
        sc = np.concatenate([circle_scores(maps, cs[k:k + per], radii, n_ang=48)
                             for k in range(0, len(cs), per)])
        ci, ri = np.unravel_index(np.argmax(sc), sc.shape)
        centre, r_best, score = cs[ci], float(radii[ri]), float(sc[ci, ri])
        half, step = 2 * step, step / 2.0
        radii = np.arange(max(r_lo, r_best - 2 * rstep), r_best + 2 * rstep + 1e-9, rstep / 2)
        rstep /= 2
    return centre, r_best, score
