"""The per-frame corrections of a calibrated folder (INTERFACES.md §3).

``rtiacq calibrate`` measures a dark frame and the stack's drift but, unless asked to write
the corrected stack (``--write-stack``), leaves the frames as they are. A later stage that
reads the calibrated folder applies the corrections itself, in linear light and in this
order: dark-frame subtraction, then the registration warp (frame k's pixels mapped onto
frame 1's), then the division by the interpolated ``intensity`` (done by the fitters from the
light field). This module holds the first two, shared by the writer and the readers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from rtiacq.core.errors import FormatError, InputError
from rtiacq.core.imageio import read_float

__all__ = ["FrameCorrections", "corrections_from_calibration", "intensity_applied",
           "subtract_dark", "warp_frame"]


def subtract_dark(frame: np.ndarray, dark: np.ndarray, *, exposure_ratio: float = 1.0,
                  clamp: bool = True) -> np.ndarray:
    """Remove a dark/ambient frame: ``frame − exposure_ratio · dark`` (CALIBRATION.md §2.1).

    Parameters
    ----------
    frame, dark : (H, W) or (H, W, 3) float arrays, linear, same shape
    exposure_ratio : float
        ``t_frame / t_dark`` when the exposures differ.
    clamp : bool
        Clip negative results to 0 (leave False while more corrections follow).

    Returns
    -------
    float32 array, same shape

    Raises
    ------
    ValueError
        Shapes differ.
    """
    f = np.asarray(frame, np.float32)
    d = np.asarray(dark, np.float32)
    if f.shape != d.shape:
        raise ValueError(f"dark frame shape {d.shape} differs from the frame's {f.shape}")
    out = f - np.float32(exposure_ratio) * d
    if clamp:
        np.maximum(out, np.float32(0), out=out)
    return out


def warp_frame(linear: np.ndarray, warp: np.ndarray) -> np.ndarray:
    """A frame resampled into frame 1's geometry.

    ``warp`` (2, 3) maps a pixel of this frame to frame 1's (the ``alignment.warps`` of
    ``calibration.json``); Lanczos resampling, edges replicated (see
    :meth:`FrameCorrections.valid_mask` for the pixels that came from outside the frame).
    Returns float32, same shape, clipped to [0, 1].
    """
    a = np.asarray(linear, np.float32)
    h, w = a.shape[:2]
    out = cv2.warpAffine(a, np.asarray(warp, np.float64), (w, h), flags=cv2.INTER_LANCZOS4,
                         borderMode=cv2.BORDER_REPLICATE)
    return np.clip(out, 0.0, 1.0, out=out)


def _is_identity(warp: np.ndarray, *, atol: float = 1e-9) -> bool:
    return bool(np.allclose(warp, [[1, 0, 0], [0, 1, 0]], atol=atol))


@dataclass(frozen=True, eq=False)
class FrameCorrections:
    """What a reader of a calibrated folder applies to each frame before fitting.

    Attributes
    ----------
    dark_linear : (H, W, 3) float32 linear dark frame, or None.
    dark_name : its file name (for messages), or None.
    warps : frame name (case-folded) → (2, 3) float64 warp onto frame 1; frames absent from
        it (or with an identity warp) are not resampled.
    """

    dark_linear: np.ndarray | None
    dark_name: str | None
    warps: dict[str, np.ndarray]

    @classmethod
    def build(cls, names, warps, dark_linear: np.ndarray | None = None,
              dark_name: str | None = None) -> FrameCorrections:
        """From frame ``names`` and their (N, 2, 3) ``warps`` (or None); identity warps are
        dropped."""
        table = {}
        if warps is not None:
            for name, w in zip(names, np.asarray(warps, dtype=np.float64), strict=True):
                if not _is_identity(w):
                    table[str(name).casefold()] = w
        return cls(None if dark_linear is None else np.asarray(dark_linear, np.float32),
                   dark_name, table)

    @property
    def active(self) -> bool:
        return self.dark_linear is not None or bool(self.warps)

    @property
    def listed(self) -> list[str]:
        """The INTERFACES.md §3 names of what is applied: "dark", "registration"."""
        return (["dark"] if self.dark_linear is not None else []) + (
            ["registration"] if self.warps else [])

    def apply(self, linear: np.ndarray, name: str) -> np.ndarray:
        """Frame ``name`` (float (H, W, 3) linear in [0, 1]) corrected: float32, same shape."""
        x = np.asarray(linear, np.float32)
        if self.dark_linear is not None:
            if self.dark_linear.shape != x.shape:
                raise InputError(f"dark frame {self.dark_name} is {self.dark_linear.shape[1]}x"
                                 f"{self.dark_linear.shape[0]}, frame {name} "
                                 f"{x.shape[1]}x{x.shape[0]}; recalibrate with a matching "
                                 f"dark frame")
            x = subtract_dark(x, self.dark_linear)
        warp = self.warps.get(name.casefold())
        if warp is not None:
            x = warp_frame(x, warp)
        return x

    def valid_mask(self, size_px: tuple[int, int]) -> np.ndarray:
        """(H, W) bool: pixels that every warp fills from inside its frame (≥ 1 px in)."""
        w, h = size_px
        ok = np.ones((h, w), bool)
        inside = np.ones((h, w), np.float32)
        for warp in self.warps.values():
            m = cv2.warpAffine(inside, warp, (w, h), flags=cv2.INTER_NEAREST,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            ok &= cv2.erode(m, np.ones((3, 3), np.uint8)) > 0.5
        return ok


def _dark_path(doc: dict, root: Path, frames_folder: Path) -> Path | None:
    inten = doc.get("intensity") or {}
    given = inten.get("dark_frame_path")
    name = inten.get("dark_frame")
    for cand in ([Path(given) if Path(given).is_absolute() else root / given] if given
                 else []) + ([frames_folder / name] if name else []):
        if cand.is_file():
            return cand
    if name or given:
        raise InputError(f"dark frame {given or name} named in calibration.json not found; "
                         f"put it back or recalibrate", path=root / "calibration.json")
    return None


def intensity_applied(doc: dict) -> bool:
    """Whether the frames a calibrated folder serves are already divided by its
    ``intensity`` (a written stack that lists it): then a reader divides by nothing."""
    stack = doc.get("stack") or {}
    return bool(stack.get("written")) and "intensity" in (stack.get("corrections") or [])


def corrections_from_calibration(doc: dict, root: str | Path,
                                 frames_folder: str | Path) -> FrameCorrections | None:
    """The corrections a reader must still apply, from a ``calibration.json`` document.

    ``root`` is the calibrated folder, ``frames_folder`` where its frames are read from.
    Returns None when the stack was written (``stack.written``: its frames already have
    them) or nothing applies.

    Raises
    ------
    FormatError
        A malformed ``alignment.warps``.
    InputError
        The dark frame it names is missing.
    """
    root, frames_folder = Path(root), Path(frames_folder)
    if (doc.get("stack") or {}).get("written"):
        return None
    dark_path = _dark_path(doc, root, frames_folder)
    dark = None if dark_path is None else read_float(dark_path)
    names = [f.get("name") for f in (doc.get("input") or {}).get("frames", [])]
    arr = None
    align = doc.get("alignment") or {}
    if align.get("applied") and align.get("warps"):
        try:
            arr = np.asarray(align["warps"], dtype=np.float64)
        except (TypeError, ValueError):
            arr = np.empty(0)
        if arr.shape != (len(names), 2, 3) or not np.all(np.isfinite(arr)):
            raise FormatError(f"alignment.warps must be {len(names)} 2x3 matrices, one per "
                              f"input frame; recalibrate", path=root / "calibration.json")
    corr = FrameCorrections.build(names, arr, dark,
                                  None if dark_path is None else dark_path.name)
    return corr if corr.active else None
