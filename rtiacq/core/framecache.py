"""The on-disk frame cache of a big stack: one ``.npy`` at native depth, read in row bands.

ARCHITECTURE.md "Big stacks". The cache folder is ``cache_dir``, else ``$RTIACQ_CACHE_DIR``,
else the system temporary folder.
"""

from __future__ import annotations

import os
import tempfile
import weakref
from pathlib import Path

import numpy as np

from rtiacq.core.errors import InputError


class FrameStore:
    """Native-depth pixels (N, H, W, 3): in memory, or in one on-disk ``.npy``.

    On disk, frames are written and band rows read with plain file I/O (no lasting memory
    map), bands into one reused buffer, so resident memory stays at about one band. The file
    is removed by :meth:`close` or when the store is garbage-collected.
    """

    def __init__(self, shape: tuple[int, int, int, int], dtype: np.dtype, *,
                 on_disk: bool, cache_dir: str | os.PathLike | None) -> None:
        self.shape, self.dtype = shape, np.dtype(dtype)
        self.path: Path | None = None
        self._frames: list[np.ndarray | None] | None = None
        self._buf: np.ndarray | None = None
        if not on_disk:
            self._frames = [None] * int(shape[0])
            return
        folder = Path(cache_dir) if cache_dir else Path(os.environ.get(
            "RTIACQ_CACHE_DIR", tempfile.gettempdir()))
        folder.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix="rtiacq-stack-", suffix=".npy", dir=folder)
        os.close(fd)
        self.path = Path(name)
        mm = np.lib.format.open_memmap(self.path, mode="w+", dtype=self.dtype, shape=shape)
        self.offset = int(mm.offset)
        del mm  # header written, file sized; frames go in with plain writes
        self._finalizer = weakref.finalize(self, _remove, self.path)

    @property
    def frame_bytes(self) -> int:
        return int(np.prod(self.shape[1:])) * self.dtype.itemsize

    @property
    def in_memory(self) -> bool:
        return self._frames is not None

    def put(self, i: int, pixels: np.ndarray, *, adopt: bool = False) -> None:
        """Store frame i (H, W, 3). With ``adopt`` an in-memory store keeps ``pixels`` itself
        (no copy) when it is C-contiguous of the store's type; the caller must not change it."""
        if self._frames is not None:
            px = np.asarray(pixels)
            if px.shape != tuple(self.shape[1:]):
                raise ValueError(f"frame shape {px.shape} does not fit {self.shape[1:]}")
            if not (adopt and px.dtype == self.dtype and px.flags.c_contiguous):
                px = np.array(px, dtype=self.dtype, order="C")
            self._frames[i] = px
            return
        with open(self.path, "r+b") as fh:
            fh.seek(self.offset + i * self.frame_bytes)
            fh.write(np.ascontiguousarray(pixels, dtype=self.dtype).tobytes())

    def frame(self, i: int) -> np.ndarray:
        if self._frames is not None:
            return self._frames[i]
        out = np.empty(self.shape[1:], self.dtype)
        with open(self.path, "rb") as fh:
            fh.seek(self.offset + i * self.frame_bytes)
            fh.readinto(memoryview(out).cast("B"))
        return out

    def band(self, v0: int, v1: int) -> np.ndarray:
        """Rows v0…v1−1 of every frame, (N, v1 − v0, W, 3); on disk into a reused buffer."""
        if self._frames is not None:
            return np.stack([f[v0:v1] for f in self._frames])
        n, h, w, c = self.shape
        rows = v1 - v0
        if self._buf is None or self._buf.shape[1] < rows:
            self._buf = np.empty((n, rows, w, c), self.dtype)
        return self._read_rows(v0, self._buf[:, :rows])

    def band_frames(self, v0: int, v1: int) -> list[np.ndarray]:
        """Rows v0…v1−1 of each frame as a list of N (v1 − v0, W, 3) native arrays: views of
        the in-memory frames, or a fresh array read from the cache (safe to call from several
        threads)."""
        if self._frames is not None:
            return [f[v0:v1] for f in self._frames]
        n, h, w, c = self.shape
        return list(self._read_rows(v0, np.empty((n, v1 - v0, w, c), self.dtype)))

    def _read_rows(self, v0: int, out: np.ndarray) -> np.ndarray:
        """Fill ``out`` (N, rows, W, 3), each ``out[i]`` C-contiguous, with rows v0… of every
        frame from the cache file; returns ``out``."""
        n, rows = out.shape[:2]
        row_bytes = int(np.prod(out.shape[2:])) * self.dtype.itemsize
        with open(self.path, "rb", buffering=0) as fh:
            for i in range(n):
                fh.seek(self.offset + i * self.frame_bytes + v0 * row_bytes)
                if fh.readinto(memoryview(out[i]).cast("B")) != rows * row_bytes:
                    raise InputError("frame cache is truncated; rerun", path=self.path)
        return out

    def close(self) -> None:
        self._buf = None
        if self.path is not None:
            self._finalizer()


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass

