"""Shared PCA engine of the RBF and bilinear fitters (Relight ``mrgb``, CALIBRATION.md §5c–d).

Pass 1 samples pixels (seeded, about ``n_samples`` of them) and computes the mean and the first
``planes`` principal components of the per-pixel vectors (D values × 3 colours, after an
optional linear resampling ``T`` (D, N) of the N samples); pass 2 projects every pixel with one
matrix multiply per band: ``q = E·(T b − μ)``.
"""

from __future__ import annotations

import numpy as np

from rtiacq.core.errors import FitError
from rtiacq.fit._poly import band_rows
from rtiacq.fit.lights import (
    ClipCounter,
    FitLights,
    Stack,
    blended_apply,
    check_frame_count,
    node_operators,
    prepared_bands,
)
from rtiacq.fit.native import fast_rows, float_planes, native_scale, ordered_map, row_bands
from rtiacq.fit.sinks import ArraySink, CoeffSink

_RES_ROWS = 16  # residual measured exactly on every 16th row


def _transformed(X: np.ndarray, T: np.ndarray | None, ops: np.ndarray | None,
                 lights: FitLights, v0: int) -> np.ndarray:
    """(P, D·3) float32 vectors of a band X (N, h, W, 3)."""
    n, h, w, _ = X.shape
    if ops is not None:
        y = blended_apply(ops, lights.lightfield.grid_u, lights.lightfield.grid_v, X, v0)
        return y.reshape(h * w, -1)                                  # (P, D, 3) → (P, 3D)
    Xp = np.moveaxis(X.reshape(n, h * w, 3), 1, 0)                   # (P, N, 3) view
    if T is None:
        return Xp.reshape(h * w, n * 3)
    y = T.astype(np.float32) @ X.reshape(n, -1)                      # (D, P·3), one BLAS call
    return np.ascontiguousarray(np.moveaxis(y.reshape(-1, h * w, 3), 1, 0)).reshape(h * w, -1)


