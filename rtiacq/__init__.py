"""rtiacq — Reflectance Transformation Imaging from the dome to the viewer.

Importing this package is light: it loads no OpenCV, Textual or device code.
"""

__version__ = "0.1.0"

from rtiacq.core.errors import RtiacqError  # noqa: E402

__all__ = ["__version__", "RtiacqError"]
