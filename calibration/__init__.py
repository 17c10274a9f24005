"""calibration — spheres, highlights, lights, alignment and intensity correction.

Pure maths on arrays (except ``report``, which writes the overlay PNGs). Imports
``rtiacq.core`` only. The one entry point is :func:`calibrate` (``calibration.entry``),
re-exported lazily so that importing a submodule stays cheap.
"""

from __future__ import annotations

__all__ = ["calibrate", "CalibrationOptions", "CalibrationResult"]


def __getattr__(name: str):
    if name in __all__:
        from calibration import entry

        return getattr(entry, name)
    raise AttributeError(f"module 'calibration' has no attribute {name!r}")