def _sampled_rows(stack: Stack, lights: FitLights, *, fit_space: str, n_samples: int
                  ) -> np.ndarray | None:
    """Evenly spaced whole rows (about ``n_samples`` pixels) read straight from an in-memory
    stack's native frames, as float32 (N, rows, W, 3) in the fit space; None when the stack
    is on disk or per-pixel corrections apply (then pass 1 reads every band)."""
    if (lights.per_pixel or lights.has_intensity or not hasattr(stack, "native")
            or getattr(stack, "on_disk", True) or not hasattr(stack, "encoding")):
        return None
    check_frame_count(stack, lights.n)
    from rtiacq.core.imageio import to_float

    W, H = (int(s) for s in stack.size_px)
    nrows = int(min(H, max(1, -(-n_samples // W))))
    rows = np.unique(np.round(np.linspace(0, H - 1, nrows)).astype(np.intp))
    X = np.stack([to_float(np.asarray(stack.native(i))[rows], stack.encoding, space=fit_space)
                  for i in range(lights.n)]).astype(np.float32, copy=False)
    if not np.all(np.isfinite(X)):
        raise FitError("sample values contain NaN or inf; check the input frames")
    return X


def _project_native(stack: Stack, E: np.ndarray, mu: np.ndarray, scale: float,
                    sink: CoeffSink, H: int, W: int, planes: int) -> tuple[np.ndarray, float]:
    """Pass 2 fast path (directional lights, native integers in the fit space): per band the
    samples are de-interleaved into float32 colour planes (3·N, P) during the one conversion,
    and ``q = E·b − E·μ`` is one GEMM ``(P, 3N) @ (3N, M)`` giving (P, M) in output order; the
    1/max scale is folded into E. Residual exactly on every 16th image row."""
    n = E.shape[1] // 3
    Ecat = (np.moveaxis(E.reshape(planes, n, 3), 2, 1).reshape(planes, 3 * n)
            * scale).astype(np.float32)                                   # (M, 3N), [c, i]
    off = (E @ mu).astype(np.float32)

    def work(vv: tuple[int, int]):
        v0, v1 = vv
        h = v1 - v0
        Xc = float_planes(stack.native_band(v0, v1)).reshape(3 * n, h * W)   # (3N, P)
        q = Xc.T @ Ecat.T                                                  # (P, M), new
        q -= off
        sub = np.nonzero((np.arange(v0, v1) % _RES_ROWS) == 0)[0]
        sq, cnt = 0.0, 0
        if sub.size:
            xs = Xc.reshape(3, n, h, W)[:, :, sub]                          # (3, N, s, W)
            vec = np.moveaxis(xs, (0, 1), (3, 2)).reshape(-1, 3 * n).astype(np.float64)
            vec *= scale
            qs = q.reshape(h, W, planes)[sub].reshape(-1, planes).astype(np.float64)
            r = vec - (mu + qs @ E)
            sq, cnt = float(np.sum(r * r)), r.size
        return v0, v1, q.reshape(h, W, planes, 1), sq, cnt

    sq, cnt = 0.0, 0
    rows = fast_rows(n, W, on_disk=bool(getattr(stack, "on_disk", False)))
    for v0, v1, band, s, c in ordered_map(work, row_bands(H, rows)):
        sink.write(v0, v1, band)
        sq += s
        cnt += c
    return sink.result(), float(np.sqrt(sq / max(cnt, 1)))


def fit_pca(stack: Stack, lights: FitLights, *, planes: int, fit_space: str,
            resample: np.ndarray | None = None, resample_fn=None, n_samples: int = 40_000,
            seed: int = 0, sink: CoeffSink | None = None, budget_mb: float = 256.0):
    """PCA fit. Returns ``(coeffs (H, W, M, 1), basis (M, D, 3), mean (D, 3), residual_rms,
    clip counter)``.

    ``resample`` (D, N): fixed linear map from the N samples to D basis samples (bilinear grid);
    ``resample_fn(directions (N, 3)) -> (D, N)`` gives it per light-field node for per-pixel
    lights. Without either, D = N (rbf).
    """
    W, H = (int(s) for s in stack.size_px)
    n = lights.n
    ops = None
    if resample_fn is not None and lights.per_pixel:
        ops = node_operators(lights, resample_fn)
    D = n if resample is None else resample.shape[0]
    if planes < 1 or planes > 3 * D:
        raise FitError(f"planes must be between 1 and {3 * D} for {D} basis samples, "
                       f"got {planes}")
    rows = band_rows(n, W, budget_mb=budget_mb)
    frac = min(1.0, n_samples / float(W * H))
    rng = np.random.default_rng(seed)
    s1 = np.zeros(3 * D)
    s2 = np.zeros((3 * D, 3 * D))
    shift = None          # provisional mean: products in float32 stay well conditioned
    count = 0
    counter = ClipCounter()
    fast = _sampled_rows(stack, lights, fit_space=fit_space, n_samples=n_samples)
    R32 = None if resample is None else resample.astype(np.float32)
    source = ([(0, fast.shape[1], fast)] if fast is not None else
              prepared_bands(stack, lights, fit_space=fit_space, rows=rows, counter=counter))
    for v0, v1, X in source:
        if fast is not None:
            sel = np.arange((v1 - v0) * W)
        else:
            sel = np.nonzero(rng.random((v1 - v0) * W) < frac)[0]
        if sel.size == 0:
            continue
        if ops is not None:
            vec = _transformed(X, None, ops, lights, v0)[sel]
        else:
            xs = np.ascontiguousarray(np.moveaxis(X.reshape(n, -1, 3)[:, sel], 1, 0))
            if resample is not None:
                xs = np.moveaxis((R32 @ np.moveaxis(xs, 0, 1)
                                  .reshape(n, -1)).reshape(D, len(sel), 3), 0, 1)
            vec = np.ascontiguousarray(xs).reshape(len(sel), -1)
        if shift is None:
            shift = vec.mean(axis=0).astype(np.float32)
        c = (vec - shift).astype(np.float32)
        s1 += c.sum(axis=0, dtype=np.float64)
        s2 += (c.T @ c).astype(np.float64)
        count += len(sel)
    if count < 2:
        raise FitError("too few pixels to fit a PCA basis")
    mc = s1 / count
    mu = shift.astype(np.float64) + mc
    cov = s2 / count - np.outer(mc, mc)
    evals, evecs = np.linalg.eigh(cov)
    order = np.argsort(evals)[::-1][:planes]
    E = evecs[:, order].T                                             # (M, 3D), unit rows
    # sign convention: largest-magnitude entry positive (deterministic output)
    E *= np.sign(E[np.arange(planes), np.argmax(np.abs(E), axis=1)])[:, None]
    sink = sink or ArraySink((H, W, planes, 1))
    basis = E.reshape(planes, D, 3).astype(np.float32)
    mean = mu.reshape(D, 3).astype(np.float32)
    scale = native_scale(stack, lights, fit_space) if ops is None and resample is None else None
    if scale is not None:
        coeffs, rms = _project_native(stack, E, mu, scale, sink, H, W, planes)
        return coeffs, basis, mean, rms, counter
    E32 = E.astype(np.float32)
    E2 = np.ascontiguousarray(np.moveaxis(E32.reshape(planes, D, 3), 2, 1)).reshape(3 * planes, D)
    off = (E @ mu).astype(np.float32)
    sq, cnt = 0.0, 0
    for v0, v1, X in prepared_bands(stack, lights, fit_space=fit_space, rows=rows):
        h = v1 - v0
        if ops is None and resample is None:
            # q = E·(b − μ) without transposing the band: (3M, N) @ (N, 3P), keep the
            # matching colour of each (m, c) row and 3p + c column
            Y = (E2 @ X.reshape(n, -1)).reshape(planes, 3, h * W, 3)
            q = Y[:, 0, :, 0] + Y[:, 1, :, 1] + Y[:, 2, :, 2] - off[:, None]  # (M, P)
            sub = np.moveaxis(X[:, ::_RES_ROWS].reshape(n, -1, 3), 1, 0)
            vec_sub = sub.reshape(-1, 3 * n)
        else:
            vec = _transformed(X, resample, ops, lights, v0)           # (P, 3D)
            q = (vec @ E32.T).T - off[:, None]
            vec_sub = vec.reshape(h, W, -1)[::_RES_ROWS].reshape(-1, vec.shape[1])
        sink.write(v0, v1, q.T.reshape(h, W, planes, 1))
        qs = q.reshape(planes, h, W)[:, ::_RES_ROWS].reshape(planes, -1)
        rec = mu + qs.T.astype(np.float64) @ E
        r = vec_sub.astype(np.float64) - rec
        sq += float(np.sum(r * r))
        cnt += r.size
    return sink.result(), basis, mean, float(np.sqrt(sq / max(cnt, 1))), counter
