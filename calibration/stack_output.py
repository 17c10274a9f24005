"""The corrected stack of ``rtiacq calibrate --write-stack`` (INTERFACES.md §3 ``OUT/frames/``).

Each frame is decoded again, taken to linear light and corrected in the order a reader of an
uncorrected calibrated folder would apply (dark frame, registration onto frame 1, division by
the interpolated ``intensity``), then written as a 16-bit linear PNG with the frame's stem.
``calibration.json`` ``stack`` then lists those corrections, so that no later stage applies
them twice. Values the division pushes above 1 are clipped and counted.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from rtiacq.core.imagewrite import write_image
from rtiacq.core.lightfield import LightField
from rtiacq.core.stack_corrections import FrameCorrections


def write_corrected_stack(folder: Path, names: list[str], read_linear: Callable[[int], np.ndarray],
                          corrections: FrameCorrections, lightfield: LightField, *,
                          progress: Callable[[int, int, str], None] | None = None) -> dict:
    """Write every frame corrected into ``folder`` (created); returns the ``stack`` document.

    Parameters
    ----------
    names : frame names in calibration order (the light field's order).
    read_linear : ``i -> (H, W, 3) float32`` frame i in linear light, uncorrected.
    corrections : the dark frame and the warps onto frame 1.
    lightfield : its ``intensity`` (N, G, G) divides each frame (interpolated per pixel).
    """
    folder.mkdir(parents=True, exist_ok=True)
    clipped = total = 0
    for i, name in enumerate(names):
        x = corrections.apply(read_linear(i), name)
        h, w = x.shape[:2]
        k = lightfield.intensity_rows(i, 0, h, w)
        x = x / np.maximum(k, np.float32(1e-6))[..., None]
        clipped += int(np.count_nonzero(x > 1.0))
        total += x.size
        write_image(folder / (Path(name).stem + ".png"), np.clip(x, 0.0, 1.0), bits=16)
        if progress is not None:
            progress(i + 1, len(names), "writing")
    return {"written": True, "folder": folder.name, "space": "linear",
            "corrections": corrections.listed + ["intensity"],
            "clipped_fraction": round(clipped / max(total, 1), 6)}


def stack_writer(source, res, *, progress=None) -> Callable[[Path], dict]:
    """``folder -> stack document`` for a calibration result: its frames decoded again from
    ``source`` = ``(names, paths, reader, encoding)`` (the entry point's frame source, the
    dark frame still in it) and corrected."""
    from rtiacq.core.imageio import to_float

    names, _paths, reader, encoding = source
    index = {nm: k for k, nm in enumerate(names)}
    corr = FrameCorrections.build(res.frames, res.alignment.get("warps"), res.dark_linear,
                                  res.intensity.get("dark_frame"))

    def read_linear(i: int) -> np.ndarray:
        return to_float(reader(index[res.frames[i]]), encoding, space="linear")

    return lambda folder: write_corrected_stack(folder, res.frames, read_linear, corr,
                                                res.lightfield, progress=progress)
