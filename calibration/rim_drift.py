"""The drift the spheres' rims show: a check of the measured shifts, and a fallback for
frames the refinement under the calibrated lights could not trust.

:func:`verify_shifts` keeps the graph's shifts (calibration.drift_use) only where the
spheres' rims show that the frame moved; :func:`rims_for_untrusted` reads the shift of a
frame that matches its Lambertian prediction poorly from the rims in that frame itself;
:func:`rims_in_every_frame` reads every frame's, for a drifting scene that is not
Lambertian enough for the refinement.
"""

from __future__ import annotations

import numpy as np

from calibration.scan import StackScan
from calibration.spheres import Sphere, crop_box

_TRUSTED_DRIFT_PX = 3.0  # shifts above this are used without the rim check


#: a rim read in one frame is ~0.1–0.5 px off where it lies (the lit side's edge; 40
#: simulated scenes, median per scene), so a sphere is taken to have moved only past this
_RIM_MOVED_PX = 0.5
#: ... and the stack to drift only where that holds for at least half the frames checked:
#: drifting simulated scenes confirm 70–100 % of them, stationary ones 0–44 %
_MOVED_SHARE = 0.5


def verify_shifts(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                  threshold_px: float, outlines_px: list | None = None
                  ) -> tuple[np.ndarray, int]:
    """Keep a frame's shift only when it exceeds the threshold and the spheres' rims in that
    frame (:func:`_rim_shift`, searched around the shift; ``outlines_px`` each sphere's
    pinhole outline or None) put them more than the threshold, and more than 0.5 px, from
    where they were fitted, and that holds for at least half the frames checked; shifts
    over 3 px are kept as measured; all others are set to zero (the dead band applies per
    frame). Returns the shifts and how many were set to zero for the rims. The rims only
    say that the frame moved; by how much is the graph's measurement, the better reading
    (40 simulated scenes: rims 0.01–1.5 px off, median per scene; the graph 0.1–0.6 px
    where it is consistent)."""
    out = shifts.copy()
    mag = np.hypot(shifts[:, 0], shifts[:, 1])
    out[mag <= threshold_px] = 0.0
    # a drift this large cannot be the light-dependent bias of the scene measurement (≤ 1.4
    # px measured on the simulated relief): it is trusted as measured
    check = np.nonzero((mag > threshold_px) & (mag <= _TRUSTED_DRIFT_PX))[0]
    moved_px = max(threshold_px, _RIM_MOVED_PX)
    moved = np.zeros(len(check), bool)
    for j, i in enumerate(check):
        seen = _rims_seen(scan, spheres, int(i), shifts[i], outlines_px)
        moved[j] = len(seen) > 0 and np.hypot(*np.median(seen, axis=0)) > moved_px
    if moved.sum() < _MOVED_SHARE * len(check):
        moved[:] = False  # stray readings on a stack that does not drift
    out[check[~moved]] = 0.0
    return out, int((~moved).sum())


def _rim_shift(scan: StackScan, sphere: Sphere, frame: int, start_px: np.ndarray,
               outline_px: np.ndarray | None = None) -> np.ndarray | None:
    """Where ``sphere`` sits in ``frame`` against frame 1, from that frame's own rim: the
    steepest edges on 180 rays around the expected place (``start_px`` shift, ±10 % of the
    radius), the stronger half of them (the lit side; a grazing light leaves the other
    side against the sphere's shadow), then the centre's offset by least squares with 1 px
    outliers dropped. ``outline_px``: the rim's distance from the circle's centre at even
    angles (a pinhole camera's cone, :func:`calibration.silhouette.cone_outline_px`; one
    ray each), else the circle's radius on 180 rays. None when too few edges remain."""
    from calibration.circle import outline_at, radial_edge_points

    box = crop_box(sphere.center_px, sphere.radius_px, scan.size_px, margin=1.3)
    img = scan.crop_linear(frame, box)
    c = np.array(sphere.center_px) + start_px - (box[0], box[1])
    rim = np.full(180, sphere.radius_px) if outline_px is None else np.asarray(outline_px)
    pts, strength = radial_edge_points(img, c, sphere.radius_px, n_rays=len(rim),
                                       search=0.1, step_px=0.25, ray_radii_px=rim)
    pts = pts[strength >= np.median(strength)] if len(pts) else pts
    expected = outline_at(rim, np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0]))
    delta = np.zeros(2)
    for _ in range(3):
        if len(pts) < 30:
            return None
        d = pts - (c + delta)
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
        resid = np.sum(d * u, axis=1) - expected
        step = np.linalg.lstsq(u, resid, rcond=None)[0]
        delta += step
        ok = np.abs(resid - u @ step) <= 1.0
        pts, expected = pts[ok], expected[ok]
    return start_px + delta


