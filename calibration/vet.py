"""Vetting automatically found sphere candidates by their highlights (CALIBRATION.md §1a).

A glossy or metallic object can show a trail of bright glints that looks like a sphere's
highlight track, and a circle can be fitted around it. A real mirror sphere differs in what its
highlights imply: it shows a compact highlight in (nearly) every lit frame, and the light
directions it gives agree with the other spheres' (within a few degrees for a directional or
mildly near dome), or its rays meet theirs at the lights (any near dome). Where no two
candidates agree, at most one is a sphere: the one whose lights explain the scene's
shading, if one does so markedly better. Candidates failing these tests are rejected, with
the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from calibration.horizon import below_horizon
from calibration.near import intersect_rays, ray_origins
from calibration.scan import StackScan
from calibration.spheres import renumber
from rtiacq.core.geometry import angle_between_deg


@dataclass(frozen=True)
class Rejection:
    """A rejected candidate: rough centre and radius (full-resolution px) and why."""

    center_px: tuple[float, float]
    radius_px: float
    reason: str


#: the fractions of a candidate's frames with a light below the horizon
#: (:func:`calibration.horizon.below_horizon`) that make it a circle on the object (many)
#: beside a sphere (none)
_BELOW_MANY = 0.2
_BELOW_NONE = 0.02

#: a candidate, even alone, needs a highlight in at least this share of the frames: every
#: sphere of the 40 sweep scenes, the real coin's and the marble's show one in all of them;
#: a clay relief's vein crossing (RealRTI item7, no sphere in the frame) in 12 of 48
MIN_LIT_SHARE = 0.5
#: two candidates' rays meet when the median over frames of the angle between each ray and
#: the direction to the point nearest both is at most this (deg). Measured: real spheres
#: under near domes 0.07-0.13 (33.7° apart at radius 1.75× the field width); a sphere and
#: a glossy facet's glints, or a wrong circle, 17-127
MEET_DEG = 2.0
#: with no two candidates agreeing, the one whose lights leave at most this share of the
#: others' least Lambertian residual is the sphere (a sphere and a metal facet's glints:
#: 0.87 against 5.1)
SHADING_RATIO = 0.5


def pairwise_median_angle_deg(directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Median angle between two candidates' directions over the frames both saw.

    Parameters
    ----------
    directions : (S, N, 3) float unit vectors, NaN where missing.

    Returns
    -------
    (S, S) float64 median angles in degrees (NaN with fewer than 3 common frames) and
    (S, S) int counts of common frames.
    """
    d = np.asarray(directions, dtype=np.float64)
    s_count = d.shape[0]
    ok = np.all(np.isfinite(d), axis=2)
    med = np.full((s_count, s_count), np.nan)
    cnt = np.zeros((s_count, s_count), dtype=int)
    for a in range(s_count):
        for b in range(s_count):
            both = ok[a] & ok[b]
            cnt[a, b] = int(both.sum())
            if a != b and cnt[a, b] >= 3:
                med[a, b] = float(np.median(angle_between_deg(d[a, both], d[b, both])))
    return med, cnt


