"""Leave-one-out evaluation (CALIBRATION.md §6.2): fit without frame j, relight at its light,
score against its photo; for K evenly spread frames j."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import replace

import numpy as np

from rtiacq.core.colour import linear_to_srgb, srgb_to_linear
from rtiacq.core.errors import InputError
from rtiacq.evaluate import Evaluation, ImageScore, compare
from rtiacq.fit.fitting import FitOptions, fit_model
from rtiacq.fit.lights import FitLights, Stack
from rtiacq.fit.render import render
from rtiacq.relight import relight_image


class SubsetStack:
    """The frames ``keep`` (indices) of a stack, as a stack."""

    def __init__(self, stack: Stack, keep: Sequence[int]) -> None:
        self.stack = stack
        self.keep = np.asarray(keep, dtype=np.intp)
        self.size_px = stack.size_px
        self.n_frames = len(self.keep)
        self.dtype = getattr(stack, "dtype", np.float32)

    def bands(self, rows: int | None = None, *, space: str = "linear"
              ) -> Iterator[tuple[int, int, np.ndarray]]:
        for v0, v1, band in self.stack.bands(rows, space=space):
            yield v0, v1, band[self.keep]


def subset_lights(lights: FitLights, keep: Sequence[int]) -> FitLights:
    """The lights (and light field) of frames ``keep``."""
    lf = lights.lightfield
    if lf is not None:
        k = list(keep)
        lf = replace(lf, frames=[lf.frames[i] for i in k], directions=lf.directions[k],
                     intensity=lf.intensity[k])
    return FitLights(lights.directions[list(keep)], lf)


def spread_indices(n: int, k: int | None) -> list[int]:
    """K indices evenly spread over 0…n−1 (all when k is None or ≥ n)."""
    if k is None or k >= n:
        return list(range(n))
    if k < 1:
        raise InputError("--frames must be at least 1")
    return sorted({int(round(x)) for x in np.linspace(0, n - 1, k)})


def _frame_srgb(stack: Stack, j: int) -> np.ndarray:
    """Frame j as sRGB display values (H, W, 3)."""
    if hasattr(stack, "frame"):
        return stack.frame(j, space="srgb")
    parts = [b[j] for _, _, b in stack.bands(None, space="srgb")]
    return np.concatenate(parts, axis=0)


def leave_one_out(stack: Stack, lights: FitLights, model: str, *,
                  frames: int | None = None, options: FitOptions | None = None,
                  names: Sequence[str] | None = None, space: str = "srgb",
                  mask: np.ndarray | None = None, mask_name: str | None = None,
                  rbf: str | None = None) -> Evaluation:
    """Leave-one-out scores of ``model`` over ``frames`` evenly spread frames (all if None).

    The left-out frame's photo is compared in ``space`` after 8-bit quantisation of the
    render (INTERFACES.md §5). ``mask_name`` names the mask in the result (default
    ``"given"`` when a mask is given).
    """
    n = lights.n
    idx = spread_indices(n, frames)
    names = list(names) if names is not None else [f"frame{j + 1:03d}" for j in range(n)]
    scores = []
    for j in idx:
        keep = [i for i in range(n) if i != j]
        m = fit_model(SubsetStack(stack, keep), subset_lights(lights, keep), model, options)
        if lights.per_pixel or lights.has_intensity:
            # the photo carries the intensity factor; the model does not
            img = np.clip(render(m, lights.directions[j], rbf=rbf), 0, 1)
            if m.fit_space == "srgb":
                img = srgb_to_linear(img)
            img = linear_to_srgb(np.clip(img * _centre_intensity(lights, j), 0, 1))
        else:
            img = relight_image(m, lights.directions[j], rbf=rbf)
        p, s = compare(img, _frame_srgb(stack, j), space=space, mask=mask)
        scores.append(ImageScore(names[j], p, s))
    if mask_name is None and mask is not None:
        mask_name = "given"
    return Evaluation(space=space, mask=mask_name, images=scores)


def _centre_intensity(lights: FitLights, j: int) -> float:
    lf = lights.lightfield
    inten = np.asarray(lf.intensity[j])
    return float(inten[inten.shape[0] // 2, inten.shape[1] // 2])
