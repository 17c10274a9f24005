"""One entry point for every export format (used by ``rtiacq export`` and the pipeline)."""

from __future__ import annotations

from pathlib import Path

from rtiacq.core.errors import ExportError
from rtiacq.fit.base import Model

FORMATS = ("ptm", "rti", "web", "dzi", "normals", "albedo")


def write_export(model: Model, fmt: str, out: str | Path, *, quality: int = 95,
                 planes_as: str = "jpg", range_quantile: float = 0.995, ptm_jpeg: bool = False,
                 bits: int = 8, normals: bool = False) -> Path:
    """Write ``model`` as ``fmt`` (one of :data:`FORMATS`) at ``out``; returns what was written
    (the web/dzi folder, or the file). Refusals are :class:`ExportError` with the reason."""
    out = Path(out)
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; choose one of {', '.join(FORMATS)}")
    if fmt in ("web", "dzi"):
        from rtiacq.export.web import write_web
        return write_web(out, model, quality=quality, plane_format=planes_as,
                         tiled=fmt == "dzi", range_quantile=range_quantile,
                         normals=normals).parent
    if fmt == "ptm":
        from rtiacq.export.ptm import write_ptm
        return write_ptm(out, model, jpeg=ptm_jpeg, quality=quality)
    if fmt == "rti":
        from rtiacq.export.rti import write_rti
        return write_rti(out, model)
    from rtiacq.export import maps
    if fmt == "normals":
        return maps.write_normal_map(out, maps.model_normals(model), bits=bits)
    alb, space = maps.model_albedo(model)
    return maps.write_albedo(out, alb, fit_space=space, quality=quality)
