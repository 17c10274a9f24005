"""rtiacq.core — the data model, file I/O and the files between the stages.

May import numpy, scipy, cv2, rawpy and Pillow, nothing else of the project.
Heavy modules (OpenCV, rawpy) are imported by the submodules that need them.
"""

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
]
