"""Camera RAW through rawpy: linear, 16-bit, no auto-brightness, one fixed white balance."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from rtiacq.core.errors import InputError


def _raw_module():
    try:
        import rawpy
    except ImportError:  # pragma: no cover - rawpy is a dependency
        raise InputError("camera RAW needs rawpy; pip install rawpy") from None
    return rawpy


def read_raw(path: str | os.PathLike, *,
             raw_wb: tuple[float, float, float, float] | None = None) -> np.ndarray:
    """Decode a camera RAW to linear 16-bit sRGB-primaries RGB, (H, W, 3) uint16.

    LibRaw ``postprocess`` with gamma (1, 1), no auto-brightness, 16 bits, no camera or auto
    white balance: ``raw_wb`` (R, G, B, G2) multipliers, by default the camera model's
    daylight ones, so every frame of a stack gets the same balance.
    """
    rawpy = _raw_module()
    with _open_raw(path) as raw:
        wb = list(raw_wb) if raw_wb is not None else _default_wb(raw)
        rgb = raw.postprocess(gamma=(1, 1), no_auto_bright=True, output_bps=16,
                              use_camera_wb=False, use_auto_wb=False, user_wb=wb,
                              output_color=rawpy.ColorSpace.sRGB)
    return np.ascontiguousarray(rgb, dtype=np.uint16)


@contextmanager
def _open_raw(path: str | os.PathLike) -> Iterator[Any]:
    """``rawpy.imread`` with every LibRaw failure turned into one ``InputError``."""
    p = Path(path)
    rawpy = _raw_module()
    if not p.exists():
        raise InputError("image file not found", path=p)
    try:
        with rawpy.imread(str(p)) as raw:
            yield raw
    except (rawpy.LibRawError, OSError, ValueError) as exc:
        name = type(exc).__name__
        raise InputError(f"unknown or unreadable camera RAW ({name}); convert it to 16-bit "
                         f"TIFF or DNG", path=p) from None


def _default_wb(raw) -> list[float]:
    wb = [float(x) for x in raw.daylight_whitebalance]
    if len(wb) != 4 or wb[1] <= 0 or min(wb[:3]) <= 0:
        return [1.0, 1.0, 1.0, 1.0]
    if wb[3] <= 0:
        wb[3] = wb[1]
    g = wb[1]
    return [w / g for w in wb]


def raw_size(path: str | os.PathLike) -> tuple[int, int]:
    """(W, H) of a RAW as :func:`read_raw` decodes it (flip applied)."""
    with _open_raw(path) as raw:
        s = raw.sizes
        w, h = int(s.width), int(s.height)
    return (h, w) if s.flip in (5, 6) else (w, h)
