"""Finding reflective spheres in a stack and fitting their silhouettes (CALIBRATION.md §1a).

Detection works on the reduced stack of a :class:`~calibration.scan.StackScan`: every frame's
bright specular spots (much brighter than the pixel's median over the stack) are collected,
spots from many frames that cluster in one place form a highlight trail, and the circle around
each trail is found by a search over centre and radius for the strongest radial edge of the
stack's max and median images. Refinement casts rays on full-resolution crops and fits a
robust geometric circle.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np

from calibration.circle import CircleFit, fit_circle, radial_edge_points
from calibration.horizon import clears_horizon, is_mirrored_horizon
from calibration.rim_profile import fresnel_rim
from calibration.scan import RegisteredScan, StackScan, registered_view


@dataclass(frozen=True)
class Sphere:
    """A calibration sphere in full-resolution pixel coordinates (u right, v down).

    ``silhouette_quantile``: the quantile of the stack that its silhouette image was read
    on (:func:`rim_images`)."""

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


# ------------------------------------------------------------------------ detection

def stack_median(stack: np.ndarray, *, rows: int = 64) -> np.ndarray:
    """Per-pixel median over axis 0 of an (N, H, W) stack, in row bands (float32)."""
    n, h, w = stack.shape
    out = np.empty((h, w), np.float32)
    k = n // 2
    for v0 in range(0, h, rows):
        band = np.ascontiguousarray(stack[:, v0:v0 + rows].reshape(n, -1).T, dtype=np.float32)
        part = np.partition(band, (k - 1, k) if n % 2 == 0 else k, axis=1)
        med = part[:, k] if n % 2 else 0.5 * (part[:, k - 1] + part[:, k])
        out[v0:v0 + rows] = med.reshape(-1, w)
    return out


def stack_quantile(stack: np.ndarray, q: float) -> np.ndarray:
    """Per-pixel ``q``-quantile over axis 0 of an (N, H, W) stack, interpolated linearly
    between ranks as ``np.percentile`` does (float32)."""
    n = stack.shape[0]
    x = q * (n - 1)
    lo, hi = int(np.floor(x)), int(np.ceil(x))
    part = np.partition(np.asarray(stack, np.float32), (lo, hi), axis=0)
    return (part[lo] + (x - lo) * (part[hi] - part[lo])).astype(np.float32)


#: spots kept per frame (the largest; more let a textured background's specks spread the
#: marble's trail, fewer let a metal relief's glints crowd out a sphere's highlight), and
#: the link distances of a trail (fractions of the frame's larger side)
_SPOTS_PER_FRAME = 16
_LINK_FRACTIONS = (0.02, 0.05, 0.12)


def _spots(reduced: np.ndarray, med: np.ndarray, *, max_area: int) -> np.ndarray:
    """(K, 3) spot centroids (u, v, frame) in reduced coordinates."""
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
        if n <= 1:
            continue
        # the largest spots small enough to be a highlight: a glossy relief's glints must
        # not crowd the spheres' highlights out (and areas above max_area are not spots)
        areas = stats[1:, cv2.CC_STAT_AREA]
        small = np.flatnonzero(areas <= max_area)
        for k in small[np.argsort(-areas[small])][:_SPOTS_PER_FRAME]:
            out.append((cents[k + 1][0], cents[k + 1][1], i))
    return np.asarray(out, dtype=np.float64).reshape(-1, 3)


def _weighted_quantile(x: np.ndarray, weight: np.ndarray, q: float) -> float:
    """The value below which a fraction ``q`` of the total weight lies."""
    order = np.argsort(x)
    cum = np.cumsum(weight[order])
    return float(x[order][np.searchsorted(cum, q * cum[-1])])


def _trails(spots: np.ndarray, shape: tuple[int, int]) -> list[np.ndarray]:
    """Groups of spots that may be one sphere's highlight trail, linked at several distances.

    Few lights on a large sphere leave highlights far apart, so a trail linked at 2 % of
    the frame breaks up; linked at 5 % and 12 % it holds together (and may take in a
    neighbour's glints: the circle search and the checks after it sort that out). Spots
    up to twice the link distance + 2 px apart are linked (as the pixel discs of that
    radius that an 8-connected dilation joins).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    tree = cKDTree(spots[:, :2])
    groups: list[np.ndarray] = []
    seen: set[bytes] = set()
    for frac in _LINK_FRACTIONS:
        link = max(3, int(round(frac * max(shape))))
        pairs = tree.query_pairs(2.0 * link + 2.0, output_type="ndarray")
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                           shape=(len(spots),) * 2)
        ncl, labels = connected_components(graph, directed=False)
        for k in range(ncl):
            member = labels == k
            key = np.packbits(member).tobytes()
            if key not in seen:  # the same group at a longer link: searched once
                seen.add(key)
                groups.append(spots[member])
    return groups


def _radial_grad_maps(img: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sm = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 1.0)
    gx = cv2.Sobel(sm, cv2.CV_32F, 1, 0, ksize=3) / 8.0
    gy = cv2.Sobel(sm, cv2.CV_32F, 0, 1, ksize=3) / 8.0
    mag = np.hypot(gx, gy)
    norm = float(np.percentile(mag, 99.0)) or 1.0
    return gx / norm, gy / norm


