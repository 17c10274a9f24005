"""Per-sphere light directions, their fusion, and the directional-vs-near decision (§1f).

Arrays: ``directions`` (S, N, 3) float64 per sphere and frame, NaN where a sphere gave no
light; ``uncertainty_deg`` (S, N), inf where missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtiacq.core.geometry import angle_between_deg


@dataclass(frozen=True)
class FusedLights:
    """Uncertainty-weighted mean direction per frame.

    ``directions`` (N, 3) (NaN where no sphere saw the light), ``uncertainty_deg`` (N,),
    ``spheres_used`` list of sphere-id lists, ``residual_deg`` (S, N) angle of each sphere's
    direction to the fused one (NaN where missing).
    """

    directions: np.ndarray
    uncertainty_deg: np.ndarray
    spheres_used: list[list[int]]
    residual_deg: np.ndarray


def fuse_directions(directions: np.ndarray, uncertainty_deg: np.ndarray, *,
                    sphere_ids: list[int] | None = None,
                    usable: np.ndarray | None = None) -> FusedLights:
    """``l = normalize(Σ_s w_s l_s)`` with ``w_s = 1/σ_s²`` over the usable spheres.

    Parameters
    ----------
    directions : (S, N, 3) per-sphere unit vectors, NaN where missing.
    uncertainty_deg : (S, N) one-sigma uncertainties.
    usable : (S, N) bool, default: finite directions.
    """
    d = np.asarray(directions, dtype=np.float64)
    s_count, n = d.shape[:2]
    ids = list(range(1, s_count + 1)) if sphere_ids is None else list(sphere_ids)
    sig = np.asarray(uncertainty_deg, dtype=np.float64)
    ok = np.all(np.isfinite(d), axis=2) & np.isfinite(sig)
    if usable is not None:
        ok &= usable
        # a frame where every sphere is flagged still gets the flagged ones
        none = ~ok.any(axis=0)
        ok[:, none] = (np.all(np.isfinite(d), axis=2) & np.isfinite(sig))[:, none]
    w = np.where(ok, 1.0 / np.maximum(sig, 1e-3) ** 2, 0.0)
    acc = np.einsum("sn,snk->nk", w, np.where(ok[..., None], d, 0.0))
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    fused = np.where(norm > 0, acc / np.where(norm > 0, norm, 1), np.nan)
    wsum = w.sum(axis=0)
    unc = np.where(wsum > 0, 1.0 / np.sqrt(np.where(wsum > 0, wsum, 1)), np.inf)
    used = [[ids[s] for s in range(s_count) if ok[s, i]] for i in range(n)]
    resid = np.where(np.all(np.isfinite(d), axis=2), angle_between_deg(d, fused[None]), np.nan)
    return FusedLights(fused, unc, used, resid)


@dataclass(frozen=True)
class ModelChoice:
    """The light model chosen and why; ``disagreement_deg`` is the median over frames of the
    largest angle between two spheres' directions, ``ratio`` that disagreement over the
    expected one from the uncertainties."""

    chosen: str
    reason: str
    disagreement_deg: float | None
    ratio: float | None


#: near lights need the spheres' rays to meet this many times closer than their
#: directions agree (median over frames): near sweep scenes 78-490×; directional ones whose
#: spheres disagree by a bias of their fits, 0.5-3.9× (four chrome spheres in the corners
#: under an 85 mm lens: 2.1° apart, 4.2× their spread, their rays 2.1° apart at the
#: nearest point); the real coin's glass balls 2.6×
MEET_RATIO = 5.0


def choose_light_model(directions: np.ndarray, uncertainty_deg: np.ndarray, *,
                       requested: str = "auto", ratio_threshold: float = 4.0,
                       min_disagreement_deg: float = 0.3,
                       meet_deg: float | None = None) -> ModelChoice:
    """Directional when the spheres agree within their uncertainties, else near.

    For every frame seen by two or more spheres the largest pairwise angle is compared with
    ``sqrt(σ_a² + σ_b²)``; near is chosen when the median ratio exceeds ``ratio_threshold``
    and the median disagreement exceeds ``min_disagreement_deg``, and, given ``meet_deg``
    (how closely the rays meet: :attr:`calibration.near.Positions.median_residual_deg`),
    where that is at
    most the disagreement over :data:`MEET_RATIO`: parallax makes the rays meet at the
    LEDs, a bias of the spheres' fits does not.
    """
    d = np.asarray(directions, dtype=np.float64)
    sig = np.asarray(uncertainty_deg, dtype=np.float64)
    s_count, n = d.shape[:2]
    ok = np.all(np.isfinite(d), axis=2) & np.isfinite(sig)
    dis, rat = [], []
    for i in range(n):
        idx = np.nonzero(ok[:, i])[0]
        if len(idx) < 2:
            continue
        worst, worst_r = 0.0, 0.0
        for a in range(len(idx)):
            for b in range(a + 1, len(idx)):
                sa, sb = idx[a], idx[b]
                ang = float(angle_between_deg(d[sa, i], d[sb, i]))
                exp = float(np.hypot(sig[sa, i], sig[sb, i]))
                worst = max(worst, ang)
                worst_r = max(worst_r, ang / max(exp, 1e-3))
        dis.append(worst)
        rat.append(worst_r)
    med_d = float(np.median(dis)) if dis else None
    med_r = float(np.median(rat)) if rat else None
    if requested in ("directional", "near", "affine"):
        if requested != "directional" and (med_d is None):
            raise ValueError("needs two spheres")
        return ModelChoice(requested, f"asked for {requested} (--light-model)", med_d, med_r)
    if med_d is None:
        why = ("one sphere" if s_count == 1 else
               f"no light seen by two of the {s_count} spheres")
        return ModelChoice("directional", f"{why}: one direction per frame, no parallax to "
                           "measure", None, None)
    if med_r > ratio_threshold and med_d > min_disagreement_deg:
        if meet_deg is not None and meet_deg * MEET_RATIO > med_d:
            return ModelChoice("directional", f"the spheres disagree by {med_d:.2f}° (median "
                               f"over frames, {med_r:.1f}× their expected spread), but their "
                               f"rays meet no closer ({meet_deg:.2f}° median at the point "
                               f"nearest them, more than 1/{MEET_RATIO:g} of it): a bias of "
                               f"the spheres' fits, not parallax; the lights are taken as far",
                               med_d, med_r)
        met = "" if meet_deg is None else f", and their rays meet within {meet_deg:.2f}°"
        return ModelChoice("near", f"the spheres disagree by {med_d:.2f}° (median over frames), "
                           f"{med_r:.1f}× their expected spread{met}: the lights are near; 3D "
                           f"positions by ray intersection", med_d, med_r)
    return ModelChoice("directional", f"the spheres agree within their uncertainties "
                       f"({med_d:.2f}° median disagreement, {med_r:.1f}× the expected "
                       f"spread ≤ {ratio_threshold:g}×): the lights are far", med_d, med_r)
