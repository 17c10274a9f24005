"""Shared engine of the polynomial fitters (PTM, LRGB PTM, HSH): one pseudo-inverse per light
set, one matrix multiply per row band (CALIBRATION.md §5, §7.3)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rtiacq.fit.base import Conditioning
from rtiacq.fit.conditioning import check_design, pseudo_inverse
from rtiacq.fit.lights import (
    ClipCounter,
    FitLights,
    Stack,
    blended_apply,
    check_frame_count,
    interp_grid_rows,
    node_directions,
    node_operators,
    prepared_bands,
)
from rtiacq.fit.native import (
    fast_rows,
    float_band,
    interleave_terms,
    native_scale,
    ordered_map,
    row_bands,
    scratch,
)
from rtiacq.fit.sinks import ArraySink, CoeffSink

_RESIDUAL_STRIDE = 64  # residual measured exactly on every 64th row


def lrgb_weights(directions: np.ndarray) -> np.ndarray:
    """Relight's LRGB mean-colour weights ``0.25 − (asin(l_z)/(π/2) − 0.5)²``, (N,) float64."""
    lz = np.clip(np.asarray(directions, np.float64)[:, 2], -1, 1)
    return np.maximum(0.25 - (np.arcsin(lz) / (np.pi / 2) - 0.5) ** 2, 1e-6)


