"""Facts read from image headers: ICC profile (is it sRGB?), EXIF exposure time and lens."""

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


_INCH_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}  # EXIF FocalPlaneResolutionUnit → mm


def lens_mm(path: str | os.PathLike) -> tuple[float, float] | None:
    """(focal length, sensor width) in mm from EXIF, or None when either is missing.

    The sensor width is the image width (``ExifImageWidth``, else the pixel width) over
    ``FocalPlaneXResolution`` in its ``FocalPlaneResolutionUnit`` (inches by default): the
    resolution that cameras write refers to the image as saved. ``FocalLength`` is the
    lens's nominal focal length (close focus lengthens the effective one a little).
    """
    try:
        from PIL import Image

        with Image.open(path) as im:
            ifd = im.getexif().get_ifd(0x8769)
            width = ifd.get(40962) or im.size[0]
        focal = float(ifd.get(37386) or 0.0)
        res = float(ifd.get(41486) or 0.0)
        unit = _INCH_MM.get(int(ifd.get(41488) or 2))
    except Exception:
        return None
    if not (focal > 0 and res > 0 and unit and width):
        return None
    return focal, float(width) / res * unit


def lens_exif(focal_mm: float, sensor_width_mm: float, width_px: int) -> bytes:
    """An EXIF block (``Exif\\0\\0`` + TIFF structure) stating the lens as cameras do.

    ``FocalLength`` in mm and ``FocalPlaneXResolution`` in px per mm (unit 4), so that
    :func:`lens_mm` reads back ``(focal_mm, sensor_width_mm)`` for a ``width_px`` wide image.
    """
    from PIL import Image
    from PIL.TiffImagePlugin import IFDRational

    exif = Image.Exif()
    exif.get_ifd(0x8769).update({
        37386: IFDRational(round(focal_mm * 1000), 1000),
        41486: IFDRational(round(width_px / sensor_width_mm * 1e6), 1000000),
        41488: 4,
    })
    return exif.tobytes()