def _circle_scores(maps, centres: np.ndarray, radii: np.ndarray, n_ang: int = 72) -> np.ndarray:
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


def _search_circle(maps, c0: np.ndarray, extent: float, r_lo: float, r_hi: float,
                   shape: tuple[int, int]) -> tuple[np.ndarray, float, float]:
    """Coarse-to-fine search of the circle with the strongest radial edge."""
    half = 0.6 * extent + 2.0
    step = max(0.5, half / 4.0)
    rstep = max(0.5, r_lo / 20.0)
    centre = c0.astype(np.float64)
    radii = np.arange(r_lo, r_hi + rstep, rstep)
    score = 0.0
    r_best = float(radii[0])
    for _ in range(4):
        offs = np.arange(-half, half + 1e-9, step)
        cu, cv = np.meshgrid(centre[0] + offs, centre[1] + offs)
        cs = np.column_stack([cu.ravel(), cv.ravel()])
        sc = _circle_scores(maps, cs, radii, n_ang=48)
        ci, ri = np.unravel_index(np.argmax(sc), sc.shape)
        centre, r_best, score = cs[ci], float(radii[ri]), float(sc[ci, ri])
        half, step = 2 * step, step / 2.0
        radii = np.arange(max(r_lo, r_best - 2 * rstep), r_best + 2 * rstep + 1e-9, rstep / 2)
        rstep /= 2
    return centre, r_best, score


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
        spots = _spots(half, med_half, max_area=max(9, int(0.0005 * h * w)))
        spots[:, :2] = spots[:, :2] * 2.0 + 0.5
        del half
    else:
        med = stack_median(red)
        spots = _spots(red, med, max_area=max(9, int(0.002 * h * w)))
    if len(spots) == 0:
        return []
    eps = 0.01 * max(float(np.percentile(mx, 99.5)), 1e-4)
    maps = [_radial_grad_maps(np.log(mx + eps)), _radial_grad_maps(np.log(med + eps))]
    found = []
    min_frames = max(4, int(np.ceil(0.25 * n)))
    for sel in _trails(spots, (h, w)):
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
        centre, radius, score = _search_circle(maps, c0, extent, r_lo, r_hi, (h, w))
        # a mirror showing the base plane, or a glossy sphere's Fresnel band, has a strong
        # concentric edge at the reflected horizon (≈ r / √2) where the plane meets the
        # dark dome: if the circle would put lights below the horizon while no frame's spot
        # lies beyond it (a drifting stack's spots spread past any circle), the rim lies
        # further out, where a circle puts none there
        o_hi = min(1.6 * radius, 0.3 * min(h, w))
        if o_hi > 1.3 * radius and is_mirrored_horizon(scan, sel, centre, radius, f_px):
            o_centre, o_radius, o_score = _search_circle(maps, centre, 0.15 * radius,
                                                         1.25 * radius, o_hi, (h, w))
            if clears_horizon(scan, sel, o_centre, o_radius, f_px):
                centre, radius, score = o_centre, o_radius, o_score
        inside = np.hypot(*(pts - centre).T) <= 1.02 * radius
        frames_inside = len(np.unique(sel[inside, 2]))
        if frames_inside < max(min_frames, 0.6 * len(frames)):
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


