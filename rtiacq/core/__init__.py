"""rtiacq.core — the data model, file I/O and the files between the stages.

May import numpy, scipy, cv2, rawpy and Pillow, nothing else of the project.
Heavy modules (OpenCV, rawpy) are imported by the submodules that need them; the names below
other than the errors are loaded lazily on first access.

Modules: ``colour`` (sRGB ↔ linear), ``atomic`` (no half-written output), ``jsonio``,
``imageio`` / ``rawio`` (image files), ``lp`` (`.lp` files), ``geometry`` (direction and
pixel conventions), ``lightfield`` (per-pixel lights), ``dome`` (dome geometry),
``relight_project`` (`.relight`), ``inputs`` (input folders), ``mlic`` (the stack).
"""

from importlib import import_module
from typing import Any

from rtiacq.core.errors import (
    CalibrationError,
    DeviceError,
    ExportError,
    FitError,
    FormatError,
    InputError,
    RtiacqError,
    RtiacqWarning,
    VersionError,
)

_LAZY = {
    "MLIC": "mlic", "Frame": "mlic",
    "LightField": "lightfield", "read_lightfield": "lightfield",
    "write_lightfield": "lightfield",
    "read_lp": "lp", "write_lp": "lp", "LpFile": "lp", "LpMessage": "lp",
    "read_image": "imageio", "write_image": "imageio", "read_float": "imageio",
    "to_float": "imageio", "image_size": "imageio",
    "srgb_to_linear": "colour", "linear_to_srgb": "colour",
    "find_input": "inputs", "InputSet": "inputs",
    "DomeGeometry": "dome", "Led": "dome", "read_dome": "dome", "builtin_dome": "dome",
    "read_relight_project": "relight_project",
}


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'rtiacq.core' has no attribute {name!r}")
    return getattr(import_module(f"rtiacq.core.{mod}"), name)


__all__ = [
    "CalibrationError",
    "DeviceError",
    "ExportError",
    "FitError",
    "FormatError",
    "InputError",
    "RtiacqError",
    "RtiacqWarning",
    "VersionError",
    *_LAZY,
]
