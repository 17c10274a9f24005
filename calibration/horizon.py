"""Whether a circle around a highlight trail is a sphere's rim or its mirrored horizon.

A sphere that mirrors the base plane (chrome, or a small glossy one whose Fresnel band is
as strong as its rim) shows a strong concentric edge where the mirrored plane meets the
dark dome: the reflected horizon, about r/√2 from the centre. Taken for the rim, that
circle puts the lowest lights below the horizon, which no dome can; the true rim puts
none there. Spots are a trail's (u, v, frame) in the reduced stack's pixels.
"""

from __future__ import annotations

import numpy as np

from calibration.circle import fit_circle_kasa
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


def _stray(fraction: float, n_frames: int) -> bool:
    """At most :data:`_HORIZON_NONE` of a trail's ``n_frames`` frames, or one frame."""
    return fraction <= max(_HORIZON_NONE, 1.000001 / n_frames)


def is_mirrored_horizon(below: float, outside: float, n_frames: int) -> bool:
    """From a circle's :func:`horizon_fractions` for a trail of ``n_frames`` frames: it puts
    the lights of :data:`_HORIZON_FRAMES` of them below the horizon, and (almost) no frame's
    spots lie outside it (a drifting stack's spots spread past any circle). One frame may:
    a relief's glint mirrored on the ring between horizon and rim (1.18 r out on a 60 px
    chrome sphere, the only spot of its frame); the rim found further out must then hold
    it (:func:`holds_trail`)."""
    return _stray(outside, n_frames) and below >= _HORIZON_FRAMES


def holds_trail(outside: float) -> bool:
    """From a circle's fraction of frames whose spots all lie outside it
    (:func:`horizon_fractions`): (almost) none do. A glass ball's second highlight 2.5 r
    out in one of 38 frames (the real coin) keeps its inner circle."""
    return outside <= _HORIZON_NONE


def clears_horizon(below: float, n_frames: int) -> bool:
    """From a circle's fraction of frames below the horizon (:func:`horizon_fractions`)
    for a trail of ``n_frames`` frames: it puts (almost) no light there, one frame at most
    (that mirrored glint, now on the sphere's ring)."""
    return _stray(below, n_frames)


def rim_of_horizon(scan: StackScan, centre, radius: float, f_px: float,
                   *, iterations: int = 4) -> tuple[np.ndarray, float]:
    """The rim (centre, radius; reduced pixels) of the sphere whose mirrored horizon is the
    circle ``centre``, ``radius``, under a pinhole camera of ``f_px``.

    Off the optical axis the horizon is neither concentric with the rim nor at r/√2: it
    moves toward the frame's edge. The rim is found by fixed-point steps: the horizon that
    a trial rim would show (where the mirrored direction of :func:`directions_perspective`
    turns horizontal, along 48 rays) is compared with the one seen, and the rim scaled and
    moved by the difference. The radius is that model's: the rim's semi-axis across the
    radial direction (off axis the rim is longer radially). Against a traced sphere it is
    exact on the axis and 2.8 % large 33° off it; it starts the rim's own fit.
    """
    s = float(scan.scale)
    seen_c, seen_r = scan.to_full(centre), float(radius) * s
    c, r = seen_c.copy(), seen_r * np.sqrt(2.0)
    phi = np.linspace(0.0, 2.0 * np.pi, 48, endpoint=False)
    ray = np.column_stack([np.cos(phi), np.sin(phi)])
    t = np.linspace(0.2, 0.995, 160)
    for _ in range(iterations):
        pts = c + r * t[:, None, None] * ray[None]  # (T, Φ, 2)
        z = directions_perspective(c, r, pts.reshape(-1, 2), size_px=scan.size_px,
                                   f_px=f_px)[:, 2].reshape(len(t), len(phi))
        # the first sample out from the centre where the mirrored light turns downward
        k = np.argmax(z < 0.0, axis=0)
        ok = (k > 0) & (z[k, np.arange(len(phi))] < 0.0)
        if ok.sum() < 8:
            break
        k, cols = k[ok], np.flatnonzero(ok)
        z0, z1 = z[k - 1, cols], z[k, cols]
        tt = t[k - 1] + (t[k] - t[k - 1]) * z0 / (z0 - z1)
        hu, hv, hr = fit_circle_kasa(c + r * tt[:, None] * ray[cols])
        c = c + (seen_c - np.array([hu, hv]))
        r = r * seen_r / hr
    return scan.to_reduced(c), r / s
