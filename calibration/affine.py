"""Affine registration: the drift measured in nine working squares, one similarity per frame
(CALIBRATION.md §3).

A camera that rolls or changes its scale between frames (a copy stand that flexes, focus
breathing) moves the content by different amounts in different places: a drift measured in
one square near the centre leaves the corners off by the roll times their distance. So the
drift refined under the calibrated lights (:func:`calibration.drift_use.refine_with_lights`)
is measured in the central square and in eight around it (toward the corners and the edges'
middles), each at the centroid of its squared gradients (where the texture lies to one side,
that is where the measured drift holds), and per frame the similarity ``p → s·R(θ)·p + t``
taking a point of frame 1 to where it appears in that frame is fitted to those local drifts
(robustly). It is used when, in enough frames, it departs from the central translation at
the frame's corners by more than the dead band plus twice its uncertainty (or when asked
for), and only when the local drifts fit it (a scene that is not one rigid plane does not).

Measured (tests/calibration/test_affine.py, 512 px stone relief, 49 lights, PNG16 frames
rolled by up to ±0.15°, scaled by ±0.2 %, shifted by ±3 px): the maps within 0.10 px mean
at the frame corners (translation alone 0.71 px), 0.06 px median at the spheres, lights
0.10° mean (0.99°); with shifts only the similarity is measured (roll ≤ 0.004°) and
declined. It costs eight more refinements (on that stack ~20 s against ~10 s for the rest),
four when the squares toward the edges' middles already show no roll or zoom.

Conventions: drifts as INTERFACES.md §2 (content at ``p`` in frame 1 appears at ``p + d`` in
frame i); ``forward`` (2×3) maps frame 1's pixel to frame i's, ``warps`` (its inverse) frame
i's pixel to frame 1's, as ``calibration.json`` ``alignment.warps``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibration.drift_use import (
    _LARGE_FRAME_PX,
    _LARGE_WINDOW_PX,
    _REFINE_WINDOW_PX,
    RefinedDrift,
    refine_with_lights,
)
from calibration.scan import StackScan
from calibration.spheres import Sphere

__all__ = ["AffineDrift", "affine_decision", "fit_similarity", "measure_affine"]

_MAX_FIT_RMS_PX = 0.15  # local drifts that scatter more about their affine fit: no affine
_MIN_SQUARES = 2  # a similarity needs two points; a frame with fewer keeps its translation
_MIN_SPREAD = 0.1  # ... this fraction of the frame apart at least
# unasked, the similarity is applied only when measured in this many squares: with four,
# its four parameters fit the local drifts' light-dependent bias too (sweep scene 2_3, a
# shifted plaster relief: a 0.09° roll, 1.06 px at the corners, at fit RMS 0.10 px)
_MIN_SQUARES_AUTO = 5
_FLOOR_PX = 0.02  # a local drift's error is never taken below this (px)


@dataclass(frozen=True)
class AffineDrift:
    """What :func:`measure_affine` measured.

    Attributes
    ----------
    points_px : (K, 2) float64
        Centres of the working squares, frame 1's pixels.
    local_px : (N, K, 2) float64
        The drift refined in each square (NaN where the square's refinement does not vouch
        for the frame).
    forward : (N, 2, 3) float64
        Per frame, the similarity (as a 2×3 affine) of frame 1's pixels onto the frame's
        (frames with fewer than two trusted squares far enough apart: the start's
        translation).
    residual_px : (N,) float64
        RMS of the local drifts about the fitted affine (NaN without a fit).
    excess_px : (N,) float64
        Largest distance, over the frame's corners, between the affine and the translation
        it has at the frame centre.
    excess_sigma_px : (N,) float64
        Its uncertainty: the fit's RMS scaled by the corners' distance over the squares'
        spread (inf without a fit).
    """

    points_px: np.ndarray
    local_px: np.ndarray
    forward: np.ndarray
    residual_px: np.ndarray
    excess_px: np.ndarray
    excess_sigma_px: np.ndarray

    @property
    def warps(self) -> np.ndarray:
        """(N, 2, 3): each frame's pixel mapped to frame 1's (the inverse maps)."""
        return invert_affine(self.forward)

    def offsets_at(self, uv_px) -> np.ndarray:
        """(N, 2): where the point ``uv_px`` of frame 1 appears in each frame, less itself."""
        p = np.array([uv_px[0], uv_px[1], 1.0])
        return self.forward @ p - p[:2]

    def roll_deg(self) -> np.ndarray:
        """(N,) the rotation part of each frame's map, degrees (counter-clockwise in the
        image as displayed, v down)."""
        a = self.forward[:, :, :2]
        return np.degrees(np.arctan2(a[:, 1, 0] - a[:, 0, 1], a[:, 0, 0] + a[:, 1, 1]))

    def scale(self) -> np.ndarray:
        """(N,) the mean scale of each frame's map (1 = unchanged)."""
        return np.sqrt(np.abs(np.linalg.det(self.forward[:, :, :2])))


def invert_affine(m: np.ndarray) -> np.ndarray:
    """Inverse of (…, 2, 3) affine maps."""
    m = np.asarray(m, np.float64)
    a_inv = np.linalg.inv(m[..., :2])
    t = -np.einsum("...ij,...j->...i", a_inv, m[..., 2])
    return np.concatenate([a_inv, t[..., None]], axis=-1)


def fit_similarity(points_px: np.ndarray, drifts_px: np.ndarray, *,
               huber_px: float = 0.1) -> tuple[np.ndarray, float]:
    """The (2, 3) similarity ``p → s·R(θ)·p + t`` (roll, scale, shift: what a camera that
    rolls or zooms does) closest to ``p_k → p_k + d_k`` over two or more points, robustly
    (Huber weights beyond ``huber_px``), and the RMS of the drifts about it (px).

    A general affine's shear and aspect are not camera motions and cost two more unknowns
    that the few trusted squares of a grazing-lit frame cannot pin down (measured: frames
    with three squares on one diagonal)."""
    p = np.asarray(points_px, np.float64)
    q = p + np.asarray(drifts_px, np.float64)
    n = len(p)
    # unknowns (a, b, tu, tv): u' = a·u − b·v + tu, v' = b·u + a·v + tv
    design = np.zeros((2 * n, 4))
    design[0::2] = np.column_stack([p[:, 0], -p[:, 1], np.ones(n), np.zeros(n)])
    design[1::2] = np.column_stack([p[:, 1], p[:, 0], np.zeros(n), np.ones(n)])
    rhs = q.reshape(-1)
    w = np.ones(n)
    for _ in range(5):
        sw = np.repeat(np.sqrt(w), 2)
        x, *_ = np.linalg.lstsq(design * sw[:, None], rhs * sw, rcond=None)
        r = np.linalg.norm((design @ x - rhs).reshape(n, 2), axis=1)
        w = np.where(r <= huber_px, 1.0, huber_px / np.maximum(r, 1e-12))
    a, b, tu, tv = x
    return (np.array([[a, -b, tu], [b, a, tv]]),
            float(np.sqrt(np.average(r * r, weights=w))))


def _spread_px(points: np.ndarray) -> float:
    """The points' RMS distance from their mean (px)."""
    c = points - points.mean(axis=0)
    return float(np.sqrt(np.mean(np.sum(c * c, axis=1))))


def _targets(size_px: tuple[int, int]) -> list[tuple[float, float]]:
    """The eight points around the central square that the others are sought nearest to:
    the corners and the edges' middles (each square is the nearest to its target that the
    spheres cover by at most 30 %; two targets may share one)."""
    w, h = size_px
    return [(fu * (w - 1), fv * (h - 1)) for fv in (0.0, 0.5, 1.0) for fu in (0.0, 0.5, 1.0)
            if (fu, fv) != (0.5, 0.5)]


