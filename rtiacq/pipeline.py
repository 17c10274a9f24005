"""The chain from a folder of frames to viewer files: open, (calibrate), fit, export.

:func:`fit_folder` is the whole of ``rtiacq fit``; :func:`build` is ``rtiacq build``: it plans
its steps (each with the reason it is taken or skipped), calibrates when the scene has
spheres and calibration is available (else uses the given ``.lp``), fits every model and
exports it.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from rtiacq.core.errors import InputError
from rtiacq.fit.base import Model
from rtiacq.fit.fitting import FitOptions, fit_model, parse_model
from rtiacq.fit.lights import FitLights

EXPORT_FORMATS = ("web", "ptm", "rti", "dzi", "normals", "albedo")


def parse_memory_mb(text: str | None, *, default_mb: float = 2048.0) -> float:
    """``"2G"``, ``"512M"``, ``"1500"`` (MiB) → MiB."""
    if text is None:
        return default_mb
    t = str(text).strip().upper().rstrip("B")
    mult = {"K": 1 / 1024, "M": 1.0, "G": 1024.0, "T": 1024.0 ** 2}
    try:
        if t and t[-1] in mult:
            return float(t[:-1]) * mult[t[-1]]
        return float(t)
    except ValueError:
        raise InputError(f"--max-memory {text!r} is not a size like 2G or 512M") from None


def open_stack(folder: str | os.PathLike, *, lp: str | os.PathLike | None = None,
               space: str = "auto", max_memory_mb: float = 2048.0):
    """Open an input folder as an MLIC with its lights: returns ``(mlic, FitLights)``.

    The stack is held in memory when it fits in half of ``max_memory_mb``, else in the
    on-disk cache. Raises InputError when no lights are known.
    """
    from rtiacq.core.mlic import MLIC

    mlic = MLIC.from_folder(folder, lp=lp, space=space, memory_budget_mb=max_memory_mb / 2)
    dirs = mlic.directions
    if dirs is None:
        mlic.close()
        raise InputError("no light directions for these frames; give --lp FILE or calibrate "
                         "the folder first", path=folder)
    return mlic, FitLights(dirs, mlic.lightfield)


def input_record(mlic, *, checksums: bool = True) -> dict[str, Any]:
    """The ``input`` entry of model.json: frames with sha256, the .lp and calibration used."""
    frames = []
    for f in mlic.frames:
        entry: dict[str, Any] = {"name": f.name}
        if checksums and f.path:
            h = hashlib.sha256()
            with open(f.path, "rb") as fh:
                for chunk in iter(lambda: fh.read(1 << 22), b""):
                    h.update(chunk)
            entry["sha256"] = h.hexdigest()
        frames.append(entry)
    meta = mlic.metadata
    return {"folder": meta.get("folder"), "lp": meta.get("lp"), "frames": frames,
            "matched_by": meta.get("matched_by"), "calibration": meta.get("calibration"),
            "encoding": mlic.encoding}


def fit_folder(folder: str | os.PathLike, model: str, out: str | os.PathLike, *,
               lp: str | os.PathLike | None = None, space: str = "auto",
               options: FitOptions | None = None, max_memory_mb: float = 2048.0) -> Model:
    """``rtiacq fit``: open ``folder``, fit ``model``, write the model folder ``out``."""
    parse_model(model)
    opts = options or FitOptions()
    budget = min(opts.budget_mb, max(16.0, max_memory_mb / 8))
    opts = replace(opts, budget_mb=budget)
    mlic, lights = open_stack(folder, lp=lp, space=space, max_memory_mb=max_memory_mb)
    try:
        return fit_model(mlic, lights, model, opts, out=out, input_info=input_record(mlic))
    finally:
        mlic.close()


# -------------------------------------------------------------------------------- build


@dataclass(frozen=True)
class Step:
    """One planned step of :func:`build`: name, whether it runs, and why."""

    name: str
    run: bool
    reason: str


@dataclass
class BuildResult:
    steps: list[Step] = field(default_factory=list)
    models: dict[str, str] = field(default_factory=dict)
    exports: dict[str, list[str]] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"steps": [s.__dict__ for s in self.steps], "models": self.models,
                "exports": self.exports, "seconds": self.seconds}


def _calibration_entry() -> Callable | None:
    """calibration's entry point ``calibrate`` if that package provides one."""
    if importlib.util.find_spec("calibration") is None:
        return None
    try:
        import calibration
    except ImportError:  # pragma: no cover - a broken peer package
        return None
    return getattr(calibration, "calibrate", None)


