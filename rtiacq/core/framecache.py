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
        self.array: np.ndarray | None = None
        self._buf: np.ndarray | None = None
        if not on_disk:
            self.array = np.empty(shape, self.dtype)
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

    def put(self, i: int, pixels: np.ndarray) -> None:
        if self.array is not None:
            self.array[i] = pixels
            return
        with open(self.path, "r+b") as fh:
            fh.seek(self.offset + i * self.frame_bytes)
            fh.write(np.ascontiguousarray(pixels, dtype=self.dtype).tobytes())

    def frame(self, i: int) -> np.ndarray:
        if self.array is not None:
            return self.array[i]
        out = np.empty(self.shape[1:], self.dtype)
        with open(self.path, "rb") as fh:
            fh.seek(self.offset + i * self.frame_bytes)
            fh.readinto(memoryview(out).cast("B"))
        return out

    def band(self, v0: int, v1: int) -> np.ndarray:
        """Rows v0…v1−1 of every frame, (N, v1 − v0, W, 3); on disk into a reused buffer."""
        if self.array is not None:
            return self.array[:, v0:v1]
        n, h, w, c = self.shape
        rows = v1 - v0
        if self._buf is None or self._buf.shape[1] < rows:
            self._buf = np.empty((n, rows, w, c), self.dtype)
        buf = self._buf[:, :rows]
        row_bytes = w * c * self.dtype.itemsize
        with open(self.path, "rb", buffering=0) as fh:
            for i in range(n):
                fh.seek(self.offset + i * self.frame_bytes + v0 * row_bytes)
                view = memoryview(self._buf[i]).cast("B")[: rows * row_bytes]
                got = fh.readinto(view)
                if got != rows * row_bytes:
                    raise InputError("frame cache is truncated; rerun", path=self.path)
        return buf

    def close(self) -> None:
        self._buf = None
        if self.path is not None:
            self._finalizer()


def _remove(path: Path) -> None:
    try:
        path.unlink()
    except OSError:
        pass