def measure_affine(scan: StackScan, spheres: list[Sphere], start_px: np.ndarray,
                   lights: np.ndarray, *, lightfield=None,
                   centre: RefinedDrift | None = None,
                   settle_px: float | None = None) -> AffineDrift | None:
    """Local drifts in the central square and eight around it, refined under the
    calibrated ``lights`` (with the near ``lightfield`` when there is one) from ``start_px``
    (N, 2: the translation measured so far, which frames with fewer than two trusted
    squares keep), and the similarity per frame.

    ``centre``: the central square's refinement when already done. ``settle_px``: first
    refine only the squares toward the edges' middles; when the similarity they give
    departs from the translation by at most this at every frame's corners (a roll or zoom
    shows along either axis), the four toward the corners are not refined (each costs a
    refinement: ~4.5 s on a 768 px stack of 60 frames, where those four, beside the
    spheres and mispredicted by the near light field, were not credible anyway). None
    when fewer than two distinct squares can be refined credibly (too few lit frames, the
    scene not Lambertian enough, or the spheres cover the frame).
    """
    w, h = scan.size_px
    start = np.asarray(start_px, np.float64)
    large = w * h > _LARGE_FRAME_PX
    window = int(min(_LARGE_WINDOW_PX if large else _REFINE_WINDOW_PX, min(w, h) // 3))

    def square(target):
        reach = np.hypot(target[0] - w / 2, target[1] - h / 2)
        return refine_with_lights(scan, spheres, start, lights, lightfield=lightfield,
                                  window_px=window, target_px=target,
                                  extra_margin_px=0.01 * reach + 2.0)

    if centre is None:
        centre = refine_with_lights(scan, spheres, start, lights, lightfield=lightfield,
                                    window_px=window)
    targets = _targets(scan.size_px)
    # the edges' middles first (the spheres sit in corners, as a rule)
    first = [k for k, (u, v) in enumerate(targets) if u == (w - 1) / 2 or v == (h - 1) / 2]
    found = [centre, *(square(targets[k]) for k in first)]
    if settle_px is not None:
        aff = _similarities(found, start, scan.size_px)
        if aff is not None and float(aff.excess_px.max()) <= settle_px:
            return aff
    found += [square(t) for k, t in enumerate(targets) if k not in first]
    return _similarities(found, start, scan.size_px)


def _similarities(found: list, start: np.ndarray, size_px: tuple[int, int]
                  ) -> AffineDrift | None:
    """The similarity per frame fitted to the local drifts of the squares refined
    credibly (distinct squares only); None with fewer than two."""
    w, h = size_px
    n = len(start)
    points, local, regions = [], [], set()
    for ref in found:
        if ref is None or not ref.credible or ref.region_px in regions:
            continue
        regions.add(ref.region_px)
        points.append(ref.point_px)
        local.append(np.where(ref.trusted[:, None], ref.shifts_px, np.nan))
    if len(points) < _MIN_SQUARES:
        return None
    pts = np.array(points)
    loc = np.stack(local, axis=1)  # (N, K, 2)
    loc[0] = 0.0
    forward = np.zeros((n, 2, 3))
    forward[:, 0, 0] = forward[:, 1, 1] = 1.0
    forward[:, :, 2] = start
    resid = np.full(n, np.nan)
    sigma = np.full(n, np.inf)
    spread_min = _MIN_SPREAD * min(w, h)
    reach = np.hypot(w, h) / 2.0
    for i in range(1, n):
        ok = np.isfinite(loc[i, :, 0])
        spread = _spread_px(pts[ok]) if ok.sum() >= _MIN_SQUARES else 0.0
        if spread >= spread_min:
            forward[i], resid[i] = fit_similarity(pts[ok], loc[i, ok])
            sigma[i] = max(resid[i], _FLOOR_PX) * reach / spread
    corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [0.0, h - 1.0], [w - 1.0, h - 1.0]])
    mid = np.array([(w - 1) / 2.0, (h - 1) / 2.0])
    lin = forward[:, :, :2] - np.eye(2)
    excess = np.linalg.norm(np.einsum("nij,kj->nki", lin, corners - mid), axis=2).max(axis=1)
    excess[~np.isfinite(resid)] = 0.0
    return AffineDrift(pts, loc, forward, resid, excess, sigma)


def affine_decision(aff: AffineDrift | None, *, threshold_px: float, asked: bool
                    ) -> tuple[bool, str]:
    """Whether to register with the affine maps, and why (for ``calibration.json``)."""
    if aff is None:
        return False, ("affine not measurable (fewer than two working squares refined "
                       "credibly under the calibrated lights); translation kept")
    fitted = np.isfinite(aff.residual_px)
    if not fitted[1:].any():
        return False, "no frame has two trusted local drifts far enough apart; translation kept"
    rms = float(np.nanmedian(aff.residual_px[1:]))
    worst = float(aff.excess_px.max())
    frame = int(np.argmax(aff.excess_px)) + 1
    roll = float(np.abs(aff.roll_deg()).max())
    zoom = float(np.abs(aff.scale() - 1.0).max())
    said = (f"local drifts in {len(aff.points_px)} squares: the affine departs from the "
            f"translation by up to {worst:.2f} px at a corner (frame {frame}; roll up to "
            f"{roll:.3f}°, scale up to {zoom * 100:.3f} %), fit RMS {rms:.3f} px (median)")
    if rms > _MAX_FIT_RMS_PX:
        return False, (said + f" > {_MAX_FIT_RMS_PX:g} px: the local drifts are not one "
                       "affine motion; translation kept")
    if asked:
        return True, said + "; --align affine asked"
    if len(aff.points_px) < _MIN_SQUARES_AUTO:
        return False, (said + f"; fewer than {_MIN_SQUARES_AUTO} squares cannot tell a "
                       "similarity from the local drifts' own bias: translation kept")
    over = aff.excess_px > threshold_px + 2.0 * aff.excess_sigma_px
    need = max(2, int(np.ceil(0.1 * fitted.sum())))
    if over.sum() >= need:
        return True, said + (f"; {int(over.sum())} frame(s) beyond the {threshold_px:g} px "
                             f"threshold by twice their uncertainty")
    return False, said + (f"; {int(over.sum())} frame(s) beyond the {threshold_px:g} px "
                          f"threshold by twice their uncertainty (at least {need} needed): "
                          f"translation kept")
