"""Reflective spheres: their record, and their silhouettes fitted to sub-pixel on
full-resolution crops of the stack (CALIBRATION.md §1a).

:func:`find_spheres` detects the spheres (:mod:`calibration.sphere_detect`) and refines
each: rays on crops of the stack's max and of a silhouette image, and a robust geometric
circle through their edge points. On a drifting stack the spheres are fitted again on the
registered stack (:func:`refit_registered`), on a still one on a quantile clear of the
contact shadow (:func:`refit_still`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from calibration.circle import CircleFit, fit_circle, radial_edge_points
from calibration.circle_search import edge_maps, search_circle
from calibration.clipped_rim import clipped_code, unclipped_frames
from calibration.rim_profile import fresnel_rim
from calibration.scan import RegisteredScan, StackScan, registered_view
from calibration.sphere_detect import (
    beyond_mirrored_horizon,
    detect_spheres,
    highlight_spots,
    spot_max_area,
)
from calibration.stack_stats import stack_median, stack_quantile


@dataclass(frozen=True)
class Sphere:
    """A calibration sphere in full-resolution pixel coordinates (u right, v down).

    ``silhouette_quantile``: the quantile of the stack that its silhouette image was read
    on (:func:`rim_images`); ``rim_steepness``: the median |d/dρ| (linear light per px) of
    that image at the fitted rim, which a drift left in the stack flattens; ``unclipped``:
    whether that image left out the frames that clip the rim (:func:`unclipped_frames`)."""

    id: int
    center_px: tuple[float, float]
    radius_px: float
    kind: str = "black"
    fit_rms_px: float = 0.0
    center_sigma_px: float = 0.0
    radius_sigma_px: float = 0.0
    source: str = "auto"
    n_edge_points: int = 0
    rim: str = "edge"
    silhouette_quantile: float = 0.5
    rim_steepness: float = 0.0
    unclipped: bool = False


def crop_box(center_px, radius_px: float, size_px: tuple[int, int], *,
             margin: float = 1.35) -> tuple[int, int, int, int]:
    """Integer box (u0, v0, u1, v1) around a sphere, clipped to the frame."""
    w, h = size_px
    m = margin * radius_px + 4
    u0 = max(0, int(np.floor(center_px[0] - m)))
    v0 = max(0, int(np.floor(center_px[1] - m)))
    u1 = min(w, int(np.ceil(center_px[0] + m)) + 1)
    v1 = min(h, int(np.ceil(center_px[1] + m)) + 1)
    return u0, v0, u1, v1


def saturated_everywhere(scan: StackScan, sph: Sphere) -> bool:
    """True when at least half of the sphere's central box is clipped in every frame (no
    highlight can be located on it)."""
    box = crop_box(sph.center_px, sph.radius_px, scan.size_px, margin=0.7)
    native = scan.crop_stack(box)
    sat = native >= clipped_code(scan.full_scale)
    frac = sat.reshape(len(native), -1).mean(axis=1)
    return bool(np.all(frac >= 0.5))


def _rim_contrast(img: np.ndarray, center, radius: float) -> float:
    """Ratio (≥ 1) of the median levels just outside and just inside a circle."""
    h, w = img.shape
    yy, xx = np.mgrid[0:h, 0:w]
    rr = np.hypot(xx - center[0], yy - center[1]) / max(radius, 1e-9)
    inner = img[(rr > 0.85) & (rr < 0.95)]
    outer = img[(rr > 1.05) & (rr < 1.15)]
    if inner.size == 0 or outer.size == 0:
        return 1.0
    a, b = float(np.median(inner)) + 1e-6, float(np.median(outer)) + 1e-6
    return max(a / b, b / a)


#: the silhouette image's quantile over a stack measured not to drift: a pixel just outside
#: a sphere lies in its contact shadow in up to about half the frames, so the median pulls
#: a small sphere's rim inward (40 px spheres: radius −0.24 px, lights 0.77° / 1.33° mean /
#: max; with 0.7: +0.05 px, 0.19° / 0.58°); a sphere's own pixels stay dark in most frames
#: (glints and grazing reflections are few). On a stack that drifts, a quantile above the median
#: shrinks the smeared disc instead (the marble, ~10 px drift: 1.2° -> 2.0°): there, and
#: where the drift is not known, the median.
STILL_QUANTILE = 0.7


def rim_images(scan: StackScan, box, center_px, radius_px: float, *, quantile: float = 0.5,
               min_median_contrast: float = 3.0, unclipped: bool = False
               ) -> tuple[list, list]:
    """The two images a rim is measured on, cropped to ``box``, and the mask of each whose
    edges are not trusted: the stack's max (edges near clipped pixels dropped) and a
    silhouette image (the stack's ``quantile``, the median by default, or the linear mean
    where that shows the rim with less than ``min_median_contrast``; see
    :data:`STILL_QUANTILE`), over every frame or, ``unclipped``, over those that leave the
    rim unclipped (:func:`unclipped_frames`) where the silhouette is the mean (a quantile
    is hardly moved by a few clipped frames)."""
    images, excludes, _clipped = _rim_images(scan, box, center_px, radius_px,
                                             quantile=quantile,
                                             min_median_contrast=min_median_contrast,
                                             unclipped=unclipped)
    return images, excludes


def _rim_images(scan: StackScan, box, center_px, radius_px: float, *, quantile: float,
                min_median_contrast: float, unclipped: bool) -> tuple[list, list, bool]:
    """:func:`rim_images`, and whether its silhouette is the linear mean of a stack some of
    whose frames clip the rim (which ``unclipped`` leaves out)."""
    u0, v0 = box[0], box[1]
    native = scan.crop_stack(box)
    mx = scan.to_linear(native.max(axis=0))
    c0 = (center_px[0] - u0, center_px[1] - v0)
    top_code = clipped_code(scan.full_scale)
    # the silhouette: a quantile of the stack (free of glints and grazing rim reflections,
    # and of the contact shadow) where it shows the rim with contrast; on a dark or metallic
    # background its contrast is a few grey levels and the linear mean, far less noisy, is
    # used instead
    med = scan.to_linear(np.round(stack_quantile(native, quantile)).astype(native.dtype))
    frames = None
    if _rim_contrast(med, c0, radius_px) < min_median_contrast:
        frames = unclipped_frames(native, c0, radius_px, top_code)
        sil = native if frames is None or not unclipped else native[frames]
        med = np.mean([scan.to_linear(f) for f in sil], axis=0, dtype=np.float64)
    # a clipped background (a metallic object lit in some frame) pulls the max image's
    # steepest edge inward: rays whose edge lies within 2 px of a clipped pixel are dropped
    top = float(scan.to_linear(np.array([top_code], dtype=native.dtype))[0])
    clipped = cv2.dilate((mx >= top).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    return [mx, med], [clipped, None], frames is not None


def prefer_silhouette(on_max, on_silhouette):
    """Of two rim fits (anything with ``rms_px``, or None) on the images of
    :func:`rim_images`: the silhouette's, which shows the rim without the reflections of
    grazing lights, unless the max's rim is markedly (1.5×) more regular."""
    if on_silhouette is None or (on_max is not None
                                 and on_silhouette.rms_px > 1.5 * on_max.rms_px):
        return on_max
    return on_silhouette


