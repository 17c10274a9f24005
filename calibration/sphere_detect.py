"""Finding reflective spheres in a stack (CALIBRATION.md §1a), coarsely.

Detection works on the reduced stack of a :class:`~calibration.scan.StackScan`: every frame's
bright specular spots (much brighter than the pixel's median over the stack) are collected,
spots from many frames that cluster in one place form a highlight trail (on a glinting relief:
a disc with one spot a frame; :mod:`calibration.spot_trails`), and the circle around each
trail is found by a search over centre and radius for the strongest radial edge of the
stack's max and median images (:mod:`calibration.circle_search`).
:func:`calibration.spheres.refine_sphere` then fits each circle to sub-pixel.
"""

from __future__ import annotations

import cv2
import numpy as np

from calibration.circle_search import circle_scores, edge_maps, search_circle, without_disc
from calibration.horizon import (
    clears_horizon,
    holds_trail,
    horizon_fractions,
    is_mirrored_horizon,
    rim_of_horizon,
    spots_inside,
)
from calibration.scan import StackScan
from calibration.spot_trails import linked_trails, lone_spot_trails
from calibration.stack_stats import stack_median

#: spots kept per frame for linked trails (the largest; more let a textured background's
#: specks spread the marble's trail, fewer let a metal relief's glints crowd out a sphere's
#: highlight)
_SPOTS_PER_FRAME = 16
#: above this median count of spots a frame, trails of lone spots are sought too
#: (:func:`calibration.spot_trails.lone_spot_trails`): the coin and the marble show 11–12
_CLUTTER_SPOTS = 2 * _SPOTS_PER_FRAME
#: the rim score (:func:`calibration.circle_search.circle_scores`, about 1 for a sphere's
#: whole rim) a circle around a trail of lone spots needs: a glinting relief has patches
#: that glint once a frame like a sphere, ringed by weak edges (0.3–0.4)
_LONE_MIN_SCORE = 0.6
#: the largest highlight spot, as a fraction of the reduced frame's area
_SPOT_AREA_FRACTION = 0.002


def spot_max_area(h: int, w: int, *, half: bool = False) -> int:
    """The largest highlight spot (px) in a reduced frame of h × w, counted at that
    resolution or (``half``) at half of it."""
    return max(9, int((_SPOT_AREA_FRACTION / 4 if half else _SPOT_AREA_FRACTION) * h * w))


def highlight_blobs(reduced: np.ndarray, med: np.ndarray, *, max_area: int) -> np.ndarray:
    """(K, 4) centroid and area (u, v, frame, area_px) of each frame's specular spots:
    pixels far brighter than their median ``med`` over the stack, in blobs of at most
    ``max_area`` px, in the stack's pixels; frame by frame, the largest first."""
    eps = 0.02 * max(float(np.percentile(reduced.max(axis=0), 99.5)), 1e-4)
    out = []
    for i in range(reduced.shape[0]):
        y = reduced[i]
        d = y - med
        top = float(d.max())
        if top <= eps:
            continue
        mask = ((d > 0.4 * top) & (y > 10.0 * med + eps)).astype(np.uint8)
        n, _lab, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
        areas = stats[1:, cv2.CC_STAT_AREA]
        small = np.flatnonzero(areas <= max_area)
        out.extend((cents[k + 1][0], cents[k + 1][1], i, areas[k])
                   for k in small[np.argsort(-areas[small])])
    return np.asarray(out, dtype=np.float64).reshape(-1, 4)


def largest_spots(blobs: np.ndarray) -> np.ndarray:
    """(K, 3) u, v, frame of each frame's largest blobs (at most 16), from
    :func:`highlight_blobs` (frame by frame, largest first): a glossy relief's small glints
    must not crowd the spheres' highlights out."""
    first = np.searchsorted(blobs[:, 2], blobs[:, 2], side="left")
    return blobs[np.arange(len(blobs)) - first < _SPOTS_PER_FRAME, :3]


def highlight_spots(reduced: np.ndarray, med: np.ndarray, *, max_area: int) -> np.ndarray:
    """(K, 3) centroids (u, v, frame) of each frame's largest specular spots
    (:func:`highlight_blobs`, :func:`largest_spots`)."""
    return largest_spots(highlight_blobs(reduced, med, max_area=max_area))


def cluttered(blobs: np.ndarray, n_frames: int) -> bool:
    """Whether most frames show so many glints that linked trails join the whole frame."""
    counts = np.bincount(blobs[:, 2].astype(np.int64), minlength=n_frames)
    return float(np.median(counts)) > _CLUTTER_SPOTS


def _weighted_quantile(x: np.ndarray, weight: np.ndarray, q: float) -> float:
    """The value below which a fraction ``q`` of the total weight lies."""
    order = np.argsort(x)
    cum = np.cumsum(weight[order])
    return float(x[order][np.searchsorted(cum, q * cum[-1])])


