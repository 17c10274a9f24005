"""The fast path of the linear fitters: native-depth row bands straight into BLAS.

When every pixel shares one light set, no intensity factors apply, and the stack's native
integer values are already in the fitting space (8/16-bit sRGB for the sRGB fit space, linear
16-bit for the linear one), a fitted coefficient is a fixed linear map of the integer samples:
the ``1/max`` scale is folded into the operator, the integer → float32 conversion is done once
per band into a small cache-friendly buffer, and the bands are processed by a few threads
(NumPy's copies, OpenCV and BLAS release the GIL). Results are handed back in band order.
"""

from __future__ import annotations

import os
import threading
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

#: Target size (bytes) of one float32 band: small enough to stay in the CPU's caches.
BAND_BYTES = 4 * 2**20


def native_scale(stack: Any, lights: Any, fit_space: str) -> float | None:
    """``1 / max`` of the native integer type when the fast path applies, else None.

    The fast path needs: a stack with ``native_band`` (an MLIC), unsigned-integer native
    samples encoded in ``fit_space``, directional lights without intensity factors.
    """
    if lights.per_pixel or lights.has_intensity or not hasattr(stack, "native_band"):
        return None
    dt = np.dtype(getattr(stack, "dtype", np.float32))
    if dt.kind != "u" or getattr(stack, "encoding", None) != fit_space:
        return None
    return 1.0 / float(np.iinfo(dt).max)


#: Rows per band at least, for a stack in the on-disk cache (fewer, longer file reads).
ON_DISK_ROWS = 32


def fast_rows(n: int, width: int, *, channels: int = 3, on_disk: bool = False) -> int:
    """Rows per band so that a float32 (N, rows, W, channels) band is about BAND_BYTES
    (at least ON_DISK_ROWS when the samples are read from the on-disk cache)."""
    rows = int(max(1, BAND_BYTES // max(1, n * width * channels * 4)))
    return max(rows, ON_DISK_ROWS) if on_disk else rows


def row_bands(height: int, rows: int) -> list[tuple[int, int]]:
    """``[(v0, v1), ...]`` covering 0 … height − 1 in steps of ``rows``."""
    return [(v0, min(height, v0 + rows)) for v0 in range(0, height, rows)]


_SCRATCH = threading.local()


def scratch(name: str, shape: tuple[int, ...], dtype: Any = np.float32) -> np.ndarray:
    """A work array of ``shape`` and ``dtype`` (float32 by default) reused by the calling
    thread (no page faults of a fresh allocation per band). Its contents are overwritten by
    the next call with ``name`` on this thread: never hand it out of the band worker."""
    bufs = getattr(_SCRATCH, "bufs", None)
    if bufs is None:
        bufs = _SCRATCH.bufs = {}
    dt = np.dtype(dtype)
    size = int(np.prod(shape))
    buf = bufs.get(name)
    if buf is None or buf.size < size or buf.dtype != dt:
        buf = bufs[name] = np.empty(size, dt)
    return buf[:size].reshape(shape)


def float_band(frames: list[np.ndarray]) -> np.ndarray:
    """Stack N native (h, W, 3) arrays into one float32 (N, h, W, 3) band (values unscaled),
    in this thread's scratch buffer ``"band"``."""
    out = scratch("band", (len(frames),) + frames[0].shape)
    for i, f in enumerate(frames):
        np.copyto(out[i], f, casting="unsafe")
    return out


def float_planes(frames: list[np.ndarray]) -> np.ndarray:
    """De-interleave N native (h, W, 3) arrays into float32 (3, N, h·W) colour planes, in this
    thread's scratch buffer ``"planes"`` (OpenCV's split at native depth, then one contiguous
    conversion: about twice as fast as a strided converting copy)."""
    import cv2

    n = len(frames)
    h, w, _ = frames[0].shape
    nat = scratch("planes-native", (3, n, h, w), frames[0].dtype)
    for i, f in enumerate(frames):
        for c, plane in enumerate(cv2.split(np.ascontiguousarray(f))):
            nat[c, i] = plane
    out = scratch("planes", (3, n, h, w))
    np.copyto(out, nat, casting="unsafe")
    return out.reshape(3, n, h * w)


def _blas_local_threads() -> Callable[[int], Any] | None:
    """OpenBLAS's per-thread ``openblas_set_num_threads_local`` of NumPy's bundled BLAS, or
    None when this NumPy has no such library."""
    import ctypes
    from pathlib import Path

    libs = Path(np.__file__).resolve().parent.parent / "numpy.libs"
    for lib in sorted(libs.glob("libscipy_openblas*.so*")) + sorted(libs.glob("libopenblas*.so*")):
        try:
            fn = ctypes.CDLL(str(lib)).openblas_set_num_threads_local
        except (OSError, AttributeError):
            continue
        fn.argtypes = [ctypes.c_int]
        fn.restype = ctypes.c_int
        return fn
    return None


_LOCAL = _blas_local_threads()


def _one_blas_thread() -> None:
    """Worker initialiser: BLAS calls of this thread run single-threaded (the band threads
    already use the cores; nested BLAS threads would spin against each other)."""
    if _LOCAL is not None:
        _LOCAL(1)


def workers() -> int:
    """Band worker threads: ``$RTIACQ_FIT_THREADS``, else one per core (at most 4)."""
    env = os.environ.get("RTIACQ_FIT_THREADS", "").strip()
    if env.isdigit() and int(env) > 0:
        return int(env)
    return max(1, min(4, os.cpu_count() or 1))


def ordered_map(fn: Callable[[Any], Any], items: Iterable[Any], *, threads: int | None = None,
                ahead: int | None = None) -> Iterator[Any]:
    """``fn(item)`` for each item, computed by ``threads`` threads, yielded in item order.

    At most ``ahead`` results are pending at any time (bounded memory); errors re-raise.
    """
    nt = threads or workers()
    if nt <= 1:
        for it in items:
            yield fn(it)
        return
    limit = ahead or 2 * nt
    with ThreadPoolExecutor(max_workers=nt, initializer=_one_blas_thread) as ex:
        pending: deque = deque()
        todo = iter(items)
        try:
            for it in todo:
                pending.append(ex.submit(fn, it))
                if len(pending) >= limit:
                    break
            while pending:
                res = pending.popleft().result()
                nxt = next(todo, None)
                if nxt is not None:
                    pending.append(ex.submit(fn, nxt))
                yield res
        finally:
            for f in pending:
                f.cancel()


def interleave_terms(cf: np.ndarray, h: int, w: int, c: int) -> np.ndarray:
    """(K, h·W·C) GEMM output → (h, W, K, C) contiguous float32 (one pass; OpenCV's merge when
    it can)."""
    k = cf.shape[0]
    planes = cf.reshape(k, h, w, c)
    if c == 3 and k * c <= 512:
        import cv2

        out = cv2.merge(list(planes))
        return np.asarray(out).reshape(h, w, k, c)
    return np.ascontiguousarray(np.moveaxis(planes, 0, 2))
