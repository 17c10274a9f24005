"""Registration: decide whether to warp, build the warps, apply them (CALIBRATION.md §3).

A warp is the 2×3 affine that maps a frame's pixel to frame 1's (``calibration.json``
``alignment.warps``): for a pure drift ``(du, dv)`` (INTERFACES.md §2 sign) it is
``[[1, 0, −du], [0, 1, −dv]]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["RegistrationPlan", "alignment_record", "plan_registration", "register_frame",
           "warps_from_shifts"]

_MODES = ("auto", "off", "translation", "affine")


@dataclass(frozen=True)
class RegistrationPlan:
    """Whether to register, with which model, and why (for ``calibration.json``)."""

    applied: bool
    model: str | None
    reason: str


def plan_registration(shifts_px: np.ndarray, *, threshold_px: float = 0.25,
                      mode: str = "auto") -> RegistrationPlan:
    """Register only when some frame drifted more than ``threshold_px``.

    Parameters
    ----------
    shifts_px : (N, 2) float
        Measured drift per frame (frame 1 = (0, 0)).
    threshold_px : float
        Dead band: smaller drifts are left alone (resampling costs more than it gains).
    mode : "auto" | "off" | "translation" | "affine"
        ``--align``; an explicit model registers whatever the drift.

    Returns
    -------
    RegistrationPlan
    """
    if mode not in _MODES:
        raise ValueError(f"mode must be one of {_MODES}, got {mode!r}")
    s = np.asarray(shifts_px, np.float64).reshape(-1, 2)
    mag = np.linalg.norm(s, axis=1) if len(s) else np.zeros(0)
    worst = float(mag.max()) if len(mag) else 0.0
    frame = int(np.argmax(mag)) + 1 if len(mag) else 0
    if mode == "off":
        return RegistrationPlan(False, None, f"alignment off (--align off); largest measured "
                                f"drift {worst:.2f} px (frame {frame})")
    if mode in ("translation", "affine"):
        return RegistrationPlan(True, mode, f"--align {mode} asked; largest measured drift "
                                f"{worst:.2f} px (frame {frame})")
    if worst > threshold_px:
        over = int((mag > threshold_px).sum())
        return RegistrationPlan(True, "translation",
                                f"{over} frame(s) drifted more than {threshold_px:g} px "
                                f"(largest {worst:.2f} px, frame {frame})")
    return RegistrationPlan(False, None, f"largest measured drift {worst:.2f} px (frame {frame}) "
                            f"is within the {threshold_px:g} px threshold")


def warps_from_shifts(shifts_px: np.ndarray) -> np.ndarray:
    """(N, 2, 3) float64 warps mapping each frame's pixel to frame 1's, for pure drifts."""
    s = np.asarray(shifts_px, np.float64).reshape(-1, 2)
    w = np.zeros((len(s), 2, 3))
    w[:, 0, 0] = w[:, 1, 1] = 1.0
    w[:, :, 2] = -s
    return w


def register_frame(img: np.ndarray, warp_2x3: np.ndarray, *,
                   return_mask: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Resample a frame onto frame 1's pixel grid.

    Lanczos-4 on float data, edges reflected, results clamped to the input's range (Lanczos
    rings at highlights); use linear data (CALIBRATION.md §3.7).

    Parameters
    ----------
    img : (H, W) or (H, W, C) array
    warp_2x3 : (2, 3) float
        Maps the frame's pixel to frame 1's (``calibration.json`` ``alignment.warps``).
    return_mask : bool
        Also return the (H, W) bool mask of output pixels that came from inside the frame.

    Returns
    -------
    array of img's shape and dtype (and the mask)
    """
    a = np.asarray(img)
    h, w = a.shape[:2]
    m = np.asarray(warp_2x3, np.float64).reshape(2, 3)
    src = a.astype(np.float32) if a.dtype.kind != "f" else a
    out = cv2.warpAffine(src, m, (w, h), flags=cv2.INTER_LANCZOS4,
                         borderMode=cv2.BORDER_REFLECT101)
    lo, hi = float(src.min()), float(src.max())
    np.clip(out, lo, hi, out=out)
    if a.dtype.kind in "ui":
        out = np.rint(out).astype(a.dtype)
    elif out.dtype != a.dtype:
        out = out.astype(a.dtype)
    if not return_mask:
        return out
    valid = cv2.warpAffine(np.ones((h, w), np.uint8), m, (w, h), flags=cv2.INTER_NEAREST,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
    return out, valid


def alignment_record(shifts_px: np.ndarray, plan: RegistrationPlan) -> dict:
    """The ``alignment`` entry of ``calibration.json`` (INTERFACES.md §3).

    ``measured_drift_px`` is reported either way; ``warps`` only when registering.
    """
    s = np.asarray(shifts_px, np.float64).reshape(-1, 2)
    warps = warps_from_shifts(s) if plan.applied else None
    return {
        "measured_drift_px": [[round(float(a), 4), round(float(b), 4)] for a, b in s],
        "applied": bool(plan.applied),
        "model": plan.model,
        "reason": plan.reason,
        "warps": None if warps is None else np.round(warps, 6).tolist(),
    }