def _highlight_compactness(red: np.ndarray, med: np.ndarray, centre, radius: float) -> float:
    """Median over frames of the number of blobs above 30 % of the peak excess in the disc."""
    h, w = med.shape
    m = int(np.ceil(radius)) + 1
    u0, v0 = max(0, int(centre[0]) - m), max(0, int(centre[1]) - m)
    u1, v1 = min(w, int(centre[0]) + m + 1), min(h, int(centre[1]) + m + 1)
    yy, xx = np.mgrid[v0:v1, u0:u1]
    disc = (xx - centre[0]) ** 2 + (yy - centre[1]) ** 2 <= (0.8 * radius) ** 2
    if disc.sum() < 5:
        return 1.0
    counts = []
    for f in red[:, v0:v1, u0:u1]:
        ex = np.where(disc, f - med[v0:v1, u0:u1], 0.0)
        peak = float(ex.max())
        if peak <= 0:
            continue
        n, _l, st, _c = cv2.connectedComponentsWithStats((ex > 0.3 * peak).astype(np.uint8))
        counts.append(int((st[1:, cv2.CC_STAT_AREA] >= 2).sum()))
    return float(np.median(counts)) if counts else 99.0


#: the coarse search's largest centre step (px) when a trail is searched again
_FINE_STEP_PX = 1.5

#: how far out the mirrored horizon's edge is masked when the rim is searched outside it
#: (fraction of its radius; :func:`beyond_mirrored_horizon`)
_MASK_ORTHOGRAPHIC = 1.2
_MASK_PINHOLE = 1.05
#: the rim score a pinhole camera's predicted rim needs (chrome spheres 17° off axis,
#: whose rim is faint against the plane they mirror: 0.42–0.54); below it the circle was
#: not the horizon but a rim fitted off centre (0.29–0.35), and the rim is searched for
_PREDICTED_RIM_SCORE = 0.4


def _predicted_rim(scan: StackScan, maps, centre, radius: float, f_px: float, origin
                   ) -> tuple[np.ndarray, float, float] | None:
    """The rim (centre, radius, score) a pinhole camera puts outside the mirrored horizon
    (:func:`~calibration.horizon.rim_of_horizon`), or None where ``maps`` show no edge
    there (:data:`_PREDICTED_RIM_SCORE`)."""
    c, r = rim_of_horizon(scan, centre + origin, radius, f_px)
    c = c - origin
    score = float(circle_scores(maps, c[None], np.array([r]))[0, 0])
    return (c, r, score) if score >= _PREDICTED_RIM_SCORE else None


def beyond_mirrored_horizon(scan: StackScan, maps, trail: np.ndarray, centre, radius: float,
                            score: float, f_px: float | None, *, origin=(0.0, 0.0)
                            ) -> tuple[np.ndarray, float, float]:
    """The circle (centre, radius, score) of a sphere's rim, given the strongest circle
    around its highlight ``trail`` (spots in the reduced stack's pixels).

    A mirror showing the base plane, or a glossy sphere's Fresnel band, has a strong
    concentric edge at the reflected horizon (≈ r / √2) where the plane meets the dark
    dome. If the circle would put lights below the horizon while no frame's spot lies
    beyond it (a drifting stack's spots spread past any circle: there the test is made
    again on the registered stack, :func:`calibration.spheres.refit_registered`), the rim
    is searched further out (1.25–1.6×) and taken where a circle puts (almost) no light
    below the horizon (:func:`~calibration.horizon.clears_horizon`). The horizon's own
    edge is masked out for that search (a circle slid along it on one side), out to 1.2×
    with an orthographic camera, where the rim is concentric with it, and to 1.05× under a
    pinhole camera, where off axis it is not (1.2× hid the rim of 65 px chrome spheres 35°
    off axis: lights 1.3° -> 26°). Under a pinhole camera the rim is first taken where the
    camera model puts it outside that horizon (:func:`~calibration.horizon.rim_of_horizon`),
    if an edge is there (:data:`_PREDICTED_RIM_SCORE`): searched 1.25–1.6× around the
    horizon's centre, the circle ran along the horizon's edge on the side where the ring
    between them is thin (52 px chrome spheres 17° off axis: lights 23° off). ``maps`` and
    the circle are in pixels of the reduced stack less ``origin`` (a crop's corner).
    """
    org = np.asarray(origin, np.float64)
    h, w = scan.reduced.shape[1:]
    o_hi = min(1.6 * radius, 0.3 * min(h, w))
    if o_hi <= 1.3 * radius:
        return centre, radius, score
    below, outside = horizon_fractions(scan, trail, centre + org, radius, f_px)
    n_frames = len(np.unique(trail[:, 2]))
    if not is_mirrored_horizon(below, outside, n_frames):
        return centre, radius, score
    mask = (_MASK_ORTHOGRAPHIC if f_px is None else _MASK_PINHOLE) * radius
    outer = without_disc(maps, centre, mask)
    predicted = None if f_px is None else _predicted_rim(scan, outer, centre, radius, f_px,
                                                          org)
    o_centre, o_radius, o_score = predicted or search_circle(
        outer, centre, 0.15 * radius, 1.25 * radius, o_hi, maps[0][0].shape)
    o_below, o_outside = horizon_fractions(scan, trail, o_centre + org, o_radius, f_px)
    if clears_horizon(o_below, n_frames) and holds_trail(o_outside):
        return o_centre, o_radius, o_score
    return centre, radius, score