def _outlines(spheres: list[Sphere], outlines_px: list | None) -> list:
    """Each sphere's pinhole outline, or None for each (circles)."""
    return [None] * len(spheres) if outlines_px is None else outlines_px


def _rims_seen(scan: StackScan, spheres: list[Sphere], frame: int, start_px: np.ndarray,
               outlines_px: list | None) -> np.ndarray:
    """(k, 2) where each sphere whose rim could be read sits in ``frame``
    (:func:`_rim_shift` around ``start_px``; ``outlines_px`` each sphere's pinhole outline,
    or None for circles)."""
    seen = [_rim_shift(scan, s, frame, start_px, o)
            for s, o in zip(spheres, _outlines(spheres, outlines_px), strict=True)]
    return np.array([x for x in seen if x is not None]).reshape(-1, 2)


def rims_for_untrusted(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                       check: np.ndarray, start_px: np.ndarray | None = None, *,
                       outlines_px: list | None = None, agree: float = 0.3,
                       off_px: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Shifts of frames no scene measurement could vouch for, read from the spheres' rims.

    ``check``: (N,) bool, the frames to look at: those matching their Lambertian
    prediction poorly (a grazing light: long shadows), or, on a scene that is not
    Lambertian (a metal relief), those whose graph measurement was left unused.
    Each sphere's rim in that frame (:func:`_rim_shift`, searched around ``start_px``,
    default ``shifts``; ``outlines_px``: each sphere's pinhole outline or None) says
    where the sphere sits; where at least two spheres say so and their shift differs from
    the frame's by more than ``off_px`` and by more than 1/``agree`` times their own
    spread about their median, it replaces the frame's. A rim read in a frame lit at
    grazing is itself ~0.4 px off (simulated, 10° lights: the lit side's edge), and one
    against a metal relief up to ~1 px, so only shifts that far off are replaced. Returns
    the shifts and the indices of the frames replaced.
    """
    frames = np.flatnonzero(np.asarray(check, bool))
    frames = frames[frames > 0]  # frame 1 is the reference
    if len(spheres) < 2 or frames.size == 0:
        return shifts, np.zeros(0, int)
    start = shifts if start_px is None else start_px
    out = shifts.copy()
    replaced = []
    for i in frames:
        seen = _rims_seen(scan, spheres, int(i), start[i], outlines_px)
        if len(seen) < 2:
            continue
        centre = np.median(seen, axis=0)
        off = np.hypot(*(centre - shifts[i]))
        if off > off_px and np.hypot(*(seen - centre).T).max() <= agree * off:
            out[i] = centre
            replaced.append(int(i))
    return out, np.asarray(replaced, int)


#: :func:`rims_in_every_frame` needs every sphere's rim read in this share of the frames:
#: 92–100 % on the drifting sweep scenes it helps; 15–68 % on the real coin and marble,
#: whose rims it reads 2–5 px apart where both spheres are read
_RIMS_READ_SHARE = 0.8


def rims_in_every_frame(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray, *,
                        outlines_px: list | None = None) -> np.ndarray | None:
    """Every frame's shift as its spheres' rims put it: the median over the spheres of
    :func:`_rim_shift`, searched around ``shifts`` (``outlines_px``: each sphere's pinhole
    outline or None). For a stack that drifts on a scene not Lambertian enough for the
    refinement under the lights, where the graph's shifts are all there is otherwise
    (the 6 such sweep scenes: the rims' median 0.10–0.98 px off, median per scene, against
    0.13–1.37 px for the shifts in use; on scenes the refinement vouches for, rims are the
    worse reading: 0.06–0.70 against 0.02–0.08 px). None unless every sphere's rim is read
    in at least :data:`_RIMS_READ_SHARE` of the frames after the first; frame 1 stays the
    reference, and a frame whose rims are read on fewer than half its spheres keeps its
    shift."""
    out = np.array(shifts, np.float64)
    others = len(out) - 1
    if others < 1:
        return None
    seen = np.full((len(spheres), len(out), 2), np.nan)
    for k, (s, o) in enumerate(zip(spheres, _outlines(spheres, outlines_px), strict=True)):
        missed = 0
        for i in range(1, len(out)):
            x = _rim_shift(scan, s, i, out[i], o)
            if x is None:
                missed += 1
                if (others - missed) / others < _RIMS_READ_SHARE:  # too few left: stop
                    return None
            else:
                seen[k, i] = x
    # a frame read on fewer than half its spheres keeps its shift (sweep scene 2_1's zenith
    # frame: one of four chrome rims read, 3 px off)
    enough = np.isfinite(seen[:, 1:, 0]).sum(axis=0) >= (len(spheres) + 1) // 2
    out[1:][enough] = np.nanmedian(seen[:, 1:][:, enough], axis=0)
    return out
