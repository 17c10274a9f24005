"""Frames that clip the background beside a sphere's rim (CALIBRATION.md §1a).

A background clipped beside the sphere (a metal lit towards the camera) ends the rim's step
early, on the sphere's side. In the linear mean over the stack, a rim's silhouette on a
dark or metallic background, the few frames that do so are far the brightest and
dominate: the rim is read inward. :func:`unclipped_frames` names the frames to read it
without.
"""

from __future__ import annotations

import numpy as np

#: frames kept for an unclipped silhouette, at least: below this share of the stack there
#: is none
MIN_UNCLIPPED_SHARE = 0.3

#: a frame clips the rim where at least this share of the ring beside it is clipped: a lit
#: metal background clips 45–80 % of it (sweep scenes 2_5, 2_16, 2_33, 2_39), glints on a
#: sphere a few per cent (the real coin's glass balls: 10 % at most, mostly under 2 %)
CLIPPED_RING_SHARE = 0.2


def clipped_code(full_scale: float) -> int:
    """The stored level from which a pixel counts as clipped (98 % of ``full_scale``)."""
    return int(np.ceil(0.98 * full_scale))


def unclipped_frames(native: np.ndarray, center, radius_px: float, top_code: int
                     ) -> np.ndarray | None:
    """Indices of the frames of a crop stack (N, h, w) that leave the rim's ring (0.95–1.3
    radii about ``center``, crop pixels) unclipped (:data:`CLIPPED_RING_SHARE`; clipped:
    ``≥ top_code``); None when every frame does (nothing to drop) or when fewer than
    :data:`MIN_UNCLIPPED_SHARE` of them do.

    Sweep scene 2_33, black spheres on gold: 4 of 48 frames clip; on every frame the
    radius reads −0.34 px (lights 0.66° off), without them +0.08 px (0.16°)."""
    h, w = native.shape[1:]
    yy, xx = np.mgrid[0:h, 0:w]
    rr = np.hypot(xx - center[0], yy - center[1]) / max(radius_px, 1e-9)
    ring = (rr >= 0.95) & (rr <= 1.3)
    if not ring.any():
        return None
    free = np.nonzero((native[:, ring] >= top_code).mean(axis=1) < CLIPPED_RING_SHARE)[0]
    if len(free) == len(native) or len(free) < max(3, MIN_UNCLIPPED_SHARE * len(native)):
        return None
    return free
