"""Vetting automatically found sphere candidates by their highlights (CALIBRATION.md §1a).

A glossy or metallic object can show a trail of bright glints that looks like a sphere's
highlight track, and a circle can be fitted around it. A real mirror sphere differs in what its
highlights imply: it shows a compact highlight in (nearly) every lit frame, and the light
directions it gives agree with the other spheres' (within a few degrees for a directional or
mildly near dome). Candidates failing these tests are rejected, with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from calibration.horizon import below_horizon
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


def vet_candidates(directions: np.ndarray, *, min_coverage: float = 0.5,
                   agree_deg: float = 25.0) -> tuple[np.ndarray, list[str | None]]:
    """Which sphere candidates to keep.

    Parameters
    ----------
    directions : (S, N, 3) per-candidate light directions, NaN where no highlight.
    min_coverage : a candidate must have a highlight in at least this fraction of the frames
        of the best-covered candidate.
    agree_deg : two candidates agree when the median angle between their directions over
        common frames is at most this. Spheres far apart under a near dome (radius 3× the
        field width) differ by up to ~13°; a glossy object's glints by tens of degrees.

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
        if valid[k] < max(3, min_coverage * best):
            keep[k] = False
            reasons[k] = (f"a highlight in only {valid[k]} of {n} frames (a sphere shows one "
                          f"in nearly every lit frame; best candidate {best})")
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
        n_agree = agrees.sum(axis=1)
        if n_agree.max() > 0:
            # the largest mutually consistent group wins; loners are glints on the object
            for j, k in enumerate(idx):
                if n_agree[j] == 0:
                    keep[k] = False
                    others = med[j][np.isfinite(med[j])]
                    worst = float(others.min()) if len(others) else float("nan")
                    reasons[k] = (f"its light directions disagree with every other sphere's "
                                  f"(median angle ≥ {worst:.1f}° > {agree_deg:g}°): a glossy "
                                  f"object's glints, not a mirror sphere")
        # when no two candidates agree (a strongly near dome: spheres at the frame's ends
        # see the LEDs from directions tens of degrees apart) none is rejected on it
    return keep, reasons


def drop_rejected(spheres: list, highlights: list, arrays: list[np.ndarray],
                  directions: np.ndarray) -> tuple[list, list, list[np.ndarray], list[Rejection]]:
    """Apply :func:`vet_candidates` to found spheres and everything indexed by sphere.

    ``arrays`` are (S, ...) per-sphere arrays (directions, uncertainties, normals) filtered
    the same way; the kept spheres and their highlights are renumbered 1..K.
    """
    keep, reasons = vet_candidates(directions)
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
