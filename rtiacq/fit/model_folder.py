"""rtiacq's model folder (INTERFACES.md §4): ``model.json`` plus ``.npy`` arrays.

Writing goes through a temporary sibling folder renamed into place (nothing half-written);
the big ``coeffs.npy`` can be streamed band by band from the fitter (:class:`ModelFolderWriter`).
Reading checks ``format_version`` (a higher major is a :class:`VersionError`) and the model name.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from rtiacq import __version__
from rtiacq.core.atomic import atomic_dir
from rtiacq.core.errors import FormatError, InputError
from rtiacq.core.jsonio import read_json, write_json
from rtiacq.fit.base import MODEL_NAMES, Conditioning, Model
from rtiacq.fit.sinks import NpyBandWriter

READS_MAJOR = 1
_ARRAYS = ("coeffs", "basis", "mean", "chroma", "normals", "albedo")


def model_json(model: Model, *, input_info: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``model.json`` document of ``model``."""
    cond = model.conditioning.to_json() if model.conditioning is not None else None
    info = {k: v for k, v in model.info.items() if k not in ("seconds", "rtiacq_version")}
    return {
        "format_version": "1.0",
        "rtiacq_version": __version__,
        "model": model.model,
        "params": model.params,
        "fit_space": model.fit_space,
        "size_px": [int(model.size_px[0]), int(model.size_px[1])],
        "lights": np.round(np.asarray(model.lights, np.float64), 8).tolist(),
        "per_pixel_lights": bool(model.per_pixel_lights),
        "residual_rms": None if not np.isfinite(model.residual_rms) else model.residual_rms,
        "conditioning": cond,
        "input": input_info if input_info is not None else model.info.get("input", {}),
        "seconds": float(model.info.get("seconds", 0.0)),
        "arrays": [a for a in _ARRAYS if getattr(model, a) is not None],
        "info": info,
    }


class ModelFolderWriter:
    """Sinks that stream arrays into a temporary model folder; see :func:`model_folder`."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self._writers: dict[str, NpyBandWriter] = {}
        self.finished = False

    def sink(self, name: str, shape: tuple[int, ...]) -> NpyBandWriter:
        """A band writer for ``name``.npy (``coeffs`` or ``chroma``) of ``shape``."""
        w = NpyBandWriter(self.folder / f"{name}.npy", shape)
        self._writers[name] = w
        return w

    def finish(self, model: Model, *, input_info: dict[str, Any] | None = None) -> None:
        """Write the arrays not streamed yet and ``model.json``."""
        for w in self._writers.values():
            w.close()
        for name in _ARRAYS:
            arr = getattr(model, name)
            if arr is None or name in self._writers:
                continue
            np.save(self.folder / f"{name}.npy", np.ascontiguousarray(arr, dtype="<f4"))
        write_json(self.folder / "model.json", model_json(model, input_info=input_info))
        self.finished = True

    def close(self) -> None:
        for w in self._writers.values():
            w.close()


@contextlib.contextmanager
def model_folder(path: str | os.PathLike) -> Iterator[ModelFolderWriter]:
    """Context manager: a writer into a temporary folder that replaces ``path`` on success.

    The block must call ``writer.finish(model)``; on an exception (or without ``finish``)
    nothing is left at ``path``.
    """
    with atomic_dir(path) as tmp:
        w = ModelFolderWriter(Path(tmp))
        try:
            yield w
        finally:
            w.close()
        if not w.finished:
            raise RuntimeError("model_folder: finish(model) was not called")


def write_model(path: str | os.PathLike, model: Model, *,
                input_info: dict[str, Any] | None = None) -> Path:
    """Write ``model`` (arrays in memory) as a model folder at ``path``. Returns the path."""
    with model_folder(path) as w:
        w.finish(model, input_info=input_info)
    return Path(path)


def read_model_folder(path: str | os.PathLike, *, mmap: bool = True) -> Model:
    """Read a model folder (or its ``model.json``) into a :class:`Model`.

    Arrays are memory-mapped read-only when ``mmap``. Raises VersionError for a folder written
    by a newer rtiacq (higher major ``format_version``), FormatError for an unknown model name
    or missing/inconsistent arrays, InputError when there is no model.json.
    """
    p = Path(path)
    folder = p.parent if p.name == "model.json" else p
    mj = folder / "model.json"
    if not mj.is_file():
        raise InputError("not a model folder (no model.json); fit one with `rtiacq fit`",
                         path=folder)
    doc = read_json(mj, reads_major=READS_MAJOR)
    name = doc.get("model")
    if name not in MODEL_NAMES or name == "neural":
        raise FormatError(f"unknown model {name!r}; this rtiacq reads "
                          f"{', '.join(m for m in MODEL_NAMES if m != 'neural')}", path=mj)
    arrays: dict[str, np.ndarray | None] = {}
    for a in doc.get("arrays", _ARRAYS):
        f = folder / f"{a}.npy"
        if not f.is_file():
            raise FormatError(f"{a}.npy listed in model.json is missing", path=folder)
        try:
            arrays[a] = np.load(f, mmap_mode="r" if mmap else None, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise FormatError(f"cannot read {a}.npy: {exc}", path=f) from None
    W, H = (int(s) for s in doc.get("size_px", (0, 0)))
    c = arrays.get("coeffs")
    if c is not None and (c.ndim != 4 or c.shape[:2] != (H, W)):
        raise FormatError(f"coeffs.npy has shape {c.shape}, model.json says {W}×{H}", path=mj)
    if name != "normals" and c is None:
        raise FormatError(f"a {name} model needs coeffs.npy", path=folder)
    cond = doc.get("conditioning") or None
    conditioning = None if cond is None else Conditioning(
        kappa=float(cond.get("kappa", float("nan"))), rank=int(cond.get("rank", 0)),
        regularisation=float(cond.get("regularisation", 0.0)),
        max_leverage=float(cond["max_leverage"]) if cond.get("max_leverage") is not None
        else float("nan"))
    rms = doc.get("residual_rms")
    try:
        return Model(model=name, params=dict(doc.get("params", {})), coeffs=c,
                     lights=np.asarray(doc.get("lights", []), np.float64).reshape(-1, 3),
                     fit_space=doc.get("fit_space", "srgb"), size_px=(W, H),
                     basis=arrays.get("basis"), mean=arrays.get("mean"),
                     chroma=arrays.get("chroma"), normals=arrays.get("normals"),
                     albedo=arrays.get("albedo"),
                     residual_rms=float("nan") if rms is None else float(rms),
                     conditioning=conditioning,
                     per_pixel_lights=bool(doc.get("per_pixel_lights", False)),
                     info={"source": str(folder), "input": doc.get("input", {}),
                           "seconds": doc.get("seconds"), **doc.get("info", {})})
    except ValueError as exc:
        raise FormatError(str(exc), path=mj) from None
