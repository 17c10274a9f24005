"""Per-pixel lights for the fitters: light directions and intensity factors from a LightField.

A fitter sees the stack through :func:`prepared_bands`: row bands of samples in the fitting
space, already divided by the per-pixel intensity factor ``k_i(p)`` (in linear light, then
sRGB-encoded for the default fit space; INTERFACES.md §3–4). Directions that vary over the
image are handled by operators computed at the light-field grid nodes and blended
bilinearly per pixel (:func:`blended_apply`), as Relight does for PTM (CALIBRATION.md §1f).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from rtiacq.core.colour import linear_to_srgb
from rtiacq.core.errors import FitError, InputError
from rtiacq.core.lightfield import interpolation_matrix


class Stack(Protocol):
    """What the fitters read: ``rtiacq.core.mlic.MLIC`` satisfies it."""

    size_px: tuple[int, int]

    def bands(self, rows: int = ..., *, space: str = ...) -> Iterator[tuple[int, int, np.ndarray]]:
        ...


@dataclass(frozen=True, eq=False)
class FitLights:
    """The lights a fit uses.

    Attributes
    ----------
    directions : (N, 3) float64 unit vectors, one per frame (the image-centre light).
    lightfield : a ``LightField`` (``grid_u`` (G,), ``grid_v`` (G,), ``directions``
        (N, G, G, 3) indexed [frame, v node, u node], ``intensity`` (N, G, G)) or None.
    """

    directions: np.ndarray
    lightfield: Any = None
    _flags: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        d = np.asarray(self.directions, dtype=np.float64)
        if d.ndim != 2 or d.shape[1] != 3:
            raise InputError(f"light directions must be (N, 3), got {d.shape}")
        if not np.all(np.isfinite(d)):
            raise InputError("light directions contain NaN or inf; check the .lp file")
        norm = np.linalg.norm(d, axis=1, keepdims=True)
        if np.any(norm < 1e-9):
            raise InputError("a light direction is the zero vector; check the .lp file")
        object.__setattr__(self, "directions", d / norm)
        lf = self.lightfield
        if lf is not None:
            dirs = np.asarray(lf.directions, dtype=np.float64)
            if dirs.shape[0] != d.shape[0]:
                raise InputError(f"light field has {dirs.shape[0]} frames, the stack "
                                 f"{d.shape[0]}; use the lightfield.npz of this calibration")
            spread = np.max(np.linalg.norm(dirs - dirs[:, :1, :1, :], axis=-1))
            inten = np.asarray(lf.intensity, dtype=np.float64)
            self._flags["per_pixel"] = bool(spread > 1e-6)
            self._flags["intensity"] = bool(np.max(np.abs(inten - 1.0)) > 1e-6)
            if not np.all(np.isfinite(inten)) or np.any(inten <= 0):
                raise InputError("light field intensity must be finite and positive")

    @property
    def n(self) -> int:
        return int(self.directions.shape[0])

    @property
    def per_pixel(self) -> bool:
        """True when the directions vary over the image."""
        return bool(self._flags.get("per_pixel", False))

    @property
    def has_intensity(self) -> bool:
        """True when the intensity factors are not all 1."""
        return bool(self._flags.get("intensity", False))

    def describe(self) -> dict[str, Any]:
        import hashlib
        h = hashlib.sha1(np.round(self.directions, 6).tobytes()).hexdigest()[:16]
        return {"per_pixel_directions": self.per_pixel, "intensity_factors": self.has_intensity,
                "light_set_sha1": h}


def interp_grid_rows(values: np.ndarray, grid_u: np.ndarray, grid_v: np.ndarray,
                     v0: int, v1: int, width: int) -> np.ndarray:
    """Bilinear interpolation of grid values ``(N, Gv, Gu, ...)`` at rows v0…v1−1, columns
    0…width−1 (pixel centres), returning (N, v1−v0, width, ...) float64."""
    vals = np.asarray(values, dtype=np.float64)
    wv = interpolation_matrix(np.asarray(grid_v, np.float64), np.arange(v0, v1, dtype=np.float64))
    wu = interpolation_matrix(np.asarray(grid_u, np.float64), np.arange(width, dtype=np.float64))
    tmp = np.tensordot(wv, vals, axes=([1], [1]))          # (h, N, Gu, ...)
    out = np.tensordot(wu, tmp, axes=([1], [2]))           # (W, h, N, ...)
    out = np.moveaxis(out, (0, 1, 2), (2, 1, 0))           # (N, h, W, ...)
    return out


@dataclass
class ClipCounter:
    """Counts sample values above 1 clipped when encoding to sRGB."""

    clipped: int = 0
    total: int = 0
    loo_rms: float | None = None


def check_frame_count(stack: Stack, n: int) -> None:
    """InputError unless ``stack`` has ``n`` frames (a stack without ``n_frames`` passes; its
    bands are checked as they are read)."""
    got = int(getattr(stack, "n_frames", n))
    if got != n:
        raise InputError(f"the stack has {got} frames but {n} lights")


def prepared_bands(stack: Stack, lights: FitLights, *, fit_space: str, rows: int,
                   counter: ClipCounter | None = None
                   ) -> Iterator[tuple[int, int, np.ndarray]]:
    """Row bands of samples in the fitting space, intensity-corrected.

    Yields ``(v0, v1, X)`` with X float32 (N, v1−v0, W, 3) in [0, 1] (sRGB-encoded or linear
    per ``fit_space``). Raises FitError on NaN/inf samples.
    """
    if fit_space not in ("srgb", "linear"):
        raise ValueError(fit_space)
    lf = lights.lightfield if lights.has_intensity else None
    width = int(stack.size_px[0])
    space = "linear" if (lf is not None or fit_space == "linear") else "srgb"
    native = np.dtype(getattr(stack, "dtype", np.float32))
    check = native.kind == "f"   # integer frames cannot hold NaN/inf
    for v0, v1, band in _prefetch(stack.bands(rows, space=space)):
        if band.shape[0] != lights.n:
            raise InputError(f"the stack has {band.shape[0]} frames but {lights.n} lights")
        X = np.asarray(band, dtype=np.float32)
        if check and not np.all(np.isfinite(X)):
            raise FitError(f"sample values contain NaN or inf in rows {v0}–{v1 - 1}; "
                           "check the input frames")
        if lf is not None:
            k = interp_grid_rows(lf.intensity, lf.grid_u, lf.grid_v, v0, v1, width)
            X = X / k[..., None].astype(np.float32)
            if fit_space == "srgb":
                over = X > 1.0
                if counter is not None:
                    counter.clipped += int(np.count_nonzero(over))
                np.minimum(X, 1.0, out=X)
                X = linear_to_srgb(X).astype(np.float32, copy=False)
        if counter is not None:
            counter.total += X.size
        yield v0, v1, X


def _prefetch(it: Iterator, depth: int = 1) -> Iterator:
    """Produce the next item of ``it`` in a background thread while the caller works on the
    current one (decoding/conversion overlaps the BLAS multiply); errors are re-raised."""
    import queue
    import threading

    q: queue.Queue = queue.Queue(maxsize=depth)
    done = object()
    stop = threading.Event()

    def worker() -> None:
        try:
            for item in it:
                if stop.is_set():
                    return
                q.put(item)
            q.put(done)
        except BaseException as exc:  # noqa: BLE001 - handed to the consumer
            q.put(exc)

    t = threading.Thread(target=worker, daemon=True)
    t.start()
    try:
        while True:
            item = q.get()
            if item is done:
                return
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while t.is_alive():
            try:
                q.get_nowait()
            except queue.Empty:
                t.join(timeout=0.05)


def node_directions(lights: FitLights) -> np.ndarray:
    """(Gv, Gu, N, 3) unit directions at each light-field node (per-pixel lights only)."""
    d = np.asarray(lights.lightfield.directions, dtype=np.float64)   # (N, Gv, Gu, 3)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    return np.moveaxis(d, 0, 2)


def node_operators(lights: FitLights, make: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Evaluate ``make(directions (N, 3)) -> (K, N)`` at every light-field node: (Gv, Gu, K, N)."""
    nd = node_directions(lights)
    gv, gu = nd.shape[:2]
    ops = [[make(nd[j, i]) for i in range(gu)] for j in range(gv)]
    return np.asarray(ops, dtype=np.float64)


