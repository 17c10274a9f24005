"""Which frames' lights are least certain, and why (for calibration.json and the report)."""

from __future__ import annotations

import numpy as np

from calibration.lights import FusedLights


def worst_frames(names, dirs, unc, fused: FusedLights, flags, *, count: int = 5) -> list[dict]:
    """The frames whose estimate is least certain, with the measured reason.

    With two or more spheres: largest angle of a sphere's direction to the fused one; with
    one sphere: largest uncertainty. The reason names grazing elevation, clipped or rim
    highlights, or else a disagreement beyond the uncertainties.
    """
    n = len(names)
    spread = np.nanmax(np.where(np.isfinite(fused.residual_deg), fused.residual_deg, -1), axis=0)
    multi = np.isfinite(dirs[..., 0]).sum(axis=0) >= 2
    key = np.where(multi, spread, fused.uncertainty_deg)
    key = np.where(np.isfinite(key), key, -1)
    out = []
    for i in np.argsort(-key)[:min(count, n)]:
        if key[i] < 0:
            continue
        d = fused.directions[i]
        el = float(np.degrees(np.arcsin(np.clip(d[2], -1, 1)))) if np.isfinite(d[2]) else None
        why = []
        if el is not None and el < 10:
            why.append(f"grazing light (elevation {el:.1f}°): highlight near the rim, "
                       "foreshortened")
        why += [f for f in flags[i] if "clipped" in f or "rim" in f or "shadow" in f]
        if multi[i] and not why:
            exp = float(np.sqrt(np.nansum(np.where(np.isfinite(unc[:, i]), unc[:, i], 0) ** 2)))
            why.append(f"spheres disagree by {spread[i]:.2f}° against {exp:.2f}° expected")
        if not why:
            why.append(f"uncertainty {fused.uncertainty_deg[i]:.2f}° from the highlight spread "
                       "and its position on the sphere")
        out.append({"frame": names[i], "spread_deg": None if not multi[i] else
                    round(float(spread[i]), 4),
                    "uncertainty_deg": round(float(fused.uncertainty_deg[i]), 4),
                    "elevation_deg": None if el is None else round(el, 2),
                    "why": "; ".join(why)})
    return out