def refine_sphere(scan: StackScan, center_px, radius_px: float, *, sphere_id: int = 1,
                  kind: str = "black", source: str = "auto", n_rays: int = 360,
                  quantile: float = 0.5, min_median_contrast: float = 3.0) -> Sphere:
    """Sub-pixel centre and radius from full-resolution crops of the stack's max and a
    silhouette image.

    Edge points along ``n_rays`` rays on the stack's max (rays near clipped pixels dropped)
    and a silhouette image (a quantile of the stack where its rim contrast is at least
    ``min_median_contrast``, else the linear mean; :func:`rim_images`); the silhouette's
    fit is kept unless its RMS is more than 1.5× that of the max image's. Rounds at ±15 %,
    ±5 % and ±3 % around the current radius; then, where the chosen image's rim is a
    Fresnel ramp into a brighter background (:func:`calibration.rim_profile.fresnel_rim`),
    the circle through that ramp's outer end instead of its steepest edge
    (``rim="fresnel"``). Where the silhouette is the linear mean and some frames clip the
    background beside the rim, the rim is refined again without them
    (:func:`unclipped_frames`) from the fit on every frame, where that is regular enough to
    be a rim (:data:`UNCLIPPED_MAX_RMS`); kept where at least as regular and a correction
    of it (:data:`UNCLIPPED_RMS_RATIO`, :data:`UNCLIPPED_MOVE`).
    """
    box = crop_box(center_px, radius_px, scan.size_px)
    kw = dict(sphere_id=sphere_id, kind=kind, source=source, n_rays=n_rays,
              quantile=quantile, min_median_contrast=min_median_contrast)
    every, mean_clipped = _fit_rim(scan, box, center_px, radius_px, unclipped=False, **kw)
    if not mean_clipped or not every.fit_rms_px <= UNCLIPPED_MAX_RMS * every.radius_px:
        return every
    # a correction of that rim, not another circle: from its fit, searched within 8 %
    free, _ = _fit_rim(scan, box, every.center_px, every.radius_px, unclipped=True,
                       searches=(0.08, 0.05, 0.03), **kw)
    moved = max(abs(free.radius_px - every.radius_px),
                float(np.hypot(*np.subtract(free.center_px, every.center_px))))
    if (not np.isfinite(free.fit_rms_px) or moved > UNCLIPPED_MOVE * every.radius_px
            or free.fit_rms_px > UNCLIPPED_RMS_RATIO * every.fit_rms_px):
        return every
    return free