def pairwise_meet_deg(origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """How far two candidates' rays miss each other: (S, S) median over their common frames
    of the two rays' RMS angle to the point nearest both (:func:`intersect_rays`), in
    degrees; NaN with fewer than 3 common frames.

    ``origins``: (S, N, 3) where each ray leaves its sphere (the highlight's reflection
    point, :func:`calibration.near.ray_origins`); ``directions``: (S, N, 3).
    """
    s_count = len(directions)
    meet = np.full((s_count, s_count), np.nan)
    for a in range(s_count):
        for b in range(a + 1, s_count):
            res = intersect_rays(origins[[a, b]], directions[[a, b]]).residual_deg
            if np.isfinite(res).sum() >= 3:
                meet[a, b] = meet[b, a] = float(np.nanmedian(res))
    return meet


def shading_residuals(reduced: np.ndarray, discs_px: list[tuple[float, float, float]],
                      directions: np.ndarray, *, max_side_px: int = 256) -> np.ndarray:
    """How well each candidate's lights explain the scene's shading: (S,) median over the
    pixels outside every candidate's disc (1.5 r) of the residual share of a per-pixel
    Lambertian fit ``I ≈ l · g`` over the frames every candidate lit. The true lights leave
    what shadows, gloss and near light leave; a glint's lights leave far more.

    ``reduced``: (N, h, w) linear luminance; ``discs_px``: each candidate's (u, v, r) in
    ``reduced``'s pixels; sampled every ``max(h, w) / max_side_px`` pixels.
    """
    d = np.asarray(directions, np.float64)
    both = np.all(np.isfinite(d[..., 0]), axis=0)
    h, w = reduced.shape[1:]
    step = max(1, int(np.ceil(max(h, w) / max_side_px)))
    vv, uu = np.mgrid[0:h:step, 0:w:step]
    keep = np.ones(vv.shape, bool)
    for u, v, r in discs_px:
        keep &= np.hypot(uu - u, vv - v) > 1.5 * r
    if both.sum() < 4 or not keep.any():
        return np.full(len(d), np.nan)
    img = reduced[:, ::step, ::step][both][:, keep].astype(np.float64)   # (N', P)
    img = img[:, img.mean(axis=0) > 0.02 * max(float(img.max()), 1e-12)]  # lit pixels
    if img.shape[1] == 0:
        return np.full(len(d), np.nan)
    energy = (img * img).sum(axis=0)
    out = np.empty(len(d))
    for k in range(len(d)):
        lights = d[k, both]
        g, *_ = np.linalg.lstsq(lights, img, rcond=None)
        out[k] = float(np.median(((img - lights @ g) ** 2).sum(axis=0) / energy))
    return out


def vet_candidates(directions: np.ndarray, *, origins: np.ndarray | None = None,
                   shading: np.ndarray | None = None, min_coverage: float = MIN_LIT_SHARE,
                   agree_deg: float = 25.0) -> tuple[np.ndarray, list[str | None]]:
    """Which sphere candidates to keep.

    Parameters
    ----------
    directions : (S, N, 3) per-candidate light directions, NaN where no highlight.
    origins : (S, N, 3) where each candidate's rays leave it (:func:`pairwise_meet_deg`);
        with them, two candidates whose directions differ also agree where their rays
        meet (:data:`MEET_DEG`).
    shading : (S,) each candidate's :func:`shading_residuals`; with it, where no two
        candidates agree, the one whose lights explain the shading markedly better
        (:data:`SHADING_RATIO`) is kept and the others rejected.
    min_coverage : a candidate must have a highlight in at least this fraction of all the
        frames (and in at least 3).
    agree_deg : two candidates agree when the median angle between their directions over
        common frames is at most this. Spheres far apart under a near dome (radius 3× the
        field width) differ by up to ~20°; a glossy object's glints by tens of degrees.

    Returns
    -------
    keep : (S,) bool
    reasons : per candidate, None when kept, else a one-line reason.
    """
    d = np.asarray(directions, dtype=np.float64)
    s_count, n = d.shape[:2]
    keep = np.ones(s_count, dtype=bool)
    reasons: list[str | None] = [None] * s_count
    if s_count == 0:
        return keep, reasons
    valid = np.all(np.isfinite(d), axis=2).sum(axis=1)
    best = int(valid.max())
    for k in range(s_count):
        if valid[k] < max(3, min_coverage * n):
            keep[k] = False
            than = "" if valid[k] == best else f"; best candidate {best}"
            reasons[k] = (f"a highlight in only {valid[k]} of {n} frames (a sphere shows one "
                          f"in nearly every lit frame{than})")
    # a light below the base plane is no dome's: a candidate that puts many there, beside
    # one that puts (almost) none, is a circle on the object (a 25 px ring in a relief put
    # 46 % of its frames 5° or more below, lights 87° off)
    below = np.array([float(np.mean(below_horizon(d[k, np.all(np.isfinite(d[k]), axis=1)])))
                      if valid[k] else 0.0 for k in range(s_count)])
    if np.any(keep & (below <= _BELOW_NONE)):
        for k in np.flatnonzero(keep & (below > _BELOW_MANY)):
            keep[k] = False
            reasons[k] = (f"its lights would lie below the base plane in {below[k]:.0%} of "
                          f"its frames (another sphere's lie above it): a circle on the "
                          f"object, not a sphere's rim")
    idx = np.flatnonzero(keep)
    if len(idx) >= 2:
        med, _cnt = pairwise_median_angle_deg(d[idx])
        agrees = np.nan_to_num(med, nan=np.inf) <= agree_deg
        meet = np.full_like(med, np.nan)
        if origins is not None and not agrees.all(where=~np.eye(len(idx), dtype=bool)):
            meet = pairwise_meet_deg(np.asarray(origins, np.float64)[idx], d[idx])
            agrees |= np.nan_to_num(meet, nan=np.inf) <= MEET_DEG
        n_agree = agrees.sum(axis=1)
        if n_agree.max() > 0:
            # the largest mutually consistent group wins; loners are glints on the object
            for j, k in enumerate(idx):
                if n_agree[j] == 0:
                    keep[k] = False
                    others = med[j][np.isfinite(med[j])]
                    worst = float(others.min()) if len(others) else float("nan")
                    rays = meet[j][np.isfinite(meet[j])]
                    missed = (f", and its rays miss theirs by ≥ {rays.min():.1f}°"
                              if len(rays) else "")
                    reasons[k] = (f"its light directions disagree with every other sphere's "
                                  f"(median angle ≥ {worst:.1f}° > {agree_deg:g}°){missed}: "
                                  f"a glossy object's glints, not a mirror sphere")
        elif shading is not None:
            # none agree: at most one is a sphere, the one whose lights explain the shading
            sh = np.asarray(shading, np.float64)[idx]
            if np.isfinite(sh).all():
                best = int(np.argmin(sh))
                rest = np.delete(sh, best)
                if sh[best] <= SHADING_RATIO * rest.min():
                    for j, k in enumerate(idx):
                        if j != best:
                            keep[k] = False
                            reasons[k] = (f"no two candidates' lights agree, and its lights "
                                          f"explain the scene's shading far worse than the "
                                          f"best candidate's (Lambertian residual "
                                          f"{sh[j]:.2f} against {sh[best]:.2f}): a glossy "
                                          f"object's glints, not a mirror sphere")
        # when no two candidates agree and the shading cannot tell (a strongly near dome
        # without the rays to say so) none is rejected on it
    return keep, reasons


def drop_rejected(spheres: list, highlights: list, arrays: list[np.ndarray],
                  directions: np.ndarray, *, normals: np.ndarray, scan: StackScan
                  ) -> tuple[list, list, list[np.ndarray], list[Rejection]]:
    """Apply :func:`vet_candidates` to found spheres and everything indexed by sphere.

    ``arrays`` are (S, ...) per-sphere arrays (directions, uncertainties, normals) filtered
    the same way; the kept spheres and their highlights are renumbered 1..K. ``normals``
    (S, N, 3) place each ray on its sphere; ``scan``'s reduced stack gives the shading.
    """
    shading = None
    if len(spheres) > 1:   # only candidates that disagree are judged by their shading
        discs = [(*scan.to_reduced(s.center_px), s.radius_px / scan.scale) for s in spheres]
        shading = shading_residuals(scan.reduced, discs, directions)
    keep, reasons = vet_candidates(directions, origins=ray_origins(spheres, normals,
                                                                   scan.size_px),
                                   shading=shading)
    rejected = [Rejection((round(s.center_px[0], 2), round(s.center_px[1], 2)),
                          round(s.radius_px, 2), r)
                for s, r, k in zip(spheres, reasons, keep, strict=True) if not k]
    kept = [i for i in range(len(spheres)) if keep[i]]
    new_spheres = renumber([spheres[i] for i in kept])
    new_hl = [[replace(h, sphere=j + 1) for h in highlights[i]] for j, i in enumerate(kept)]
    return new_spheres, new_hl, [a[kept] for a in arrays], rejected


def rejection_summary(rejected: list[Rejection]) -> str:
    """One line for ``calibration.json`` ``steps``: each rejected candidate and why."""
    return (f"{len(rejected)} candidate(s) rejected by their highlights: " + "; ".join(
        f"({r.center_px[0]:.0f}, {r.center_px[1]:.0f}) r {r.radius_px:.0f}: {r.reason}"
        for r in rejected))