def detect_spheres(scan: StackScan, *, min_radius_px: float = 15.0, max_spheres: int = 8,
                   f_px: float | None = None
                   ) -> list[tuple[tuple[float, float], float, float]]:
    """Rough spheres from the stack: [((u, v), radius_px, score)] in full-resolution pixels.

    A sphere needs a highlight trail (specular spots from at least a quarter of the frames,
    at least 4) and a circular edge around it in the max or median image.
    """
    red = scan.reduced
    n, h, w = red.shape
    s = float(scan.scale)
    mx = red.max(axis=0)
    # spots only need coarse positions and the median only a coarse map: on big stacks
    # both are computed at half resolution
    if max(h, w) > 700:
        half = np.stack([cv2.resize(f, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
                         for f in red])
        med_half = stack_median(half)
        med = cv2.resize(med_half, (w, h), interpolation=cv2.INTER_LINEAR)
        blobs = highlight_blobs(half, med_half, max_area=spot_max_area(h, w, half=True))
        blobs[:, :2] = blobs[:, :2] * 2.0 + 0.5
        del half
    else:
        med = stack_median(red)
        blobs = highlight_blobs(red, med, max_area=spot_max_area(h, w))
    spots = largest_spots(blobs)
    if len(spots) == 0:
        return []
    maps = edge_maps(mx, med)
    found = []
    min_frames = max(4, int(np.ceil(0.25 * n)))
    trails = [(t, 0.0) for t in linked_trails(spots, (h, w))]
    if cluttered(blobs, n):
        trails += [(t, _LONE_MIN_SCORE) for t in lone_spot_trails(
            blobs[:, :3], (h, w), min_radius_px=max(0.5 * min_radius_px / s, 2.0),
            max_radius_px=0.2 * min(h, w), min_frames=max(min_frames, int(np.ceil(0.75 * n))))]
    for sel, min_score in trails:
        frames, inverse, count = np.unique(sel[:, 2], return_inverse=True,
                                           return_counts=True)
        if len(frames) < min_frames or len(sel) > 8 * len(frames):
            continue
        pts = sel[:, :2]
        # the extent weighs each frame as one: a sphere leaves one spot a frame, and a frame
        # of many glints (a glossy relief's, or an object's own) must not spread the trail
        # (the centre stays the plain median: on the coin's glass balls, whose refracted
        # highlights fill frames of their own, the weighted one led to the inner disc)
        weight = 1.0 / count[inverse]
        c0 = np.median(pts, axis=0)
        extent = _weighted_quantile(np.hypot(*(pts - c0).T), weight, 0.9) + 1.0
        r_lo = max(extent * 0.55, min_radius_px / s, 3.0)
        r_hi = min(max(extent / 0.3, 1.5 * r_lo), 0.3 * min(h, w))
        if r_hi <= r_lo:
            continue
        need = max(min_frames, 0.6 * len(frames))
        for max_step in (None, _FINE_STEP_PX):
            # a circle that leaves the trail outside it missed the rim: the coarse steps'
            # centres may fall a few px off a sharp rim, where a circle through the
            # highlight spots outscores it; searched again in finer steps
            centre, radius, score = search_circle(maps, c0, extent, r_lo, r_hi, (h, w),
                                                  max_step_px=max_step)
            centre, radius, score = beyond_mirrored_horizon(scan, maps, sel, centre, radius,
                                                            score, f_px)
            frames_inside = len(np.unique(sel[spots_inside(sel, centre, radius), 2]))
            if frames_inside >= need:
                break
        if frames_inside < need or score < min_score:
            continue
        # a mirror sphere shows one compact highlight per frame; a glossy object (a coin)
        # shows many glints at once
        compact = _highlight_compactness(red, med, centre, radius)
        if compact > 3:
            continue
        full = scan.to_full(centre)
        found.append(((float(full[0]), float(full[1])), float(radius * s),
                      score * frames_inside))
    found.sort(key=lambda t: -t[2])
    # drop overlapping candidates
    keep: list = []
    for f in found:
        if all(np.hypot(f[0][0] - g[0][0], f[0][1] - g[0][1]) > f[1] + g[1] for g in keep):
            keep.append(f)
    return keep[:max_spheres]
