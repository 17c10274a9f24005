"""Leave-one-out PSNR/SSIM on every RealRTI item (CALIBRATION.md §6.2).

For each item, K frames evenly spread over the stack are left out in turn (default 8; ``--all``
for every frame): the model is fitted on the others (sRGB fit space) and relit at the left-out
light, scored in 8-bit sRGB against the photo.

Run ``python -m rtiacq.bench realrti [--data ../shared/data] [--frames K | --all]``.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from rtiacq.bench import shared_data_dir
from rtiacq.bench._timing import print_table

MODELS = ["ptm", "hsh2", "hsh3", "rbf", "bilinear"]


def main(argv: list[str] | None = None) -> int:
    from rtiacq.core.errors import RtiacqError, RtiacqWarning
    from rtiacq.leave_one_out import leave_one_out
    from rtiacq.pipeline import open_stack

    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench realrti", description=__doc__)
    ap.add_argument("--data", type=Path, default=shared_data_dir())
    ap.add_argument("--frames", type=int, default=8, help="left-out frames per item")
    ap.add_argument("--all", action="store_true", help="leave out every frame")
    ap.add_argument("--models", default=",".join(MODELS))
    ap.add_argument("--items", default="", help="comma-separated item numbers (default all)")
    args = ap.parse_args(argv)
    base = args.data / "realrti"
    if not base.is_dir():
        print(f"realrti data not found at {base}")
        return 2
    models = [m for m in args.models.split(",") if m]
    items = ([f"item{i}" for i in args.items.split(",")] if args.items
             else sorted((p.name for p in base.iterdir() if p.is_dir()),
                         key=lambda s: int(s[4:])))
    k = None if args.all else args.frames
    rows = []
    t_all = time.perf_counter()
    for item in items:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RtiacqWarning)
            mlic, lights = open_stack(base / item)
        row = {"item": item, "frames": mlic.n_frames,
               "size": f"{mlic.size_px[0]}x{mlic.size_px[1]}"}
        with mlic:
            for m in models:
                t0 = time.perf_counter()
                try:
                    ev = leave_one_out(mlic, lights, m, frames=k, names=mlic.names)
                    row[m] = f"{ev.mean_psnr_db:.2f} / {ev.mean_ssim:.3f}"
                    row[f"_{m}"] = ev.mean_psnr_db
                except RtiacqError as exc:
                    row[m] = f"refused: {exc}"[:40]
                row[f"{m} s"] = time.perf_counter() - t0
        rows.append(row)
        print(f"{item}: " + ", ".join(f"{m} {row[m]}" for m in models), flush=True)
    print(f"\n== RealRTI leave-one-out, {'all' if k is None else k} frames per item, "
          "PSNR dB / SSIM, 8-bit sRGB, fit space srgb, whole image")
    mean = {"item": "mean", "frames": "", "size": ""}
    for m in models:
        vals = [r[f"_{m}"] for r in rows if f"_{m}" in r]
        mean[m] = f"{np.mean(vals):.2f}" if vals else ""
    print_table(rows + [mean], ["item", "frames", "size"] + models)
    print(f"total {time.perf_counter() - t_all:.0f} s")
    return 0
