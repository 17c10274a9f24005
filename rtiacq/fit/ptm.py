"""PTM fitters: per-channel RGB PTM and luminance (LRGB) PTM (CALIBRATION.md §5a).

Coefficients are in Relight's term order ``[1, lx, ly, lx², lx·ly, ly²]``
(:func:`rtiacq.fit.basis.ptm_basis`), on the 0–1 scale of the fitting space.
"""

from __future__ import annotations

import time

from rtiacq import __version__
from rtiacq.fit._poly import fit_polynomial
from rtiacq.fit.base import Model
from rtiacq.fit.basis import ptm_basis
from rtiacq.fit.lights import FitLights, Stack
from rtiacq.fit.sinks import CoeffSink


def fit_ptm(stack: Stack, lights: FitLights, *, lrgb: bool = False, fit_space: str = "srgb",
            terms: int = 6, sink: CoeffSink | None = None,
            chroma_sink: CoeffSink | None = None, budget_mb: float = 256.0) -> Model:
    """Fit a PTM to every pixel.

    Parameters
    ----------
    stack : the MLIC (row bands (N, h, W, 3)).
    lights : per-frame directions and optional light field.
    lrgb : fit one luminance polynomial per pixel times a base colour (``lptm``).
    fit_space : "srgb" (default, display values) or "linear".
    terms : 6 (second degree) or 3 (first degree).

    Returns
    -------
    Model ``ptm`` (coeffs (H, W, terms, 3)) or ``lptm`` (coeffs (H, W, terms, 1), chroma).

    Raises
    ------
    FitError
        Light set cannot support the model, or NaN/inf samples.
    """
    t0 = time.perf_counter()
    name = "lptm" if lrgb else "ptm"
    coeffs, chroma, rms, cond, clip = fit_polynomial(
        stack, lights, label=f"{name} {terms} terms", basis_fn=lambda d: ptm_basis(d, terms),
        terms=terms, fit_space=fit_space, lrgb=lrgb, sink=sink, chroma_sink=chroma_sink,
        budget_mb=budget_mb)
    return Model(model=name, params={"terms": terms, "colorspace": "lrgb" if lrgb else "rgb",
                                     "order": "relight"},
                 coeffs=coeffs, chroma=chroma, lights=lights.directions, fit_space=fit_space,
                 size_px=tuple(int(s) for s in stack.size_px), residual_rms=rms,
                 conditioning=cond, per_pixel_lights=lights.per_pixel,
                 info={"lights": lights.describe(), "clipped_values": clip.clipped,
                       "loo_rms_closed_form": clip.loo_rms,
                       "seconds": time.perf_counter() - t0, "rtiacq_version": __version__})
