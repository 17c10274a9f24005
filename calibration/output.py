"""Writing a calibration to disk exactly as INTERFACES.md §3: ``calibration.json``,
``lights.lp``, ``lightfield.npz`` and ``report/`` — all into a temporary sibling folder that
is renamed into place, so a failure leaves no partial output."""

from __future__ import annotations

import datetime as _dt
import hashlib
import os
from pathlib import Path

import numpy as np

from calibration.entry import CalibrationResult
from rtiacq import __version__
from rtiacq.core.atomic import atomic_dir
from rtiacq.core.jsonio import write_json
from rtiacq.core.lightfield import write_lightfield
from rtiacq.core.lp import write_lp


def _sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _vec(v) -> list[float] | None:
    a = np.asarray(v, dtype=np.float64)
    return None if not np.all(np.isfinite(a)) else [round(float(x), 6) for x in a]


def _num(x: float, nd: int = 4) -> float | None:
    return None if x is None or not np.isfinite(x) else round(float(x), nd)


def _relative_to(path: str, out_dir: Path) -> str:
    """``path`` relative to the output folder when it can be (the folder stays movable with
    its input), else absolute."""
    p = Path(path).resolve()
    try:
        return os.path.relpath(p, Path(out_dir).resolve())
    except ValueError:
        return str(p)


def _relative_dark(intensity: dict, out_dir: Path) -> dict:
    doc = dict(intensity)
    if doc.get("dark_frame_path"):
        doc["dark_frame_path"] = _relative_to(doc["dark_frame_path"], out_dir)
    return doc


def calibration_document(res: CalibrationResult, out_dir: Path, *, input_folder: str,
                         lp_path: str | None = None) -> dict:
    """The ``calibration.json`` document (INTERFACES.md §3)."""
    rel = _relative_to(input_folder, out_dir)
    frames = [{"name": n, "sha256": _sha256(p), "size_px": list(res.size_px)}
              for n, p in zip(res.frames, res.frame_paths, strict=True)]
    spheres = [{"id": s.id, "center_px": [round(s.center_px[0], 4), round(s.center_px[1], 4)],
                "radius_px": round(s.radius_px, 4), "kind": s.kind,
                "fit_rms_px": _num(s.fit_rms_px), "source": s.source, "rim": s.rim}
               for s in res.spheres]
    highlights = []
    for k, hl in enumerate(res.highlights):
        for h in hl:
            highlights.append({
                "sphere": res.spheres[k].id, "frame": res.frames[h.frame],
                "position_px": None if h.position_px is None else
                [round(h.position_px[0], 4), round(h.position_px[1], 4)],
                "saturated": h.saturated, "in_shadow": h.in_shadow,
                "direction": _vec(res.sphere_directions[k, h.frame]),
                "uncertainty_deg": _num(res.sphere_uncertainty_deg[k, h.frame])})
    lights = [{"frame": res.frames[i], "direction": _vec(res.lights.directions[i]),
               "uncertainty_deg": _num(res.lights.uncertainty_deg[i]),
               "spheres_used": res.lights.spheres_used[i], "flags": res.light_flags[i],
               "sphere_residual_deg": {str(s.id): _num(res.lights.residual_deg[k, i])
                                       for k, s in enumerate(res.spheres)}}
              for i in range(len(res.frames))]
    positions = None
    if res.positions is not None:
        positions = []
        for i in range(len(res.frames)):
            p = res.positions.positions_px[i]
            entry = {"frame": res.frames[i]}
            if res.mm_per_px:
                entry["position_mm"] = _vec(p * res.mm_per_px)
            else:
                entry["position_px"] = _vec(p)
            entry["residual_deg"] = _num(res.positions.residual_deg[i])
            entry["conditioning"] = _num(res.positions.conditioning[i], 3)
            positions.append(entry)
    return {
        "format_version": "1.0",
        "rtiacq_version": __version__,
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "input": {"folder": rel,
                  "frames": frames, "lp": lp_path},
        "spheres": spheres,
        "rejected_candidates": [{"center_px": list(r.center_px), "radius_px": r.radius_px,
                                 "reason": r.reason} for r in res.rejected],
        "highlights": highlights,
        "lights": lights,
        "positions": positions,
        "light_model": {"chosen": res.model.chosen, "reason": res.model.reason,
                        "disagreement_deg": _num(res.model.disagreement_deg)
                        if res.model.disagreement_deg is not None else None},
        "alignment": res.alignment,
        "intensity": _relative_dark(res.intensity, out_dir),
        "stack": {"written": False, "folder": "frames", "space": "linear", "corrections": []},
        "no_light": res.no_light,
        "least_certain_frames": res.disagreement,
        "steps": [{"name": s.name, "done": s.done, "reason": s.reason,
                   "seconds": round(s.seconds, 3)} for s in res.steps],
        "notes": res.notes,
    }


def write_calibration(res: CalibrationResult, out_dir: str | os.PathLike, *,
                      input_folder: str, lp_path: str | None = None,
                      report: bool = True, stack_writer=None) -> Path:
    """Write every output of INTERFACES.md §3 into ``out_dir`` atomically.

    ``stack_writer``: optional ``folder -> stack document`` that writes the corrected frames
    (``--write-stack``) into ``OUT/frames``. Returns the final folder. An existing folder is
    replaced only when the new one is complete.
    """
    out = Path(out_dir)
    with atomic_dir(out) as tmp:
        tmp = Path(tmp)
        lit = [i for i in range(len(res.frames)) if np.all(np.isfinite(res.lp_directions[i]))]
        write_lp(tmp / "lights.lp", [res.frames[i] for i in lit], res.lp_directions[lit])
        write_lightfield(tmp / "lightfield.npz", res.lightfield)
        doc = calibration_document(res, out, input_folder=input_folder, lp_path=lp_path)
        if report:
            from calibration.report import write_report

            write_report(res, tmp / "report")
        if stack_writer is not None:
            doc["stack"] = stack_writer(tmp / "frames")
        write_json(tmp / "calibration.json", doc)
    return out
