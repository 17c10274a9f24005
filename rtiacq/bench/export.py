"""Export benchmark: what the 8-bit viewer formats cost in accuracy and time.

``python -m rtiacq.bench export [--data DIR] [--quick] [--json]``. On each SynthRTI item
(fit on ``Dome``, evaluate on ``Test``, 8-bit sRGB PSNR) every model is fitted once, exported
to each format it has (web JPEG planes as Relight writes them, web PNG planes, ``.ptm``,
``.rti``), read back with rtiacq's readers and relit as the viewer does; the table gives the
float model's PSNR, the exported model's, their difference, and the export and read times,
also as ratios to the time to decode the item's Dome frames (measured in the same run).
RBF rows: the folder model with its fixed width (``sigma``) and the web model as current
OpenLIME renders it (adaptive) and with the fixed width written for older viewers.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from rtiacq.bench import shared_data_dir
from rtiacq.bench._timing import peak_rss_mb, print_table

ITEMS = ("Single/Object1/material1", "Multi/Object1/material1", "Multi/Object2/material3",
         "Multi/Object3/material1")
MODELS = ("ptm", "lptm", "hsh3", "rbf", "bilinear")
FORMATS_OF = {"ptm": ("web", "web-png", "ptm"), "lptm": ("web", "ptm"),
              "hsh3": ("web", "web-png", "rti"), "rbf": ("web", "web-png"),
              "bilinear": ("web", "web-png")}


def _test_set(folder: Path) -> tuple[np.ndarray, list[np.ndarray]]:
    from rtiacq.core.imageio import read_float
    from rtiacq.core.lp import read_lp

    lp = read_lp(folder / "dirs.lp", check_names=False)
    return lp.directions, [read_float(folder / n, space="srgb") for n in lp.names]


def psnr_8bit(model, dirs: np.ndarray, photos: list[np.ndarray], *, rbf: str | None = None) -> float:
    """Mean PSNR (dB, peak 1) of 8-bit sRGB renders against the photographs."""
    from rtiacq.evaluate import psnr_db
    from rtiacq.relight import relight_image

    vals = []
    for d, ph in zip(dirs, photos, strict=True):
        r = np.rint(relight_image(model, d, rbf=rbf) * 255.0) / 255.0
        vals.append(psnr_db(r, ph))
    return float(np.mean(vals))


def _export(model, fmt: str, out: Path) -> Path:
    from rtiacq.export.writer import write_export

    if fmt == "web-png":
        return write_export(model, "web", out, planes_as="png")
    return write_export(model, fmt, out)


def run_item(item: str, data: Path, work: Path, models: tuple[str, ...]) -> list[dict]:
    from rtiacq.bench.decode import decode_seconds
    from rtiacq.core.inputs import find_input
    from rtiacq.export import read_model
    from rtiacq.pipeline import fit_folder

    dome, test = data / "synthrti" / item / "Dome", data / "synthrti" / item / "Test"
    t_dec = decode_seconds(find_input(dome).frame_paths, repeat=2)
    dirs, photos = _test_set(test)
    rows = []
    for name in models:
        t0 = time.perf_counter()
        model = fit_folder(dome, name, work / item / name)
        t_fit = time.perf_counter() - t0
        rules = ("fixed", "adaptive") if model.model == "rbf" else (None,)
        float_psnr = {r: psnr_8bit(model, dirs, photos, rbf=r) for r in rules}
        for r in rules:
            rows.append({"item": item, "model": name, "format": "folder", "render": r or "-",
                         "psnr_float": float_psnr[r], "psnr_export": float_psnr[r], "delta_db": 0.0,
                         "fit_s": t_fit, "export_s": 0.0, "read_s": 0.0,
                         "export_x_decode": 0.0})
        for fmt in FORMATS_OF[name]:
            suffix = {"ptm": ".ptm", "rti": ".rti"}.get(fmt, "")
            t0 = time.perf_counter()
            written = _export(model, fmt, work / item / f"{name}-{fmt}{suffix}")
            t_exp = time.perf_counter() - t0
            t0 = time.perf_counter()
            back = read_model(written)
            t_read = time.perf_counter() - t0
            for r in rules:
                # float reference: the folder model with the same interpolation rule
                p = psnr_8bit(back, dirs, photos, rbf=r)
                rows.append({"item": item, "model": name, "format": fmt, "render": r or "-",
                             "psnr_float": float_psnr[r], "psnr_export": p,
                             "delta_db": p - float_psnr[r], "fit_s": t_fit, "export_s": t_exp,
                             "read_s": t_read, "export_x_decode": t_exp / t_dec})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench export", description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=None, help="shared data folder (default ../shared/data)")
    ap.add_argument("--quick", action="store_true", help="one item, ptm and rbf only")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    data = Path(args.data) if args.data else shared_data_dir()
    if not (data / "synthrti").is_dir():
        print(f"rtiacq.bench export: SynthRTI not found under {data}")
        return 2
    items = ITEMS[:1] if args.quick else ITEMS
    models = ("ptm", "rbf") if args.quick else MODELS
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="rtiacq-bench-export-") as tmp:
        for item in items:
            rows += run_item(item, data, Path(tmp), models)
    multi = [r for r in rows if r["item"].startswith("Multi") and r["format"] == "web"]
    worst = min((r["delta_db"] for r in multi), default=float("nan"))
    summary = {"rows": rows, "worst_web_delta_db_multi": worst, "peak_rss_mb": peak_rss_mb()}
    if args.json:
        print(json.dumps(summary, indent=1))
        return 0
    print_table(rows, ["item", "model", "format", "render", "psnr_float", "psnr_export",
                       "delta_db", "export_s", "read_s", "export_x_decode"])
    print(f"\nworst web (JPEG planes) − float on the Multi items: {worst:+.2f} dB "
          f"(target ≥ −0.5 dB); peak RSS {peak_rss_mb():.0f} MiB")
    return 0
