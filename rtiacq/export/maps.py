"""Normal maps and albedo images (FORMATS.md §7), written and read back.

Normal map: per channel ``round((n + 1)/2 · 255)`` (8-bit, Relight's normals task) or
``round((n + 1)/2 · 65535)`` (16-bit, an rtiacq extension, named ``*_16bit.png``); R = x right,
G = y up, B = z towards the camera. Albedo: linear albedo written as sRGB-encoded 8-bit pixels.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rtiacq.core.colour import linear_to_srgb
from rtiacq.core.errors import ExportError, FormatError
from rtiacq.core.geometry import normalize
from rtiacq.core.imageio import read_image
from rtiacq.core.imagewrite import write_image
from rtiacq.fit.base import Model


def encode_normals(normals: np.ndarray, *, bits: int = 8) -> np.ndarray:
    """Unit normals (H, W, 3) → uint8/uint16 (H, W, 3), ``round((n+1)/2·(2^bits − 1))``."""
    top = (1 << bits) - 1
    n = normalize(normals)
    v = np.clip(np.rint((n + 1.0) / 2.0 * top), 0, top)
    return v.astype(np.uint8 if bits == 8 else np.uint16)


def decode_normals(pixels: np.ndarray) -> np.ndarray:
    """uint8/uint16 (H, W, 3) RGB normal map → unit normals float32 (``v/top·2 − 1``, renormalised)."""
    top = 255.0 if pixels.dtype == np.uint8 else 65535.0
    n = pixels.astype(np.float64) / top * 2.0 - 1.0
    return normalize(n).astype(np.float32)


def write_normal_map(path: str | Path, normals: np.ndarray, *, bits: int = 8) -> Path:
    """Write a normal map PNG atomically (8-bit default, 16-bit extension); returns the path."""
    if bits not in (8, 16):
        raise ValueError("bits must be 8 or 16")
    n = np.asarray(normals)
    if n.ndim != 3 or n.shape[-1] != 3 or not np.all(np.isfinite(n)):
        raise ExportError("normals must be a finite (H, W, 3) array")
    out = Path(path)
    write_image(out, encode_normals(n, bits=bits))
    return out


def read_normal_map(path: str | Path) -> np.ndarray:
    """Read an 8- or 16-bit RGB normal map as unit normals float32 (H, W, 3)."""
    px = read_image(path, space="srgb").pixels
    if px.ndim != 3 or px.shape[-1] != 3:
        raise FormatError("a normal map must be an RGB image", path=path)
    return decode_normals(px)


def write_albedo(path: str | Path, albedo: np.ndarray, *, fit_space: str = "linear",
                 quality: int = 95) -> Path:
    """Write an albedo image (8-bit sRGB pixels) atomically; linear input is sRGB-encoded,
    values clipped to [0, 1]. ``.png`` or ``.jpg`` by the suffix. Returns the path."""
    a = np.asarray(albedo, dtype=np.float64)
    if a.ndim != 3 or a.shape[-1] != 3 or not np.all(np.isfinite(a)):
        raise ExportError("albedo must be a finite (H, W, 3) array")
    a = np.clip(a, 0.0, 1.0)
    if fit_space == "linear":
        a = linear_to_srgb(a)
    out = Path(path)
    write_image(out, np.clip(np.rint(a * 255.0), 0, 255).astype(np.uint8), quality=quality)
    return out


def model_normals(model: Model) -> np.ndarray:
    """Normals of a model: the normals model's own, else photometric normals of the RTI model.

    For RTI models the normal is estimated as Relight and OpenLIME do from three renders at
    45° elevation (directions 120° apart; grey = R + G + B), solved per pixel.
    """
    if model.normals is not None:
        return model.normals.astype(np.float32)
    if model.coeffs is None:
        raise ExportError(f"a {model.model} model has no normals")
    from rtiacq.fit.render import render

    a, b = np.pi / 4, np.pi / 6
    L = np.array([[np.sin(a) * np.cos(k * b), np.sin(a) * np.sin(k * b), np.cos(a)]
                  for k in (1, 5, 9)])
    bright = np.stack([render(model, li).sum(axis=-1) for li in L], axis=-1)  # (H, W, 3)
    n = bright.astype(np.float64) @ np.linalg.inv(L).T
    return normalize(n).astype(np.float32)


def model_albedo(model: Model) -> tuple[np.ndarray, str]:
    """Albedo of a model and its space: the normals model's own (linear), else the render at
    the zenith light (the model's fit space)."""
    if model.albedo is not None:
        return model.albedo.astype(np.float32), "linear"
    if model.coeffs is None:
        raise ExportError(f"a {model.model} model has no albedo")
    from rtiacq.fit.render import render

    return render(model, np.array([0.0, 0.0, 1.0])), model.fit_space
