"""Where a fitter puts coefficient row bands: an in-memory array or a streamed ``.npy`` file.

Fitters produce ``(h, W, K, C)`` float32 bands top-down; a sink assembles them. Streaming the
bands straight into the model folder's ``coeffs.npy`` keeps peak memory at one band.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.lib import format as npy_format


class CoeffSink(Protocol):
    def write(self, v0: int, v1: int, band: np.ndarray) -> None: ...

    def result(self) -> np.ndarray: ...


class ArraySink:
    """Collect bands into one float32 array of ``shape`` (H, W, K, C)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.array = np.zeros(shape, dtype=np.float32)

    def write(self, v0: int, v1: int, band: np.ndarray) -> None:
        self.array[v0:v1] = band

    def result(self) -> np.ndarray:
        return self.array


class NpyBandWriter:
    """Write a float32 ``.npy`` of ``shape`` band by band (rows must arrive in order).

    ``result()`` closes the file and returns it memory-mapped read-only.
    """

    def __init__(self, path: str | os.PathLike, shape: tuple[int, ...]) -> None:
        self.path = Path(path)
        self.shape = tuple(int(s) for s in shape)
        self._row = 0
        self._fh = open(self.path, "wb")  # noqa: SIM115 - closed in result()
        npy_format.write_array_header_1_0(
            self._fh, {"descr": "<f4", "fortran_order": False, "shape": self.shape})

    def write(self, v0: int, v1: int, band: np.ndarray) -> None:
        if v0 != self._row:
            raise ValueError(f"bands must be written in order: expected row {self._row}, got {v0}")
        b = np.ascontiguousarray(band, dtype="<f4")
        if b.shape != (v1 - v0,) + self.shape[1:]:
            raise ValueError(f"band shape {b.shape} does not fit {self.shape}")
        self._fh.write(memoryview(b).cast("B"))
        self._row = v1

    def result(self) -> np.ndarray:
        if not self._fh.closed:
            self._fh.close()
        if self._row != self.shape[0]:
            raise ValueError(f"only {self._row} of {self.shape[0]} rows were written")
        return np.load(self.path, mmap_mode="r")

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()
