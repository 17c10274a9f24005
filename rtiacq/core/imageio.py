"""Image reading: JPEG/PNG/TIFF at 8 and 16 bits through OpenCV, camera RAW through rawpy
(writing is :mod:`rtiacq.core.imagewrite`).

Pixels travel in **RGB** order (OpenCV's BGR is converted here and nowhere else), at their
native depth (uint8 or uint16), tagged with their encoding: 8-bit files are sRGB-encoded;
16-bit PNG/TIFF are linear unless they carry an sRGB ICC profile (or an sRGB chunk), or the
caller says ``space="srgb"``; RAW is linear (INTERFACES.md §1).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from rtiacq.core.colour import linear_to_srgb, srgb_to_linear
from rtiacq.core.errors import InputError
from rtiacq.core.imagefacts import has_srgb_profile

#: Extensions read through OpenCV.
RASTER_EXTENSIONS = frozenset({".jpg", ".jpeg", ".png", ".tif", ".tiff"})
#: Extensions read through rawpy (anything LibRaw opens; this list decides what a folder holds).
RAW_EXTENSIONS = frozenset({
    ".dng", ".nef", ".nrw", ".cr2", ".cr3", ".crw", ".arw", ".srf", ".sr2", ".orf", ".rw2",
    ".raf", ".kdc", ".dcr", ".dcs", ".k25", ".mrw", ".pef", ".srw", ".x3f", ".3fr", ".erf",
    ".mef", ".mos", ".iiq", ".rwl", ".raw", ".rwz", ".gpr",
})
IMAGE_EXTENSIONS = RASTER_EXTENSIONS | RAW_EXTENSIONS

_JPEG_EOI = b"\xff\xd9"
_PNG_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"


@dataclass(frozen=True, eq=False)
class Decoded:
    """One decoded image.

    Attributes
    ----------
    pixels : ndarray
        (H, W, 3) uint8 or uint16, RGB, native depth.
    encoding : str
        ``"srgb"`` or ``"linear"``.
    path : str
        The file it came from.
    """

    pixels: np.ndarray
    encoding: str
    path: str


def is_raw(path: str | os.PathLike) -> bool:
    """True when the extension is a camera RAW one (see :data:`RAW_EXTENSIONS`)."""
    return Path(path).suffix.lower() in RAW_EXTENSIONS


def is_image(path: str | os.PathLike) -> bool:
    """True for the extensions :func:`read_image` reads."""
    return Path(path).suffix.lower() in IMAGE_EXTENSIONS


# ---------------------------------------------------------------- reading

def read_image(path: str | os.PathLike, *, space: str = "auto",
               raw_wb: tuple[float, float, float, float] | None = None) -> Decoded:
    """Decode an image file once, at its native depth.

    Parameters
    ----------
    path : path-like
        JPEG, PNG, TIFF (8 or 16 bit) or camera RAW.
    space : {"auto", "srgb", "linear"}
        Encoding of the pixel values; ``"auto"`` follows INTERFACES.md §1. 8-bit files are
        always sRGB and RAW always linear, whatever is asked.
    raw_wb : 4 floats, optional
        RAW only: the white-balance multipliers (R, G, B, G2) applied to every frame of a stack.
        Default: the camera model's daylight multipliers (fixed per camera, so one balance for
        the whole stack), or all ones when LibRaw has none.

    Returns
    -------
    Decoded
        ``pixels`` (H, W, 3) uint8/uint16 RGB, ``encoding``, ``path``.

    Raises
    ------
    InputError
        Missing, unreadable, truncated or unsupported file (one line naming it).
    """
    if space not in ("auto", "srgb", "linear"):
        raise ValueError(f"space must be auto, srgb or linear, not {space!r}")
    p = Path(path)
    if is_raw(p):
        from rtiacq.core.rawio import read_raw

        return Decoded(read_raw(p, raw_wb=raw_wb), "linear", str(p))
    if p.suffix.lower() not in RASTER_EXTENSIONS:
        raise InputError(f"not an image rtiacq reads (extension {p.suffix or 'none'}); use "
                         f"JPEG, PNG, TIFF or camera RAW", path=p)
    pixels = _decode_raster(p, _read_checked(p))
    if pixels.dtype == np.uint8:
        encoding = "srgb"
    elif space != "auto":
        encoding = space
    else:
        encoding = "srgb" if has_srgb_profile(p) else "linear"
    return Decoded(pixels, encoding, str(p))


def _read_checked(p: Path) -> bytes:
    """The file's bytes, or one InputError naming it: missing, unreadable, empty, or a
    JPEG / PNG cut short."""
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise InputError("image file not found", path=p) from None
    except OSError as exc:
        raise InputError(f"cannot read image: {exc.strerror or exc}", path=p) from None
    if not data:
        raise InputError("image file is empty", path=p)
    ext = p.suffix.lower()
    if ext in (".jpg", ".jpeg"):
        _check_jpeg_complete(p, data)
    elif ext == ".png":
        _check_png_complete(p, data)
    return data


def _decode_raster(p: Path, data: bytes) -> np.ndarray:
    import cv2

    img = _imdecode(p, data, cv2.IMREAD_UNCHANGED)
    if img.dtype not in (np.uint8, np.uint16):
        raise InputError(f"unsupported sample type {img.dtype}; use 8- or 16-bit integers",
                         path=p)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    elif img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    elif img.shape[2] == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    else:
        raise InputError(f"unsupported channel count {img.shape[2]}", path=p)
    return np.ascontiguousarray(img)


def _imdecode(p: Path, data: bytes, flags: int) -> np.ndarray:
    """``cv2.imdecode`` with OpenCV's own messages silenced: a file it cannot decode raises
    one InputError naming it."""
    import cv2

    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)  # we raise instead
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), flags)
    finally:
        cv2.utils.logging.setLogLevel(level)
    if img is None:
        raise InputError("cannot decode image (corrupt, truncated or unsupported)", path=p)
    return img


def read_gray(path: str | os.PathLike) -> np.ndarray:
    """An image's Rec. 601 luma at native depth, (H, W) uint8 or uint16.

    For a JPEG this is the decoder's own Y channel (JFIF's Y is Rec. 601 luma of the encoded
    RGB), decoded without upsampling the chroma or converting colour: about 2.3× faster than
    :func:`read_image` on 12 MP frames, and within one code value of the gray of its RGB
    except where the RGB clips (highlights: up to 6). Other files: the gray of
    :func:`read_image`'s RGB. The same checks and errors as :func:`read_image`; EXIF
    orientation is ignored, as there."""
    import cv2

    p = Path(path)
    if p.suffix.lower() not in (".jpg", ".jpeg"):
        return cv2.cvtColor(read_image(p).pixels, cv2.COLOR_RGB2GRAY)
    return _imdecode(p, _read_checked(p), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)


def _check_jpeg_complete(p: Path, data: bytes) -> None:
    if data[:2] != b"\xff\xd8":
        raise InputError("not a JPEG file (no SOI marker)", path=p)
    tail = data.rstrip(b"\x00\r\n \t")
    if tail.endswith(_JPEG_EOI):
        return
    # some cameras append data after EOI: decide by a strict full decode with Pillow
    import io

    from PIL import Image, ImageFile

    ImageFile.LOAD_TRUNCATED_IMAGES = False
    try:
        with Image.open(io.BytesIO(data)) as im:
            im.load()
    except Exception:
        raise InputError("truncated JPEG (no end-of-image marker); re-copy the file",
                         path=p) from None


def _check_png_complete(p: Path, data: bytes) -> None:
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise InputError("not a PNG file (bad signature)", path=p)
    if not (data.endswith(_PNG_IEND) or _PNG_IEND in data[-65536:] or _PNG_IEND in data):
        raise InputError("truncated PNG (no IEND chunk); re-copy the file", path=p)


def encoding_of(path: str | os.PathLike, *, space: str = "auto") -> str:
    """The encoding :func:`read_image` gives a file, from its header (no full decode)."""
    p = Path(path)
    ext = p.suffix.lower()
    if is_raw(p):
        return "linear"
    if ext in (".jpg", ".jpeg"):
        return "srgb"
    bits = 0
    try:
        if ext == ".png":
            with open(p, "rb") as fh:
                head = fh.read(26)
            bits = head[24] if len(head) >= 25 and head[12:16] == b"IHDR" else 0
        else:
            import tifffile

            with tifffile.TiffFile(p) as tf:
                bits = int(tf.pages[0].bitspersample)
    except Exception:
        bits = 0
    if not bits:
        return read_image(p, space=space).encoding
    if bits <= 8:
        return "srgb"
    if space != "auto":
        return space
    return "srgb" if has_srgb_profile(p) else "linear"


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """(W, H) of an image in pixels, from the header where possible (RAW: as decoded).

    Raises :class:`InputError` when the file cannot be opened as an image.
    """
    p = Path(path)
    if is_raw(p):
        from rtiacq.core.rawio import raw_size

        return raw_size(p)
    from PIL import Image

    try:
        with Image.open(p) as im:
            return int(im.size[0]), int(im.size[1])
    except FileNotFoundError:
        raise InputError("image file not found", path=p) from None
    except Exception:
        pass
    px = read_image(p).pixels  # Pillow cannot parse some 16-bit TIFFs: decode fully
    return int(px.shape[1]), int(px.shape[0])


# ---------------------------------------------------------------- conversion

@lru_cache(maxsize=8)
def _lut(bits: int, conversion: str) -> np.ndarray:
    levels = np.arange(2 ** bits, dtype=np.float64) / (2 ** bits - 1)
    if conversion == "decode":
        levels = srgb_to_linear(levels)
    elif conversion == "encode":
        levels = linear_to_srgb(levels)
    out = levels.astype(np.float32)
    out.setflags(write=False)
    return out


def _lut8(pixels: np.ndarray, lut: np.ndarray) -> np.ndarray:
    """``lut[pixels]`` for uint8 through cv2.LUT (about 10x faster than numpy indexing)."""
    import cv2

    src = np.ascontiguousarray(pixels)
    if src.size == 0:
        return np.zeros(src.shape, np.float32)
    k = src.shape[-1] * (src.shape[-2] if src.ndim >= 2 else 1)
    res = cv2.LUT(src.reshape(-1, k), lut.reshape(1, 256))
    return res.reshape(src.shape)


def to_float(pixels: np.ndarray, encoding: str, *, space: str = "linear",
             out: np.ndarray | None = None) -> np.ndarray:
    """Native-depth pixels → float32 in [0, 1] in the asked space.

    Parameters
    ----------
    pixels : ndarray
        uint8 or uint16 (any shape, usually (H, W, 3) or (N, h, W, 3)); float input is taken
        as already scaled to [0, 1].
    encoding : {"srgb", "linear"}
        How ``pixels`` are encoded.
    space : {"linear", "srgb"}
        The space wanted.
    out : ndarray, optional
        float32 array of the same shape to write into (reused buffer).

    Returns
    -------
    ndarray
        float32, same shape, values in [0, 1] (float input: not clipped).
    """
    if encoding not in ("srgb", "linear") or space not in ("srgb", "linear"):
        raise ValueError("encoding and space must be 'srgb' or 'linear'")
    conversion = "none" if encoding == space else ("decode" if encoding == "srgb" else "encode")
    if pixels.dtype == np.uint16:
        if conversion == "none":  # exact, and faster than the 65536-entry table
            return np.divide(pixels, np.float32(65535), dtype=np.float32, out=out)
        return np.take(_lut(16, conversion), pixels, out=out)
    if pixels.dtype == np.uint8:
        f = _lut8(pixels, _lut(8, conversion))
    else:
        f = np.asarray(pixels, dtype=np.float32)
        if conversion == "decode":
            f = srgb_to_linear(f)
        elif conversion == "encode":
            f = linear_to_srgb(np.clip(f, 0, None))
    if out is not None:
        out[...] = f
        return out
    return f


def read_float(path: str | os.PathLike, *, space: str = "linear",
               input_space: str = "auto") -> np.ndarray:
    """Read an image as float32 (H, W, 3) in [0, 1], in ``space`` ("linear" or "srgb")."""
    d = read_image(path, space=input_space)
    return to_float(d.pixels, d.encoding, space=space)
