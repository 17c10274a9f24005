"""Plane images: 8-bit RGB JPEG (with or without the YCbCr transform, 4:4:4) or PNG.

Relight stores ``rgb`` planes as ordinary YCbCr JPEG and every other colour space as RGB JPEG
without the colour transform, chroma subsampling off (FORMATS.md §4.8). OpenCV cannot write
RGB JPEG; Pillow's ``keep_rgb`` does.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from PIL import Image

from rtiacq.core.atomic import write_bytes_atomic
from rtiacq.core.errors import FormatError

PLANE_FORMATS = ("jpg", "png")


def encode_plane(rgb: np.ndarray, fmt: str, *, quality: int = 95, ycbcr: bool = True) -> bytes:
    """Encode an (H, W, 3) uint8 plane image (or (H, W) grey) as ``jpg`` or ``png`` bytes.

    ``ycbcr=False`` writes an RGB JPEG (Adobe marker, no colour transform); subsampling is
    always 4:4:4.
    """
    img = Image.fromarray(np.ascontiguousarray(rgb))
    buf = io.BytesIO()
    if fmt == "jpg":
        opts = {"quality": int(quality), "subsampling": 0}
        if img.mode == "RGB" and not ycbcr:
            opts["keep_rgb"] = True
        img.save(buf, "JPEG", **opts)
    elif fmt == "png":
        img.save(buf, "PNG", compress_level=6)
    else:
        raise ValueError(f"unknown plane format {fmt!r}")
    return buf.getvalue()


def write_plane(path: Path, rgb: np.ndarray, fmt: str, *, quality: int = 95,
                ycbcr: bool = True) -> None:
    """Write one plane image atomically (see :func:`encode_plane`)."""
    write_bytes_atomic(path, encode_plane(rgb, fmt, quality=quality, ycbcr=ycbcr))


def decode_plane(data: bytes, *, source: Path | str, grey: bool = False) -> np.ndarray:
    """Decode plane bytes to (H, W, 3) uint8 RGB (or (H, W) when ``grey``).

    Raises :class:`FormatError` naming ``source`` when the bytes are not a readable image.
    """
    try:
        with Image.open(io.BytesIO(data)) as img:
            img.load()
            if grey:
                out = np.asarray(img.convert("L"))
            else:
                out = np.asarray(img.convert("RGB"))
    except Exception as exc:  # Pillow raises many kinds
        raise FormatError(f"cannot decode image data ({exc}); the file is damaged or truncated",
                          path=source) from None
    return out


def read_plane(path: Path) -> np.ndarray:
    """Read one plane image file; (H, W, 3) uint8. Missing or bad file → :class:`FormatError`."""
    p = Path(path)
    if not p.is_file():
        raise FormatError("plane image is missing; the folder is incomplete", path=p)
    return decode_plane(p.read_bytes(), source=p)
