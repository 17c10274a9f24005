"""One entry point for every fitter: model names as the CLI spells them, options, and
streaming the coefficients straight into a model folder."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any

from rtiacq.core.errors import FitError
from rtiacq.fit.base import Model
from rtiacq.fit.lights import FitLights, Stack

#: Model names accepted by ``rtiacq fit --model`` (``hshK`` has K² terms).
MODEL_CHOICES = ("ptm", "lptm", "hsh2", "hsh3", "hsh4", "rbf", "bilinear", "normals")


@dataclass(frozen=True)
class FitOptions:
    """Options of :func:`fit_model` (CLI.md ``rtiacq fit``)."""

    fit_space: str = "srgb"
    planes: int | None = None
    sigma: float | None = None
    grid: int = 8
    robust: str = "mu-sigma"
    seed: int = 0
    budget_mb: float = 256.0


def parse_model(name: str) -> tuple[str, int]:
    """``"hsh3"`` → ``("hsh", 9)``, ``"ptm"`` → ``("ptm", 6)``; FitError for an unknown name."""
    key = str(name).strip().lower()
    if key == "neural":
        raise FitError("the neural model is not built in this rtiacq yet; choose one of "
                       f"{', '.join(MODEL_CHOICES)}")
    if key not in MODEL_CHOICES:
        raise FitError(f"unknown model {name!r}; choose one of {', '.join(MODEL_CHOICES)}")
    if key.startswith("hsh"):
        return "hsh", int(key[3:]) ** 2
    return key, {"ptm": 6, "lptm": 6}.get(key, 0)


def coeff_shape(name: str, size_px: tuple[int, int], options: FitOptions) -> tuple[int, ...] | None:
    """Shape (H, W, K, C) of coeffs.npy for model ``name`` (None for normals)."""
    kind, terms = parse_model(name)
    W, H = (int(s) for s in size_px)
    if kind == "normals":
        return None
    if kind in ("rbf", "bilinear"):
        return (H, W, options.planes or 9, 1)
    return (H, W, terms, 1 if kind == "lptm" else 3)


def fit_model(stack: Stack, lights: FitLights, name: str, options: FitOptions | None = None, *,
              out: str | os.PathLike | None = None,
              input_info: dict[str, Any] | None = None) -> Model:
    """Fit model ``name`` (one of :data:`MODEL_CHOICES`) to ``stack``.

    With ``out`` the model folder is written there (coefficients streamed band by band, the
    folder appears whole or not at all) and the returned model's arrays are memory-mapped.
    """
    from rtiacq.fit.model_folder import model_folder

    opts = options or FitOptions()
    if opts.fit_space not in ("srgb", "linear"):
        raise FitError(f"unknown fit space {opts.fit_space!r}; use srgb or linear")
    kind, _ = parse_model(name)
    if out is None:
        return _dispatch(stack, lights, name, opts, None, None)
    t0 = time.perf_counter()
    with model_folder(out) as w:
        shape = coeff_shape(name, stack.size_px, opts)
        sink = w.sink("coeffs", shape) if shape is not None else None
        chroma = w.sink("chroma", shape[:2] + (3,)) if kind == "lptm" else None
        model = _dispatch(stack, lights, name, opts, sink, chroma)
        model = model.with_info(seconds=time.perf_counter() - t0)
        w.finish(model, input_info=input_info)
    return model


def _dispatch(stack: Stack, lights: FitLights, name: str, o: FitOptions, sink, chroma) -> Model:
    kind, terms = parse_model(name)
    if kind in ("ptm", "lptm"):
        from rtiacq.fit.ptm import fit_ptm
        return fit_ptm(stack, lights, lrgb=kind == "lptm", fit_space=o.fit_space, terms=terms,
                       sink=sink, chroma_sink=chroma, budget_mb=o.budget_mb)
    if kind == "hsh":
        from rtiacq.fit.hsh import fit_hsh
        return fit_hsh(stack, lights, terms=terms, fit_space=o.fit_space, sink=sink,
                       budget_mb=o.budget_mb)
    if kind == "rbf":
        from rtiacq.fit.rbf import fit_rbf
        return fit_rbf(stack, lights, planes=o.planes or 9, sigma=o.sigma,
                       fit_space=o.fit_space, seed=o.seed, sink=sink, budget_mb=o.budget_mb)
    if kind == "bilinear":
        from rtiacq.fit.bilinear import fit_bilinear
        return fit_bilinear(stack, lights, grid=o.grid, planes=o.planes or 9, sigma=o.sigma,
                            fit_space=o.fit_space, seed=o.seed, sink=sink,
                            budget_mb=o.budget_mb)
    from rtiacq.fit.normals import fit_normals
    return fit_normals(stack, lights, robust=o.robust, budget_mb=o.budget_mb)