def blended_apply(ops: np.ndarray, grid_u: np.ndarray, grid_v: np.ndarray, X: np.ndarray,
                  v0: int) -> np.ndarray:
    """Apply per-node operators ``ops`` (Gv, Gu, K, N), bilinearly blended per pixel, to the
    band ``X`` (N, h, W, C) starting at row ``v0``. Returns (h, W, K, C) float32."""
    n, h, w, c = X.shape
    k = ops.shape[2]
    gu = np.asarray(grid_u, np.float64)
    gv = np.asarray(grid_v, np.float64)
    out = np.zeros((h, w, k, c), dtype=np.float32)
    rows = np.arange(v0, v0 + h, dtype=np.float64)
    cols = np.arange(w, dtype=np.float64)
    jr = np.clip(np.searchsorted(gv, rows, side="right") - 1, 0, len(gv) - 2)
    ic = np.clip(np.searchsorted(gu, cols, side="right") - 1, 0, len(gu) - 2)
    for j in np.unique(jr):
        rsel = np.nonzero(jr == j)[0]
        tv = np.clip((rows[rsel] - gv[j]) / (gv[j + 1] - gv[j]), 0, 1)
        for i in np.unique(ic):
            csel = np.nonzero(ic == i)[0]
            tu = np.clip((cols[csel] - gu[i]) / (gu[i + 1] - gu[i]), 0, 1)
            xs = X[:, rsel[0]:rsel[-1] + 1, csel[0]:csel[-1] + 1, :].reshape(n, -1)
            acc = np.zeros((k, len(rsel), len(csel), c), dtype=np.float32)
            for dj, di, wgt in ((0, 0, np.outer(1 - tv, 1 - tu)), (0, 1, np.outer(1 - tv, tu)),
                                (1, 0, np.outer(tv, 1 - tu)), (1, 1, np.outer(tv, tu))):
                res = (ops[j + dj, i + di].astype(np.float32) @ xs)
                acc += res.reshape(k, len(rsel), len(csel), c) * wgt[None, :, :, None]
            out[rsel[0]:rsel[-1] + 1, csel[0]:csel[-1] + 1] = np.moveaxis(acc, 0, 2)
    return out