def band_rows(n: int, width: int, *, budget_mb: float = 256.0) -> int:
    """Rows per band so that one float32 (N, rows, W, 3) band stays within ``budget_mb``."""
    return int(max(1, min(4096, budget_mb * 2**20 // max(1, n * width * 3 * 4))))


def fit_polynomial(stack: Stack, lights: FitLights, *, label: str,
                   basis_fn: Callable[[np.ndarray], np.ndarray], terms: int, fit_space: str,
                   lrgb: bool = False, sink: CoeffSink | None = None,
                   chroma_sink: CoeffSink | None = None, budget_mb: float = 256.0
                   ) -> tuple[np.ndarray, np.ndarray | None, float, Conditioning, ClipCounter]:
    """Least-squares fit of ``basis_fn`` (N, 3) → (N, K) per pixel and channel.

    Returns ``(coeffs (H, W, K, C), chroma (H, W, 3) or None, residual_rms, conditioning,
    clip counter)``; C = 1 with chroma for ``lrgb`` (luminance factor polynomial), else 3.
    """
    W, H = (int(s) for s in stack.size_px)
    n = lights.n
    design = basis_fn(lights.directions)
    cond = check_design(label, design, lights.directions)
    if lights.per_pixel:
        corners = node_directions(lights)[[0, 0, -1, -1], [0, -1, 0, -1]]
        for d in corners:  # the light set must support the model everywhere
            check_design(label, basis_fn(d), d)
        ops = node_operators(lights, lambda d: pseudo_inverse(basis_fn(d)))
    pinv = pseudo_inverse(design)
    pinv32 = pinv.astype(np.float32)
    wl = lrgb_weights(lights.directions).astype(np.float32)
    C = 1 if lrgb else 3
    sink = sink or ArraySink((H, W, terms, C))
    if lrgb:
        chroma_sink = chroma_sink or ArraySink((H, W, 3))
    counter = ClipCounter()
    sq, cnt, loo_sq = 0.0, 0, 0.0
    nband = 0
    lev = np.clip(np.sum(design * pinv.T, axis=1), 0.0, 1.0 - 1e-9)
    scale = None if lrgb else native_scale(stack, lights, fit_space)
    if scale is not None:
        check_frame_count(stack, n)
        return _fit_native(stack, design, pinv, lev, scale, sink, H, W,
                           terms, cond, counter)
    rows = band_rows(n, W, budget_mb=budget_mb)
    for v0, v1, X in prepared_bands(stack, lights, fit_space=fit_space, rows=rows,
                                    counter=counter):
        h = v1 - v0
        if lrgb:
            chroma = np.tensordot(wl / wl.sum(), X, axes=(0, 0))          # (h, W, 3)
            luma = chroma.sum(axis=-1)
            safe = np.where(luma > 1e-6, luma, 1.0).astype(np.float32)
            Y = (X.sum(axis=-1) / safe)[..., None]                          # (N, h, W, 1)
            Y[:, luma <= 1e-6] = 0.0
            data = Y
            chroma_sink.write(v0, v1, chroma.astype(np.float32))
        else:
            data = X
        flat = data.reshape(n, -1)
        if lights.per_pixel:
            band = blended_apply(ops, lights.lightfield.grid_u, lights.lightfield.grid_v,
                                 data, v0)
            cf = np.moveaxis(band, 2, 0).reshape(terms, -1)
        else:
            cf = pinv32 @ flat                                             # (K, h·W·C)
            band = np.moveaxis(cf.reshape(terms, h, W, C), 0, 2)
        sink.write(v0, v1, band)
        nband += 1
        if (nband - 1) % 2:
            continue   # residual sampled on every other band
        res = _residual(X, data, band, cf, design, basis_fn, lights, v0, W,
                        chroma if lrgb else None)
        sq += float(np.sum(res * res))
        cnt += res.size
        if not lights.per_pixel:   # closed-form leave-one-out residual r_i / (1 − h_i)
            loo = res / (1.0 - lev)[:, None, None]
            loo_sq += float(np.sum(loo * loo))
    rms = float(np.sqrt(sq / max(cnt, 1)))
    counter.loo_rms = float(np.sqrt(loo_sq / max(cnt, 1))) if not lights.per_pixel else None
    return (sink.result(), chroma_sink.result() if lrgb else None, rms, cond, counter)


def _fit_native(stack: Stack, design: np.ndarray, pinv: np.ndarray, lev: np.ndarray,
                scale: float, sink: CoeffSink, H: int, W: int, terms: int,
                cond: Conditioning, counter: ClipCounter):
    """Fast path (directional lights, native integers in the fit space): per band one float32
    conversion, one GEMM ``(K, N) @ (N, h·W·3)`` with the 1/max scale folded into the
    pseudo-inverse, one interleave into (h, W, K, 3); bands run on several threads. The
    residual is measured exactly on every 64th image row."""
    n = design.shape[0]
    p32 = (pinv * scale).astype(np.float32)

    def work(vv: tuple[int, int]):
        v0, v1 = vv
        h = v1 - v0
        X = float_band(stack.native_band(v0, v1))                          # (N, h, W, 3)
        cf = np.matmul(p32, X.reshape(n, -1), out=scratch("coeffs", (terms, X[0].size)))
        band = interleave_terms(cf, h, W, 3)
        sub = np.nonzero((np.arange(v0, v1) % _RESIDUAL_STRIDE) == 0)[0]
        sq = loo = 0.0
        cnt = 0
        if sub.size:
            cs = cf.reshape(terms, h, -1)[:, sub].astype(np.float64)      # (K, s, W·3)
            pred = design @ cs.reshape(terms, -1)                          # (N, s·W·3)
            obs = X[:, sub].reshape(n, -1).astype(np.float64) * scale
            res = obs - pred
            sq = float(np.sum(res * res))
            cnt = res.size
            r2 = res / (1.0 - lev)[:, None]
            loo = float(np.sum(r2 * r2))
        return v0, v1, band, sq, cnt, loo, X.size

    sq, cnt, loo_sq = 0.0, 0, 0.0
    rows = fast_rows(n, W, on_disk=bool(getattr(stack, "on_disk", False)))
    for v0, v1, band, s, c, lo, size in ordered_map(work, row_bands(H, rows)):
        sink.write(v0, v1, band)
        sq += s
        cnt += c
        loo_sq += lo
        counter.total += size
    counter.loo_rms = float(np.sqrt(loo_sq / max(cnt, 1)))
    return (sink.result(), None, float(np.sqrt(sq / max(cnt, 1))), cond, counter)


def _residual(X: np.ndarray, data: np.ndarray, band: np.ndarray, cf: np.ndarray,
              design: np.ndarray, basis_fn: Callable[[np.ndarray], np.ndarray],
              lights: FitLights, v0: int, width: int, chroma: np.ndarray | None) -> np.ndarray:
    """Colour residual (float64) on a subsample: every 64th row of the band (directional
    lights) or the band's first row (per-pixel lights)."""
    n = X.shape[0]
    if lights.per_pixel:
        lf = lights.lightfield
        dirs = interp_grid_rows(lf.directions, lf.grid_u, lf.grid_v, v0, v0 + 1, width)[:, 0]
        dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)                # (N, W, 3)
        B = basis_fn(dirs)                                                 # (N, W, K)
        pred = np.einsum("nwk,wkc->nwc", B, band[0].astype(np.float64))     # (N, W, C)
        obs = X[:, 0].astype(np.float64)
        if chroma is not None:
            pred = pred * chroma[0][None].astype(np.float64)
    else:
        c = data.shape[-1]
        h = X.shape[1]
        k = cf.shape[0]
        cs = cf.reshape(k, h, -1)[:, ::_RESIDUAL_STRIDE].astype(np.float64)  # whole rows
        pred = (design @ cs.reshape(k, -1)).reshape(n, -1, c)               # (N, P, C)
        obs = X[:, ::_RESIDUAL_STRIDE].reshape(n, -1, 3).astype(np.float64)
        if chroma is not None:
            pred = pred * chroma[::_RESIDUAL_STRIDE].reshape(1, -1, 3).astype(np.float64)
    return obs - pred
