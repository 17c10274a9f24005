"""Open any exported model by its file: ``.ptm``, ``.rti``, a web ``info.json`` or its folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rtiacq.core.errors import FormatError
from rtiacq.fit.base import Model


def read_model(path: str | Path) -> Model:
    """Read an exported model as a :class:`~rtiacq.fit.base.Model` (0–1 scale, sRGB values).

    Dispatches on ``.ptm``, ``.rti``, ``info.json`` or a folder holding ``info.json``.
    Anything else raises :class:`FormatError`.
    """
    p = Path(path)
    if p.is_dir():
        if (p / "info.json").is_file():
            from rtiacq.export.web import read_web
            return read_web(p)
        raise FormatError("folder has no info.json; not a web RTI folder", path=p)
    suffix = p.suffix.lower()
    if not p.exists():
        raise FormatError("file not found", path=p)
    if suffix == ".ptm":
        from rtiacq.export.ptm import read_ptm
        return read_ptm(p)
    if suffix == ".rti":
        from rtiacq.export.rti import read_rti
        return read_rti(p)
    if suffix == ".json":
        from rtiacq.export.web import read_web
        return read_web(p)
    raise FormatError(f"unknown model file type {suffix or '(none)'}; rtiacq reads .ptm, .rti "
                      "and web info.json", path=p)


def relight_web(model_or_path: Model | str | Path, light: np.ndarray) -> np.ndarray:
    """Render an exported model as its viewer does, at one light (3,).

    The model's own rule is used: web rbf models interpolate with current OpenLIME's adaptive
    kernel (FORMATS.md §4.6), hsh with the θ clamp of the format it came from. Returns
    float32 (H, W, 3) sRGB display values clipped to [0, 1].
    """
    from rtiacq.fit.render import render

    model = model_or_path if isinstance(model_or_path, Model) else read_model(model_or_path)
    return np.clip(render(model, np.asarray(light, np.float64)), 0.0, 1.0).astype(np.float32)
