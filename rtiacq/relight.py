"""Render any model at new lights: a model folder, a ``.ptm``, a ``.rti`` or a web ``info.json``.

Model folders are read by :mod:`rtiacq.fit.model_folder`; exported files by
``rtiacq.export.read_model``. Web rbf models interpolate as current OpenLIME does (adaptive
width); model-folder rbf models use their stored fixed ``sigma`` (INTERFACES.md §5).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rtiacq.core.errors import InputError
from rtiacq.fit.base import Model
from rtiacq.fit.render import render, to_srgb_display

FORMATS = {"png": (".png", 8), "png16": (".png", 16), "jpg": (".jpg", 8)}


def load_model(path: str | os.PathLike) -> Model:
    """Open a model folder (with ``model.json``) or an exported model file/folder."""
    p = Path(path)
    if not p.exists():
        raise InputError("model not found; give a model folder, .ptm, .rti or info.json",
                         path=p)
    if (p.is_dir() and (p / "model.json").is_file()) or p.name == "model.json":
        from rtiacq.fit.model_folder import read_model_folder
        return read_model_folder(p)
    from rtiacq.export import read_model
    return read_model(p)


def relight_image(model: Model, light: np.ndarray, *, rbf: str | None = None) -> np.ndarray:
    """One relit image as sRGB display values, float32 (H, W, 3) in [0, 1].

    Linear-space models are rendered in linear light and then sRGB-encoded.
    """
    return to_srgb_display(model, render(model, np.asarray(light, np.float64), rbf=rbf))


def parse_light(text: str) -> np.ndarray:
    """``"LX,LY[,LZ]"`` → unit (3,) direction; LZ = sqrt(1 − LX² − LY²) when omitted."""
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",")]
    except ValueError:
        raise InputError(f"--light {text!r} is not LX,LY[,LZ] numbers") from None
    if len(vals) == 2:
        r2 = vals[0] ** 2 + vals[1] ** 2
        if r2 > 1.0:
            raise InputError(f"--light {text!r}: LX² + LY² must be at most 1")
        vals.append(float(np.sqrt(max(0.0, 1.0 - r2))))
    if len(vals) != 3 or not np.all(np.isfinite(vals)) or np.linalg.norm(vals) < 1e-9:
        raise InputError(f"--light {text!r} is not a direction LX,LY[,LZ]")
    d = np.asarray(vals, np.float64)
    return d / np.linalg.norm(d)


def relight_to_folder(model: Model, names: Sequence[str], directions: np.ndarray,
                      out: str | os.PathLike, *, fmt: str = "png",
                      rbf: str | None = None) -> list[Path]:
    """Write one image per light into ``out`` (whole or not at all) plus ``relit.lp``.

    Parameters
    ----------
    names : output base names (extension replaced by the format's).
    directions : (N, 3) unit directions.
    fmt : "png" (8-bit sRGB, default), "png16" or "jpg".

    Returns
    -------
    The written image paths (in their final place).
    """
    from rtiacq.core.atomic import atomic_dir
    from rtiacq.core.imagewrite import write_image
    from rtiacq.core.lp import write_lp

    if fmt not in FORMATS:
        raise InputError(f"unknown format {fmt!r}; use png, png16 or jpg")
    ext, bits = FORMATS[fmt]
    dirs = np.asarray(directions, np.float64).reshape(-1, 3)
    if len(names) != len(dirs):
        raise InputError(f"{len(names)} names for {len(dirs)} lights")
    outp = Path(out)
    outp.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(outp) as tmp:
        files = []
        for name, d in zip(names, dirs, strict=True):
            fname = Path(name).stem + ext
            write_image(Path(tmp) / fname, relight_image(model, d, rbf=rbf), bits=bits)
            files.append(fname)
        write_lp(Path(tmp) / "relit.lp", files, dirs)
        written = [outp / f for f in files]
    return written
