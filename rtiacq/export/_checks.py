"""What each viewer format can hold; refusals are :class:`ExportError` with the reason."""

from __future__ import annotations

import numpy as np

from rtiacq.core.errors import ExportError
from rtiacq.export._quant import row_bands
from rtiacq.fit.base import Model


def require_srgb(model: Model, fmt: str) -> None:
    """Viewers evaluate models on display values: a linear-light fit cannot be exported."""
    if model.fit_space != "srgb":
        raise ExportError(f"the model was fitted in {model.fit_space} light but {fmt} viewers "
                          "evaluate display (sRGB) values; refit with --fit-space srgb to export it")


def require_model(model: Model, fmt: str, allowed: tuple[str, ...]) -> None:
    """Refuse a model kind the format cannot store."""
    if model.model not in allowed:
        raise ExportError(f"{fmt} stores only {', '.join(allowed)} models, not {model.model}; "
                          "fit one of those or choose another --format")


def require_hsh_terms(model: Model, fmt: str) -> None:
    """RTIViewer and OpenLIME evaluate at most 9 HSH terms (FORMATS.md §3.3)."""
    if model.model == "hsh" and model.n_terms not in (4, 9):
        raise ExportError(f"an HSH model with {model.n_terms} terms cannot be exported to {fmt}: "
                          "the viewers evaluate at most 9 terms; keep it in the model folder or "
                          "refit with --model hsh3")


def require_finite(model: Model, fmt: str) -> None:
    """NaN or inf coefficients cannot be quantised."""
    for name in ("coeffs", "chroma", "basis", "mean"):
        a = getattr(model, name)
        if a is None:
            continue
        # 128 MiB of float64 per band is 2**24 values: no full-size temporaries
        bands = row_bands(len(a), a[0].size, budget_mb=128.0)
        if not all(np.isfinite(a[r]).all() for r in bands):
            raise ExportError(f"the model's {name} contain NaN or inf values; {fmt} export "
                              "needs finite coefficients (refit the model)")
