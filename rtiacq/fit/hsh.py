"""HSH fitter: hemispherical harmonics with 4, 9 or 16 terms (CALIBRATION.md §5b)."""

from __future__ import annotations

import time

from rtiacq import __version__
from rtiacq.fit._poly import fit_polynomial
from rtiacq.fit.base import Model
from rtiacq.fit.basis import HSH_CLAMP_RELIGHT, hsh_basis
from rtiacq.fit.lights import FitLights, Stack
from rtiacq.fit.sinks import CoeffSink


def fit_hsh(stack: Stack, lights: FitLights, *, terms: int = 9, fit_space: str = "srgb",
            theta_clamp_rad: float = HSH_CLAMP_RELIGHT, sink: CoeffSink | None = None,
            budget_mb: float = 256.0) -> Model:
    """Fit HSH with ``terms`` (4, 9 or 16; "order" n has n² terms) per pixel and channel.

    The θ clamp ``π/2 − theta_clamp_rad`` is used at fit time and stored for rendering.
    Returns a Model ``hsh`` with coeffs (H, W, terms, 3). Raises FitError when the light set
    cannot support the terms (e.g. fewer distinct elevations than the order).
    """
    if terms not in (4, 9, 16):
        raise ValueError("HSH terms must be 4, 9 or 16")
    t0 = time.perf_counter()
    coeffs, _, rms, cond, clip = fit_polynomial(
        stack, lights, label=f"hsh {terms} terms",
        basis_fn=lambda d: hsh_basis(d, terms, theta_clamp_rad=theta_clamp_rad),
        terms=terms, fit_space=fit_space, sink=sink, budget_mb=budget_mb)
    return Model(model="hsh", params={"terms": terms, "theta_clamp_rad": theta_clamp_rad,
                                      "colorspace": "rgb"},
                 coeffs=coeffs, lights=lights.directions, fit_space=fit_space,
                 size_px=tuple(int(s) for s in stack.size_px), residual_rms=rms,
                 conditioning=cond, per_pixel_lights=lights.per_pixel,
                 info={"lights": lights.describe(), "clipped_values": clip.clipped,
                       "loo_rms_closed_form": clip.loo_rms,
                       "seconds": time.perf_counter() - t0, "rtiacq_version": __version__})
