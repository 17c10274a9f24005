"""Facts read from image headers: ICC profile (is it sRGB?) and EXIF exposure time."""

from __future__ import annotations

import os
from pathlib import Path


def has_srgb_profile(path: str | os.PathLike) -> bool:
    """True when a PNG/TIFF carries an sRGB ICC profile (or a PNG sRGB chunk)."""
    p = Path(path)
    icc = None
    ext = p.suffix.lower()
    if ext in (".tif", ".tiff"):
        import tifffile

        try:
            with tifffile.TiffFile(p) as tf:
                tag = tf.pages[0].tags.get("InterColorProfile")
                icc = None if tag is None else bytes(tag.value)
        except Exception:
            icc = None
    else:
        from PIL import Image

        try:
            with Image.open(p) as im:
                if "srgb" in im.info:
                    return True
                icc = im.info.get("icc_profile")
        except Exception:
            icc = None
    return bool(icc) and icc_is_srgb(icc)


def icc_is_srgb(icc: bytes) -> bool:
    """True when an ICC profile's description names sRGB."""
    # the description ('desc' ASCII or 'mluc' UTF-16BE) names sRGB in every common sRGB profile
    return b"sRGB" in icc or "sRGB".encode("utf-16-be") in icc


def exposure_s(path: str | os.PathLike) -> float | None:
    """EXIF ExposureTime in seconds, or None when the file has none."""
    try:
        from PIL import Image

        with Image.open(path) as im:
            exif = im.getexif()
            v = exif.get_ifd(0x8769).get(33434) or exif.get(33434)
        return float(v) if v else None
    except Exception:
        return None
