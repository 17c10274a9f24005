"""Image writing: JPEG/PNG/TIFF at 8 and 16 bits through OpenCV, atomically, with EXIF.

Pixels arrive in **RGB** order, as :mod:`rtiacq.core.imageio` reads them.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rtiacq.core.atomic import write_bytes_atomic
from rtiacq.core.errors import InputError
from rtiacq.core.imageio import RASTER_EXTENSIONS


def embed_exif(encoded: bytes, ext: str, exif: bytes) -> bytes:
    """An encoded JPEG or PNG with an EXIF block (``Exif\\0\\0`` + TIFF data) put in.

    JPEG: an APP1 segment after SOI; PNG: an ``eXIf`` chunk after IHDR.
    """
    import struct
    import zlib

    if ext in (".jpg", ".jpeg"):
        if len(exif) + 2 > 0xFFFF:
            raise ValueError("EXIF block too large for one APP1 segment")
        return encoded[:2] + b"\xff\xe1" + struct.pack(">H", len(exif) + 2) + exif + encoded[2:]
    if ext == ".png":
        body = exif[6:] if exif.startswith(b"Exif\0\0") else exif
        chunk = (struct.pack(">I", len(body)) + b"eXIf" + body
                 + struct.pack(">I", zlib.crc32(b"eXIf" + body) & 0xFFFFFFFF))
        end_ihdr = 8 + 8 + 13 + 4  # signature, IHDR length/type, IHDR data, CRC
        return encoded[:end_ihdr] + chunk + encoded[end_ihdr:]
    raise ValueError(f"EXIF can be embedded in JPEG and PNG, not {ext}")


def write_image(path: str | os.PathLike, rgb: np.ndarray, *, bits: int = 8,
                quality: int = 95, exif: bytes | None = None) -> None:
    """Write an RGB image atomically (.jpg, .png, .tif).

    Parameters
    ----------
    path : path-like
        Output file; the extension picks the codec. JPEG is 8-bit only.
    rgb : ndarray
        (H, W, 3) or (H, W). Float input in [0, 1] is clipped and quantised to ``bits``
        (values written as given: encode first if the file should be sRGB); integer input
        (uint8/uint16) is written as is and sets the depth.
    bits : {8, 16}
        Depth for float input.
    quality : int
        JPEG quality 0–100.
    exif : bytes, optional
        An EXIF block to embed (JPEG and PNG; see :func:`embed_exif`).
    """
    import cv2

    p = Path(path)
    ext = p.suffix.lower()
    if ext not in RASTER_EXTENSIONS:
        raise InputError(f"cannot write images with extension {ext or 'none'}; use .jpg, "
                         f".png or .tif", path=p)
    a = np.asarray(rgb)
    if a.dtype.kind == "f":
        if bits not in (8, 16):
            raise ValueError("bits must be 8 or 16")
        top = 2 ** bits - 1
        a = np.rint(np.clip(a, 0.0, 1.0) * top).astype(np.uint8 if bits == 8 else np.uint16)
    elif a.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"integer images must be uint8 or uint16, not {a.dtype}")
    if ext in (".jpg", ".jpeg") and a.dtype != np.uint8:
        raise InputError("JPEG holds 8 bits only; write 16-bit data as .png or .tif", path=p)
    if a.ndim == 3 and a.shape[2] == 3:
        a = cv2.cvtColor(np.ascontiguousarray(a), cv2.COLOR_RGB2BGR)
    elif a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    elif a.ndim != 2:
        raise ValueError(f"expected (H, W, 3) or (H, W), got shape {a.shape}")
    params: list[int] = []
    if ext in (".jpg", ".jpeg"):
        params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
    ok, buf = cv2.imencode(ext, a, params)
    if not ok:
        raise InputError("OpenCV could not encode the image", path=p)
    data = buf.tobytes()
    write_bytes_atomic(p, data if exif is None else embed_exif(data, ext, exif))