# ------------------------------------------------------------------------ refinement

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
    sat = native >= 0.98 * scan.full_scale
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
               min_median_contrast: float = 3.0) -> tuple[list, list]:
    """The two images a rim is measured on, cropped to ``box``, and the mask of each whose
    edges are not trusted: the stack's max (edges near clipped pixels dropped) and a
    silhouette image (the stack's ``quantile``, the median by default, or the linear mean
    where that shows the rim with less than ``min_median_contrast``; see
    :data:`STILL_QUANTILE`)."""
    u0, v0 = box[0], box[1]
    native = scan.crop_stack(box)
    mx = scan.to_linear(native.max(axis=0))
    # the silhouette: a quantile of the stack (free of glints and grazing rim reflections,
    # and of the contact shadow) where it shows the rim with contrast; on a dark or metallic
    # background its contrast is a few grey levels and the linear mean, far less noisy, is
    # used instead
    med = scan.to_linear(np.round(stack_quantile(native, quantile))
                         .astype(native.dtype))
    c0 = (center_px[0] - u0, center_px[1] - v0)
    if _rim_contrast(med, c0, radius_px) < min_median_contrast:
        med = np.mean([scan.to_linear(f) for f in native], axis=0, dtype=np.float64)
    # a clipped background (a metallic object lit in some frame) pulls the max image's
    # steepest edge inward: rays whose edge lies within 2 px of a clipped pixel are dropped
    top = float(scan.to_linear(np.array([int(np.ceil(0.98 * scan.full_scale))],
                                        dtype=native.dtype))[0])
    clipped = cv2.dilate((mx >= top).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    return [mx, med], [clipped, None]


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
    (``rim="fresnel"``).
    """
    box = crop_box(center_px, radius_px, scan.size_px)
    u0, v0 = box[0], box[1]
    images, excludes = rim_images(scan, box, center_px, radius_px, quantile=quantile,
                                  min_median_contrast=min_median_contrast)
    c = np.array([center_px[0] - u0, center_px[1] - v0], dtype=np.float64)
    r = float(radius_px)
    best: CircleFit | None = None
    for search in (0.15, 0.05, 0.03):
        fits = []
        for img, excl in zip(images, excludes, strict=True):
            pts, _strength = radial_edge_points(img, c, r, n_rays=n_rays, search=search,
                                                step_px=0.25, exclude=excl)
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
                      kind, float("nan"), float("inf"), float("inf"), source, 0)
    # a glossy sphere's rim against a brighter background is a Fresnel ramp, not a step
    rim = "edge"
    fresnel = fresnel_rim(images[chosen], c, r, exclude=excludes[chosen])
    if fresnel is not None:
        best, rim = fresnel, "fresnel"
        c, r = np.array(best.center_px), best.radius_px
    return Sphere(sphere_id, (float(c[0] + u0), float(c[1] + v0)), float(r), kind,
                  best.rms_px, best.center_sigma_px, best.radius_sigma_px, source,
                  best.n_points, rim, silhouette_quantile=quantile)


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


def _rounder(new: Sphere, old: Sphere, gain: float) -> bool:
    return np.isfinite(new.fit_rms_px) and new.fit_rms_px < gain * old.fit_rms_px


def _search_registered(scan: StackScan, shifts_px: np.ndarray, old: Sphere
                       ) -> tuple[tuple[float, float], float]:
    """Strongest circular edge near ``old`` in the reduced stack registered by the shifts
    (only a crop around the sphere is resampled): full-resolution centre and radius."""
    s = float(scan.scale)
    n = scan.reduced.shape[0]
    c = (np.asarray(old.center_px, np.float64) - scan.offset_px) / s
    r = old.radius_px / s
    # the smeared fit may have shrunk by up to about the largest drift
    drift = float(np.abs(shifts_px).max()) / s
    r_hi = max(1.5 * r, r + 1.5 * drift)
    m = int(np.ceil(1.2 * r_hi + 0.5 * drift)) + 3
    u0, v0 = int(c[0]) - m, int(c[1]) - m  # may reach past the frame: edges replicated
    crop = np.stack([RegisteredScan._warp(scan.reduced[i], shifts_px[i] / s, (u0, v0),
                                          (2 * m, 2 * m)) for i in range(n)])
    mx, med = crop.max(axis=0), stack_median(crop)
    eps = 0.01 * max(float(np.percentile(mx, 99.5)), 1e-4)
    maps = [_radial_grad_maps(np.log(mx + eps)), _radial_grad_maps(np.log(med + eps))]
    centre, radius, _score = _search_circle(maps, c - (u0, v0), 0.3 * r + 0.5 * drift,
                                            max(0.75 * r, 3.0), r_hi, crop.shape[1:])
    full = scan.to_full(centre + (u0, v0))
    return (float(full[0]), float(full[1])), float(radius * s)


def refit_registered(scan: StackScan, spheres: list[Sphere], shifts_px: np.ndarray, *,
                     search: bool = True, gain: float = 0.8) -> tuple[list[Sphere], int]:
    """Fit the spheres again on the stack registered to frame 1 by ``shifts_px`` (N, 2).

    On a drifting stack the rims smear in the median and max by the drift, and the fit
    shrinks to the disc that every frame covers. With ``search`` the circle is first
    searched again around each sphere (radius from 0.75× up to the drift's worth larger);
    without it (better shifts, spheres already close) the rim is refined from the current
    circle. A new fit replaces the old one only where its rim fits markedly better (RMS
    below ``gain`` × the old one): a wrong drift must not move a good sphere. Returns the
    spheres (same ids) and how many were replaced.
    """
    shifts_px = np.asarray(shifts_px, np.float64).reshape(-1, 2)
    view = registered_view(scan, shifts_px, with_reduced=False)
    out, replaced = [], 0
    for old in spheres:
        c, r = (_search_registered(scan, shifts_px, old) if search
                else (old.center_px, old.radius_px))
        new = refine_sphere(view, c, r, sphere_id=old.id, kind=old.kind, source=old.source)
        if _rounder(new, old, gain):
            out.append(new)
            replaced += 1
        else:
            out.append(old)
    return out, replaced


def refit_still(scan: StackScan, spheres: list[Sphere]) -> list[Sphere]:
    """The spheres found on a stack measured not to drift, fitted again on the silhouette
    of :data:`STILL_QUANTILE` (clear of the contact shadow), from their circles."""
    return [refine_sphere(scan, s.center_px, s.radius_px, sphere_id=s.id, kind=s.kind,
                          source=s.source, quantile=STILL_QUANTILE)
            if s.source == "auto" and s.silhouette_quantile != STILL_QUANTILE else s
            for s in spheres]
