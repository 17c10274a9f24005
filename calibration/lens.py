"""Which camera the reflections assume: pinhole when a focal length is known, else
orthographic (CALIBRATION.md §1c–1d)."""

from __future__ import annotations

from pathlib import Path

from calibration.reflection import focal_px_from_mm


def camera_focal_px(focal_mm: float | None, sensor_width_mm: float | None, paths,
                    width_px: int) -> tuple[float | None, str]:
    """The pinhole focal length in px (None: orthographic) and why.

    ``focal_mm`` with ``sensor_width_mm`` as given (``--focal``, ``--sensor-width``); what
    is missing of them is taken from the first frame's EXIF (focal length; sensor width from
    the focal-plane resolution); ``focal_mm = 0`` keeps the orthographic camera.
    """
    from rtiacq.core.imagefacts import lens_mm

    if focal_mm == 0:
        return None, "orthographic reflection (--focal 0)"
    exif = lens_mm(paths[0]) if paths and Path(paths[0]).is_file() else None
    focal = focal_mm or (exif[0] if exif else None)
    sensor = sensor_width_mm or (exif[1] if exif else None)
    if not (focal and sensor):
        return None, "orthographic reflection (no focal length given, none in EXIF)"
    f_px = focal_px_from_mm(focal, sensor, width_px)
    src = (f"focal {focal:g} mm from {'--focal' if focal_mm else 'EXIF'} and sensor width "
           f"{sensor:.2f} mm from {'--sensor-width' if sensor_width_mm else 'EXIF'}")
    return f_px, f"pinhole reflection, focal {f_px:.1f} px ({src}; --focal 0 for orthographic)"