def plan(folder: str | os.PathLike, *, lp: str | os.PathLike | None, models: Sequence[str],
         exports: Sequence[str], spheres: bool | None = None) -> list[Step]:
    """The steps :func:`build` will take, each with its reason."""
    steps = []
    has_lp = lp is not None or any(Path(folder).glob("*.lp")) or (
        Path(folder) / "calibration.json").is_file()
    cal = _calibration_entry()
    if spheres is False or (spheres is None and has_lp):
        steps.append(Step("calibrate", False, "light directions given by "
                          + (str(lp) if lp else "the folder's .lp file")))
    elif cal is None:
        steps.append(Step("calibrate", False, "calibration package not available; "
                          "give --lp with the light directions"))
    else:
        steps.append(Step("calibrate", True, "no .lp given: find the spheres and measure "
                          "the lights"))
    for m in models:
        parse_model(m)
        steps.append(Step(f"fit {m}", True, "requested with --model"))
    for m in models:
        for e in exports:
            ok, why = exportable(m, e)
            steps.append(Step(f"export {m} {e}", ok, why))
    return steps


def exportable(model: str, fmt: str) -> tuple[bool, str]:
    """Whether model name ``model`` can be exported as ``fmt``, and why (not)."""
    kind, terms = parse_model(model)
    if fmt not in EXPORT_FORMATS:
        raise InputError(f"unknown export format {fmt!r}; choose from {', '.join(EXPORT_FORMATS)}")
    if fmt in ("normals", "albedo"):
        return True, "maps from the model"
    if kind == "normals":
        return False, f"a normals model has no {fmt} form; use --export normals,albedo"
    if fmt == "ptm" and kind not in ("ptm", "lptm"):
        return False, f".ptm holds PTM models only, not {model}"
    if fmt == "rti" and kind != "hsh":
        return False, f".rti holds HSH models only, not {model}"
    if fmt in ("rti", "web", "dzi") and kind == "hsh" and terms == 16:
        return False, "viewers evaluate 9 HSH terms; hsh4 (16 terms) stays in the model folder"
    return True, "requested with --export"


def export_model(model: Model, fmt: str, out: Path, *, quality: int = 95) -> list[str]:
    """Write ``model`` as ``fmt`` under ``out`` (a folder); returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    if fmt == "web":
        from rtiacq.export.web import write_web
        return [str(write_web(out / "web", model, quality=quality))]
    if fmt == "dzi":
        from rtiacq.export.web import write_web
        return [str(write_web(out / "dzi", model, quality=quality, tiled=True))]
    if fmt == "ptm":
        from rtiacq.export.ptm import write_ptm
        return [str(write_ptm(out / "model.ptm", model, quality=quality))]
    if fmt == "rti":
        from rtiacq.export.rti import write_rti
        return [str(write_rti(out / "model.rti", model))]
    from rtiacq.export import maps
    if fmt == "normals":
        return [str(maps.write_normal_map(out / "normals.png", maps.model_normals(model)))]
    alb, space = maps.model_albedo(model)
    return [str(maps.write_albedo(out / "albedo.png", alb, fit_space=space))]


def build(folder: str | os.PathLike, out: str | os.PathLike, *, models: Sequence[str],
          exports: Sequence[str] = ("web",), lp: str | os.PathLike | None = None,
          space: str = "auto", options: FitOptions | None = None,
          max_memory_mb: float = 2048.0, say: Callable[[str], None] = lambda s: None
          ) -> BuildResult:
    """``rtiacq build``: calibrate if needed, fit each model, export each format.

    Writes ``OUT/calibration/`` (when calibrating), ``OUT/models/<model>/`` and
    ``OUT/export/<model>/<format>``. ``say`` receives one line per planned step.
    """
    res = BuildResult(steps=plan(folder, lp=lp, models=models, exports=exports))
    for s in res.steps:
        say(f"{'run ' if s.run else 'skip'} {s.name}: {s.reason}")
    planned = {s.name: s.run for s in res.steps}
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    source, use_lp = Path(folder), lp
    if res.steps[0].run:
        t0 = time.perf_counter()
        cal = _calibration_entry()
        cal_out = outp / "calibration"
        cal(source, out=cal_out)
        source, use_lp = cal_out, None
        res.seconds["calibrate"] = time.perf_counter() - t0
    for m in models:
        t0 = time.perf_counter()
        mdir = outp / "models" / m
        model = fit_folder(source, m, mdir, lp=use_lp, space=space, options=options,
                           max_memory_mb=max_memory_mb)
        res.models[m] = str(mdir)
        res.seconds[f"fit {m}"] = time.perf_counter() - t0
        say(f"fit {m}: residual rms {model.residual_rms:.4f} -> {mdir}")
        for e in exports:
            if not planned[f"export {m} {e}"]:
                continue
            t0 = time.perf_counter()
            files = export_model(model, e, outp / "export" / m)
            res.exports.setdefault(m, []).extend(files)
            res.seconds[f"export {m} {e}"] = time.perf_counter() - t0
            say(f"export {m} {e}: {', '.join(files)}")
    return res
