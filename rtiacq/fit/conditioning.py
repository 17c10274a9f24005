"""Can a light set support a model? Design-matrix conditioning and refusals (CALIBRATION.md §7).

All maths in float64. :func:`check_design` raises :class:`~rtiacq.core.errors.FitError` with
the reason when the light set cannot support the model: too few lights, a rank-deficient
design (e.g. a single elevation ring), an ill-conditioned one, or all lights in a narrow cone.
"""

from __future__ import annotations

import warnings

import numpy as np

from rtiacq.core.errors import FitError, RtiacqWarning
from rtiacq.fit.base import Conditioning

#: κ above which a fit is refused, and above which it is only warned about.
KAPPA_REFUSE = 1e4
KAPPA_WARN = 1e2
#: Smallest spread (largest angle of any light from the mean light direction) a fit accepts.
MIN_CONE_DEG = 12.0


def conditioning_of(design: np.ndarray, *, regularisation: float = 0.0) -> Conditioning:
    """κ, rank and max leverage of a design matrix ``design`` (N, K).

    Rank counts singular values above 1e−10·σ_max; κ is σ_max/σ_min (inf when singular).
    """
    A = np.asarray(design, dtype=np.float64)
    s = np.linalg.svd(A, compute_uv=False)
    if s.size == 0 or s[0] == 0:
        return Conditioning(kappa=float("inf"), rank=0, regularisation=regularisation)
    rank = int(np.sum(s > 1e-10 * s[0]))
    kappa = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    lev = float("nan")
    if rank == A.shape[1] and A.shape[0] >= A.shape[1]:
        q, _ = np.linalg.qr(A)
        lev = float(np.max(np.sum(q * q, axis=1)))
    return Conditioning(kappa=kappa, rank=rank, regularisation=regularisation, max_leverage=lev)


def cone_half_angle_deg(lights: np.ndarray) -> float:
    """Largest angle (degrees) between any light and the mean light direction."""
    L = np.asarray(lights, dtype=np.float64)
    m = L.mean(axis=0)
    m /= max(np.linalg.norm(m), 1e-12)
    return float(np.degrees(np.arccos(np.clip(L @ m, -1, 1))).max())


def _describe_lights(lights: np.ndarray) -> str:
    elev = np.degrees(np.arcsin(np.clip(lights[:, 2], -1, 1)))
    rings = np.unique(np.round(elev, 1))
    if len(rings) <= 3:
        return f"{len(lights)} lights at elevation(s) {', '.join(f'{r:g}°' for r in rings)}"
    return f"{len(lights)} lights, elevations {elev.min():.0f}°–{elev.max():.0f}°"


def check_design(model: str, design: np.ndarray, lights: np.ndarray, *,
                 kappa_refuse: float = KAPPA_REFUSE) -> Conditioning:
    """Refuse a light set that cannot support ``model`` (FitError with the reason).

    Parameters
    ----------
    model : name used in messages (e.g. ``"hsh 9 terms"``).
    design : (N, K) design matrix, float64.
    lights : (N, 3) unit directions.

    Returns
    -------
    Conditioning of the design. Warns (RtiacqWarning) when κ > KAPPA_WARN.
    """
    A = np.asarray(design, dtype=np.float64)
    L = np.asarray(lights, dtype=np.float64)
    n, k = A.shape
    if not np.all(np.isfinite(A)):
        raise FitError(f"{model}: light directions contain NaN or inf; check the .lp file")
    if n < k:
        raise FitError(f"{model} needs at least {k} lights, got {n}; "
                       "use a model with fewer terms or more lights")
    cone = cone_half_angle_deg(L)
    if cone < MIN_CONE_DEG:
        raise FitError(f"{model}: all {n} lights lie within {cone:.1f}° of one direction "
                       f"(narrow cone, need ≥ {MIN_CONE_DEG:g}°); relighting would be "
                       "pure extrapolation — spread the lights")
    cond = conditioning_of(A)
    if cond.rank < k:
        raise FitError(f"{model}: the light set supports only {cond.rank} of {k} terms "
                       f"({_describe_lights(L)}); a single elevation ring or too few "
                       "distinct azimuths cannot fix this model — add lights at other "
                       "elevations or pick a smaller model")
    if cond.kappa > kappa_refuse:
        raise FitError(f"{model}: design matrix ill-conditioned (κ = {cond.kappa:.3g} > "
                       f"{kappa_refuse:g}, {_describe_lights(L)}); add lights at other "
                       "elevations or pick a smaller model")
    if cond.kappa > KAPPA_WARN:
        warnings.warn(f"{model}: design matrix poorly conditioned (κ = {cond.kappa:.3g}); "
                      "expect noisy coefficients", RtiacqWarning, stacklevel=2)
    return cond


def pseudo_inverse(design: np.ndarray) -> np.ndarray:
    """SVD pseudo-inverse (K, N) float64 of a full-rank design (N, K), rcond 1e−10."""
    return np.linalg.pinv(np.asarray(design, dtype=np.float64), rcond=1e-10)
