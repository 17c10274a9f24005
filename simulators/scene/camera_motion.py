"""A camera that rolls, zooms and shifts between frames, applied to rendered frames.

The renderer's ``--drift`` moves each frame by an exact sub-pixel shift; a camera that
rolls or changes its scale moves the content by different amounts across the frame. This
resamples frames already written (16-bit PNG, linear) by one similarity per frame about the
frame centre, frame 1 left alone, and returns the maps (the truth of the motion).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np

__all__ = ["move_camera", "registration_error_px", "similarity"]


def similarity(roll_deg: float, scale: float, shift_px, centre_px) -> np.ndarray:
    """(2, 3): the map ``p → s·R(θ)·(p − c) + c + t`` of frame 1's pixels onto a frame's
    (roll counter-clockwise as displayed, v down)."""
    th = np.radians(roll_deg)
    r = scale * np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    c = np.asarray(centre_px, np.float64)
    return np.column_stack([r, c - r @ c + np.asarray(shift_px, np.float64)])


def move_camera(frames_dir: str | Path, out_dir: str | Path, *, roll_deg: float,
                scale_pct: float, shift_px: float, seed: int = 5) -> np.ndarray:
    """Write ``frames_dir``'s PNG frames (and the ``lights.lp`` beside them or in the folder
    above, as ``rtiacq simulate`` writes it) to ``out_dir``, every frame
    after the first moved by a random similarity about the frame centre: roll uniform in
    ±``roll_deg``, scale in ±``scale_pct`` %, shift in ±``shift_px`` per axis (Lanczos-4,
    edges reflected). Returns the (N, 2, 3) maps of frame 1's pixels onto each frame's."""
    src, out = Path(frames_dir), Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    maps = []
    for i, p in enumerate(sorted(src.glob("*.png"))):
        a = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        h, w = a.shape[:2]
        th, sc, t = rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1, 2)
        m = (similarity(th * roll_deg, 1 + sc * scale_pct / 100, t * shift_px,
                        ((w - 1) / 2, (h - 1) / 2)) if i else similarity(0, 1, (0, 0), (0, 0)))
        maps.append(m)
        moved = cv2.warpAffine(a.astype(np.float32), m, (w, h), flags=cv2.INTER_LANCZOS4,
                               borderMode=cv2.BORDER_REFLECT101)
        cv2.imwrite(str(out / p.name), np.clip(np.rint(moved), 0, 65535).astype(np.uint16))
    for lp in (src / "lights.lp", src.parent / "lights.lp"):  # beside the frames, or above
        if lp.is_file():
            shutil.copy(lp, out / "lights.lp")
            break
    return np.array(maps)


def registration_error_px(warps: np.ndarray, maps: np.ndarray, points_px) -> np.ndarray:
    """(N,) per frame, the largest distance over ``points_px`` (frame 1's pixels) between a
    point and where ``warps`` (each frame's pixel to frame 1's, ``alignment.warps``) put the
    pixel that the true map moved it to."""
    p = np.asarray(points_px, np.float64).reshape(-1, 2)
    q = np.einsum("nij,kj->nki", maps[:, :, :2], p) + maps[:, None, :, 2]
    back = np.einsum("nij,nkj->nki", warps[:, :, :2], q) + warps[:, None, :, 2]
    return np.linalg.norm(back - p[None], axis=2).max(axis=1)
