"""Whether a circle around a highlight trail is a sphere's rim or its mirrored horizon.

A sphere that mirrors the base plane (chrome, or a small glossy one whose Fresnel band is
as strong as its rim) shows a strong concentric edge where the mirrored plane meets the
dark dome: the reflected horizon, about r/√2 from the centre. Taken for the rim, that
circle puts the lowest lights below the horizon, which no dome can; the true rim puts
none there. Spots are a trail's (u, v, frame) in the reduced stack's pixels.
"""

from __future__ import annotations

import numpy as np

from calibration.reflection import directions_orthographic, directions_perspective
from calibration.scan import StackScan

#: a highlight whose light would come from this far below the horizon (deg) shows that
#: a circle is not the rim, when a fraction of a trail's frames show it; "none" allows a
#: stray spot
_BELOW_HORIZON_DEG = 5.0
_HORIZON_FRAMES = 0.15
_HORIZON_NONE = 0.02


def spots_inside(trail: np.ndarray, centre, radius: float) -> np.ndarray:
    """(K,) bool: which of the trail's spots (u, v, frame) lie on the circle's disc (2 %
    slack for the rim's blur)."""
    return np.hypot(*(trail[:, :2] - centre).T) <= 1.02 * radius


def below_horizon(directions: np.ndarray) -> np.ndarray:
    """(...,) bool: unit light directions more than :data:`_BELOW_HORIZON_DEG` below the
    horizon, where no dome's light can be."""
    return np.asarray(directions)[..., 2] < -np.sin(np.radians(_BELOW_HORIZON_DEG))


def horizon_fractions(scan: StackScan, trail: np.ndarray, centre, radius: float,
                      f_px: float | None) -> tuple[float, float]:
    """If the circle (reduced pixels) were the sphere's rim: the fraction of the trail's
    frames with a spot in it whose every spot there gives a light more than
    :data:`_BELOW_HORIZON_DEG` below the horizon (orthographic camera, or pinhole with
    ``f_px``), and the fraction of all its frames whose spots all lie outside it.
    ``trail``: (K, 3) spots (u, v, frame)."""
    pts, frames = trail[:, :2], trail[:, 2]
    inside = spots_inside(trail, centre, radius)
    every = np.unique(frames)
    outside = len(np.setdiff1d(every, frames[inside])) / len(every)
    if not inside.any():
        return 0.0, outside
    c_full, r_full = scan.to_full(centre), radius * float(scan.scale)
    hl = scan.to_full(pts[inside])
    if f_px is None:
        dirs = directions_orthographic(c_full, r_full, hl)
    else:
        dirs = directions_perspective(c_full, r_full, hl, size_px=scan.size_px, f_px=f_px)
    fr = frames[inside]
    above = ~below_horizon(dirs)
    seen = np.unique(fr)
    return len(np.setdiff1d(seen, fr[above])) / len(seen), outside


def is_mirrored_horizon(below: float, outside: float) -> bool:
    """From a circle's :func:`horizon_fractions`: it puts the lights of
    :data:`_HORIZON_FRAMES` of the trail's frames below the horizon, and (almost) no frame's
    spots lie outside it (a drifting stack's spots spread past any circle)."""
    return outside <= _HORIZON_NONE and below >= _HORIZON_FRAMES


def clears_horizon(below: float) -> bool:
    """From a circle's fraction of frames below the horizon (:func:`horizon_fractions`):
    it puts (almost) no light there."""
    return below <= _HORIZON_NONE
