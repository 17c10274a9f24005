"""A minimal in-memory stack for the fitter tests (float samples already in a given space)."""

from __future__ import annotations

import numpy as np

from rtiacq.core.colour import linear_to_srgb, srgb_to_linear


class ArrayStack:
    """(N, H, W, 3) float samples with their encoding; ``bands`` converts per the asked space."""

    def __init__(self, pixels: np.ndarray, encoding: str = "srgb") -> None:
        self.pixels = np.asarray(pixels, dtype=np.float32)
        self.encoding = encoding
        n, h, w, _ = self.pixels.shape
        self.size_px = (w, h)
        self.n_frames = n

    def bands(self, rows: int = 64, *, space: str = "linear"):
        h = self.size_px[1]
        for v0 in range(0, h, rows):
            v1 = min(h, v0 + rows)
            x = self.pixels[:, v0:v1]
            if space != self.encoding:
                x = srgb_to_linear(x) if space == "linear" else linear_to_srgb(x)
            yield v0, v1, np.asarray(x, dtype=np.float32)