#: an unclipped silhouette's rim fit is not kept where its RMS exceeds this factor × the
#: every-frame fit's: where the clipped frames carried the rim's contrast (sweep scene 2_9,
#: spheres mirroring a metal: 0.39 → 0.75 px, radius +1.2 px, lights 1.0° → 3.6°), or the
#: fit sits on a mirrored horizon, which the search on the registered stack must leave
#: (0.86 → 0.91 px); kept on 2_5, 2_33 and 2_39: 0.16 → 0.07, 0.10 → 0.07, 0.15 → 0.08 px.
#: 2_29 (glossy, 50 mm lens) would gain (lights 0.97° → 0.28°) at 0.74 → 0.87 px: not taken
UNCLIPPED_RMS_RATIO = 1.0
#: ... nor where it moves the centre or the radius by more than this share of the radius
#: (kept: about 1 %)
UNCLIPPED_MOVE = 0.04
#: ... and none is tried where the every-frame fit's RMS exceeds this share of the radius:
#: no rim to correct (kept: 0.2–0.4 %; 2_9's candidate on a wrong circle, 5 %, went to
#: an inner one at RMS 0.07 px, which the vetting then rejected, and a sphere was lost)
UNCLIPPED_MAX_RMS = 0.02


def _fit_rim(scan: StackScan, box, center_px, radius_px: float, *, sphere_id: int, kind: str,
             source: str, n_rays: int, quantile: float, min_median_contrast: float,
             unclipped: bool, searches=(0.15, 0.05, 0.03)) -> tuple[Sphere, bool]:
    """:func:`refine_sphere` on the images of :func:`rim_images` (``unclipped`` or not),
    in rounds searching ``searches`` (shares of the radius) around the current circle; and
    whether the silhouette, read at the circle given, is a mean some frames clip."""
    u0, v0 = box[0], box[1]
    images, excludes, mean_clipped = _rim_images(
        scan, box, center_px, radius_px, quantile=quantile,
        min_median_contrast=min_median_contrast, unclipped=unclipped)
    c = np.array([center_px[0] - u0, center_px[1] - v0], dtype=np.float64)
    r = float(radius_px)
    best: CircleFit | None = None
    sil_strength = None  # |d/dρ| at the silhouette's edge points, last round that found any
    for search in searches:
        fits = []
        for k, (img, excl) in enumerate(zip(images, excludes, strict=True)):
            pts, strength = radial_edge_points(img, c, r, n_rays=n_rays, search=search,
                                               step_px=0.25, exclude=excl)
            if k == 1 and len(strength):
                sil_strength = strength
            ok = len(pts) >= max(8, n_rays // 2)
            fits.append(fit_circle(pts, huber_px=0.5) if ok else None)
        if fits[0] is None and fits[1] is None:
            break
        best = prefer_silhouette(*fits)
        chosen = 0 if best is fits[0] else 1
        c = np.array(best.center_px)
        r = best.radius_px
    if best is None:
        return Sphere(sphere_id, (float(center_px[0]), float(center_px[1])), float(radius_px),
                      kind, float("nan"), float("inf"), float("inf"), source, 0), mean_clipped
    steepness = 0.0 if sil_strength is None else float(np.median(sil_strength))
    # a glossy sphere's rim against a brighter background is a Fresnel ramp, not a step
    rim = "edge"
    fresnel = fresnel_rim(images[chosen], c, r, exclude=excludes[chosen])
    if fresnel is not None and chosen == 1:
        # the ramp is read where it is more regular, as the edge is: the silhouette's
        # quantile mixes frames whose backgrounds differ, the max is one bright frame's ramp
        # (sweep scene 2_13, 40 px glossy spheres on plaster: the median's ramp radius
        # +0.38 px, RMS 0.16; the max's +0.03 px, RMS 0.03)
        fresnel = prefer_silhouette(fresnel_rim(images[0], c, r, exclude=excludes[0]),
                                    fresnel)
    if fresnel is not None:
        best, rim = fresnel, "fresnel"
        c, r = np.array(best.center_px), best.radius_px
    return Sphere(sphere_id, (float(c[0] + u0), float(c[1] + v0)), float(r), kind,
                  best.rms_px, best.center_sigma_px, best.radius_sigma_px, source,
                  best.n_points, rim, silhouette_quantile=quantile, rim_steepness=steepness,
                  unclipped=unclipped), mean_clipped


def renumber(spheres: list[Sphere]) -> list[Sphere]:
    """Ids 1..K in the given order."""
    return [replace(s, id=i + 1) for i, s in enumerate(spheres)]


def find_spheres(scan: StackScan, *, kind: str = "black",
                 f_px: float | None = None) -> list[Sphere]:
    """Detect and refine every sphere, numbered left to right (top half first); ``f_px``:
    the pinhole camera's focal length (None: orthographic)."""
    found = detect_spheres(scan, f_px=f_px)
    spheres = [refine_sphere(scan, c, r, sphere_id=k + 1, kind=kind)
               for k, (c, r, _s) in enumerate(found)]
    h = scan.size_px[1]
    spheres.sort(key=lambda s: (s.center_px[1] > h / 2, s.center_px[0]))
    return renumber(spheres)


_STEEPER = 1.5  # a registered rim this much steeper is the drift undone


def _registered_better(new: Sphere, old: Sphere, gain: float) -> bool:
    """Whether the fit on the registered stack replaces the old one: it fits markedly
    better (RMS below ``gain`` × the old), or its rim is markedly steeper
    (:data:`_STEEPER`: the drift undone) and it fits not markedly worse. A drifting stack's
    smeared rim can fit a clean circle (the disc every frame covers): simulated 800 px,
    drifts to 5.6 px, a 30.7 px sphere read 28.9 px at 0.044 px RMS; registered, 30.9 px at
    0.053 px, its rim 2.2× steeper. Steepness alone does not decide: the old fit may have
    taken another edge (a 25.6 px sphere's contact shadow at 26.2 px, RMS 0.13 px, was
    steeper than the registered rim at 25.5 px, RMS 0.05 px)."""
    if not np.isfinite(new.fit_rms_px):
        return False
    return bool(new.fit_rms_px < gain * old.fit_rms_px
                or (new.rim_steepness >= _STEEPER * old.rim_steepness
                    and new.fit_rms_px <= 1.5 * old.fit_rms_px + 0.05))


def _search_registered(scan: StackScan, shifts_px: np.ndarray, old: Sphere,
                       f_px: float | None) -> tuple[tuple[float, float], float]:
    """Strongest circular edge near ``old`` in the reduced stack registered by the shifts
    (only a crop around the sphere is resampled), past a mirrored horizon
    (:func:`~calibration.sphere_detect.beyond_mirrored_horizon`: registered, the spots no
    longer spread past the circle): full-resolution centre and radius."""
    s = float(scan.scale)
    n, h, w = scan.reduced.shape
    c = scan.to_reduced(old.center_px)
    r = old.radius_px / s
    # the smeared fit may have shrunk by up to about the largest drift
    drift = float(np.abs(shifts_px).max()) / s
    r_hi = max(1.5 * r, r + 1.5 * drift)
    m = int(np.ceil(1.2 * r_hi + 0.5 * drift)) + 3
    u0, v0 = int(c[0]) - m, int(c[1]) - m  # may reach past the frame: edges replicated
    crop = np.stack([RegisteredScan._warp(scan.reduced[i], shifts_px[i] / s, (u0, v0),
                                          (2 * m, 2 * m)) for i in range(n)])
    mx, med = crop.max(axis=0), stack_median(crop)
    maps = edge_maps(mx, med)
    start = c - (u0, v0)
    centre, radius, score = search_circle(maps, start, 0.3 * r + 0.5 * drift,
                                          max(0.75 * r, 3.0), r_hi, crop.shape[1:])
    spots = highlight_spots(crop, med, max_area=spot_max_area(h, w))
    trail = spots[np.hypot(*(spots[:, :2] - start).T) <= r_hi]
    trail[:, :2] += (u0, v0)
    if len(trail):
        centre, radius, score = beyond_mirrored_horizon(scan, maps, trail, centre, radius,
                                                        score, f_px, origin=(u0, v0))
    full = scan.to_full(centre + (u0, v0))
    return (float(full[0]), float(full[1])), float(radius * s)


def refit_registered(scan: StackScan, spheres: list[Sphere], shifts_px: np.ndarray, *,
                     search: bool = True, gain: float = 0.8, f_px: float | None = None
                     ) -> tuple[list[Sphere], int]:
    """Fit the spheres again on the stack registered to frame 1 by ``shifts_px`` (N, 2).

    On a drifting stack the rims smear in the median and max by the drift, and the fit
    shrinks to the disc that every frame covers. With ``search`` the circle is first
    searched again around each sphere (radius from 0.75× up to the drift's worth larger,
    and past a mirrored horizon, which the drift had hidden from detection);
    without it (better shifts, spheres already close) the rim is refined from the current
    circle. A new fit replaces the old one only where its rim fits markedly better (RMS
    below ``gain`` × the old one) or is markedly steeper (:func:`_registered_better`): a
    wrong drift must not move a good sphere. Returns the spheres (same ids) and how many
    were replaced.
    """
    shifts_px = np.asarray(shifts_px, np.float64).reshape(-1, 2)
    view = registered_view(scan, shifts_px, with_reduced=False)
    out, replaced = [], 0
    for old in spheres:
        c, r = (_search_registered(scan, shifts_px, old, f_px) if search
                else (old.center_px, old.radius_px))
        new = refine_sphere(view, c, r, sphere_id=old.id, kind=old.kind, source=old.source)
        if _registered_better(new, old, gain):
            out.append(new)
            replaced += 1
        else:
            out.append(old)
    return out, replaced


def refit_still(scan: StackScan, spheres: list[Sphere]) -> list[Sphere]:
    """The spheres found on a stack measured not to drift, fitted again on the silhouette
    of :data:`STILL_QUANTILE` (clear of the contact shadow), from their circles; a fit
    :data:`STILL_RMS_RATIO` × less regular than the old one is not taken (on a metal lit by
    near LEDs, the quantile falls between the few frames that light the ring and the dark
    others: sweep scene 2_39, RMS 0.08 → 0.37 px, centre moved 0.3 px)."""
    out = []
    for s in spheres:
        if s.source != "auto" or s.silhouette_quantile == STILL_QUANTILE:
            out.append(s)
            continue
        new = refine_sphere(scan, s.center_px, s.radius_px, sphere_id=s.id, kind=s.kind,
                            source=s.source, quantile=STILL_QUANTILE)
        out.append(s if new.fit_rms_px > STILL_RMS_RATIO * s.fit_rms_px else new)
    return out


#: (× 3, not × 1.5: a Fresnel ramp's fit is less regular than the steepest edge inside it,
#: and right: 40 px glossy spheres, edge −0.26 px at RMS 0.04, ramp +0.2 px at 0.08)
STILL_RMS_RATIO = 3.0
