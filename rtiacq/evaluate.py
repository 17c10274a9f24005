"""PSNR and SSIM of relit images against photographs, per image and overall (INTERFACES.md §5),
and leave-one-out evaluation (CALIBRATION.md §6.2).

PSNR has peak 1.0 on [0, 1] values (255 for 8-bit). SSIM follows Wang et al. 2004: Gaussian
window σ = 1.5 (11 × 11), K1 = 0.01, K2 = 0.03, data range 1, computed per channel on the
valid region (no padding) and averaged over R, G, B. In the default ``srgb`` space the render is
quantised to 8 bits exactly as a viewer's PNG would be, and compared with the stored values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rtiacq.core.colour import srgb_to_linear
from rtiacq.core.errors import InputError
from rtiacq.fit.base import Model
from rtiacq.relight import relight_image

SPACES = ("srgb", "linear")
_SIGMA = 1.5
_RADIUS = 5  # 11 × 11 window


def psnr_db(a: np.ndarray, b: np.ndarray, *, mask: np.ndarray | None = None) -> float:
    """PSNR (dB, peak 1.0) of two float images (H, W, 3) in [0, 1], inside ``mask`` (H, W)."""
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    if mask is not None:
        d = d[np.asarray(mask, bool)]
    mse = float(np.mean(d * d)) if d.size else float("nan")
    return float("inf") if mse == 0 else float(10.0 * np.log10(1.0 / mse))


def _gauss(x: np.ndarray) -> np.ndarray:
    """Valid-region Gaussian filtering (σ 1.5, 11 taps) of (H, W) float64."""
    t = np.arange(-_RADIUS, _RADIUS + 1, dtype=np.float64)
    k = np.exp(-t * t / (2 * _SIGMA * _SIGMA))
    k /= k.sum()
    import cv2

    y = cv2.sepFilter2D(np.ascontiguousarray(x, np.float64), cv2.CV_64F, k, k)
    return y[_RADIUS:-_RADIUS, _RADIUS:-_RADIUS]


def ssim_map(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """SSIM map of two single-channel float images in [0, 1] (valid region, (H−10, W−10))."""
    x = np.asarray(a, np.float64)
    y = np.asarray(b, np.float64)
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    mx, my = _gauss(x), _gauss(y)
    sxx = _gauss(x * x) - mx * mx
    syy = _gauss(y * y) - my * my
    sxy = _gauss(x * y) - mx * my
    return ((2 * mx * my + c1) * (2 * sxy + c2)) / ((mx * mx + my * my + c1) * (sxx + syy + c2))


def ssim(a: np.ndarray, b: np.ndarray, *, mask: np.ndarray | None = None) -> float:
    """Mean SSIM over R, G, B of two (H, W, 3) float images in [0, 1] (inside ``mask``)."""
    A, B = np.asarray(a), np.asarray(b)
    if A.shape[0] <= 2 * _RADIUS or A.shape[1] <= 2 * _RADIUS:
        raise InputError(f"images of {A.shape[1]}×{A.shape[0]} px are too small for SSIM")
    m = None
    if mask is not None:
        m = np.asarray(mask, bool)[_RADIUS:-_RADIUS, _RADIUS:-_RADIUS]
    vals = []
    for c in range(A.shape[2]):
        s = ssim_map(A[..., c], B[..., c])
        vals.append(float(np.mean(s[m] if m is not None else s)))
    return float(np.mean(vals))


@dataclass(frozen=True)
class ImageScore:
    name: str
    psnr_db: float
    ssim: float


@dataclass(frozen=True)
class Evaluation:
    """Scores per image and their means, with the space and mask used."""

    space: str
    mask: str | None
    images: list[ImageScore] = field(default_factory=list)

    @property
    def mean_psnr_db(self) -> float:
        return float(np.mean([s.psnr_db for s in self.images])) if self.images else float("nan")

    @property
    def mean_ssim(self) -> float:
        return float(np.mean([s.ssim for s in self.images])) if self.images else float("nan")

    def to_json(self) -> dict[str, Any]:
        """The ``evaluate --json`` document of INTERFACES.md §5."""
        return {"space": self.space, "mask": self.mask,
                "images": [{"name": s.name, "psnr_db": _num(s.psnr_db), "ssim": _num(s.ssim)}
                           for s in self.images],
                "mean_psnr_db": _num(self.mean_psnr_db), "mean_ssim": _num(self.mean_ssim)}


def _num(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def compare(render_srgb: np.ndarray, photo_srgb: np.ndarray, *, space: str = "srgb",
            mask: np.ndarray | None = None) -> tuple[float, float]:
    """PSNR and SSIM of a render against a photo, both sRGB display values in [0, 1].

    ``srgb``: the render is quantised to 8 bits (as a viewer's PNG); ``linear``: both are
    linearised first. Returns (psnr_db, ssim).
    """
    if space not in SPACES:
        raise InputError(f"unknown space {space!r}; use srgb or linear")
    a = np.round(np.clip(render_srgb, 0, 1) * 255.0) / 255.0
    b = np.asarray(photo_srgb, np.float64)
    if a.shape != b.shape:
        raise InputError(f"render is {a.shape[1]}×{a.shape[0]} px but the photo "
                         f"{b.shape[1]}×{b.shape[0]}; evaluate against the same view")
    if space == "linear":
        a, b = srgb_to_linear(a), srgb_to_linear(b)
    return psnr_db(a, b, mask=mask), ssim(a, b, mask=mask)


def evaluate_model(model: Model, photos: Sequence[np.ndarray], directions: np.ndarray,
                   names: Sequence[str], *, space: str = "srgb", mask: np.ndarray | None = None,
                   mask_name: str | None = None, rbf: str | None = None) -> Evaluation:
    """Relight ``model`` at each direction and score it against ``photos`` (sRGB [0, 1])."""
    dirs = np.asarray(directions, np.float64).reshape(-1, 3)
    if not (len(photos) == len(dirs) == len(names)):
        raise InputError(f"{len(photos)} photos, {len(dirs)} lights and {len(names)} names "
                         "must agree")
    scores = []
    for name, d, photo in zip(names, dirs, photos, strict=True):
        p, s = compare(relight_image(model, d, rbf=rbf), photo, space=space, mask=mask)
        scores.append(ImageScore(str(name), p, s))
    return Evaluation(space=space, mask=mask_name, images=scores)
