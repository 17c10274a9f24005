"""Held-out accuracy on SynthRTI: fit on ``Dome`` (49 lights), relight at the 20 ``Test``
lights, 8-bit sRGB PSNR and SSIM per model per item (CALIBRATION.md §6.1); photometric-stereo
normals of each method against ``Dome/normals.png``.

RBF is shown three ways: the web export rendered as current OpenLIME does (adaptive width,
through rtiacq.export), the float model with the adaptive width, and the float model with the
fixed width chosen from the light density (the default); beside them a sweep of fixed widths
(for information only: nothing is chosen on the Test lights).

Run ``python -m rtiacq.bench synthrti [--data ../shared/data] [--quick]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from rtiacq.bench import shared_data_dir
from rtiacq.bench._timing import print_table

ITEMS = ["Single/Object1/material1", "Multi/Object1/material1", "Multi/Object2/material3",
         "Multi/Object3/material1"]
MODELS = ["ptm", "lptm", "hsh2", "hsh3", "hsh4", "bilinear", "rbf"]
SWEEP = [0.15, 0.2, 0.25, 0.3, 0.4, 0.5]


def _score(model, photos, lights, names, rbf=None):
    from rtiacq.evaluate import evaluate_model
    ev = evaluate_model(model, photos, lights, names, rbf=rbf)
    return ev.mean_psnr_db, ev.mean_ssim


def run_item(root: Path, *, sweep: list[float], tmp: Path) -> tuple[list[dict], list[dict]]:
    """Rows (model, psnr, ssim, seconds) and normals rows for one item."""
    from dataclasses import replace

    from rtiacq.core.geometry import angle_between_deg
    from rtiacq.export import read_model
    from rtiacq.export.maps import read_normal_map
    from rtiacq.export.web import write_web
    from rtiacq.fit.fitting import fit_model
    from rtiacq.fit.normals import fit_normals
    from rtiacq.pipeline import open_stack

    dome, dl = open_stack(root / "Dome")
    test, tl = open_stack(root / "Test")
    photos = [test.frame(i, space="srgb") for i in range(test.n_frames)]
    rows = []
    with dome, test:
        for name in MODELS:
            t0 = time.perf_counter()
            m = fit_model(dome, dl, name)
            sec = time.perf_counter() - t0
            if name == "rbf":
                p, s = _score(m, photos, tl.directions, test.names, rbf="fixed")
                rows.append({"model": f"rbf fixed σ={m.params['sigma']:.3f} (density)",
                             "key": "rbf", "psnr_db": p, "ssim": s, "fit_s": sec})
                p, s = _score(m, photos, tl.directions, test.names, rbf="adaptive")
                rows.append({"model": "rbf adaptive (float)", "key": "rbf-adaptive",
                             "psnr_db": p, "ssim": s, "fit_s": sec})
                info = write_web(tmp / "web-rbf", m)
                web = read_model(info)
                p, s = _score(web, photos, tl.directions, test.names)
                rows.append({"model": "rbf web export (OpenLIME adaptive)", "key": "rbf-web",
                             "psnr_db": p, "ssim": s, "fit_s": sec})
                for sg in sweep:
                    ms = replace(m, params={**m.params, "sigma": sg})
                    p, s = _score(ms, photos, tl.directions, test.names, rbf="fixed")
                    rows.append({"model": f"  sweep fixed σ={sg:g}", "key": f"sweep{sg:g}",
                                 "psnr_db": p, "ssim": s, "fit_s": ""})
            else:
                p, s = _score(m, photos, tl.directions, test.names)
                rows.append({"model": name, "key": name, "psnr_db": p, "ssim": s,
                             "fit_s": sec})
        truth = read_normal_map(root / "Dome" / "normals.png").astype(np.float64)
        nrows = []
        for robust in ("none", "trim", "mu-sigma"):
            t0 = time.perf_counter()
            m = fit_normals(dome, dl, robust=robust)
            ang = angle_between_deg(m.normals, truth)
            nrows.append({"method": robust, "mean_deg": float(ang.mean()),
                          "median_deg": float(np.median(ang)),
                          "seconds": time.perf_counter() - t0})
    return rows, nrows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench synthrti", description=__doc__)
    ap.add_argument("--data", type=Path, default=shared_data_dir())
    ap.add_argument("--quick", action="store_true", help="one item, no σ sweep")
    args = ap.parse_args(argv)
    base = args.data / "synthrti"
    if not base.is_dir():
        print(f"synthrti data not found at {base}")
        return 2
    items = ITEMS[:2] if args.quick else ITEMS
    table: dict[str, dict[str, dict]] = {}
    normals: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as td:
        for item in items:
            rows, nrows = run_item(base / item, sweep=[] if args.quick else SWEEP,
                                   tmp=Path(td))
            table[item] = {r["key"]: r for r in rows}
            normals[item] = nrows
            print(f"\n== {item} (fit on Dome 49, test on Test 20; 8-bit sRGB; fit space srgb)")
            print_table(rows, ["model", "psnr_db", "ssim", "fit_s"])
    multi = [i for i in items if i.startswith("Multi/")]
    keys = list(next(iter(table.values())).keys())
    print("\n== PSNR (dB) / SSIM per model per item")
    summary = []
    for k in keys:
        row = {"model": k}
        for i in items:
            r = table[i][k]
            row[i.replace("/material", "/m")] = f"{r['psnr_db']:.2f} / {r['ssim']:.4f}"
        if multi:
            row["multi mean PSNR"] = float(np.mean([table[i][k]["psnr_db"] for i in multi]))
        summary.append(row)
    print_table(summary, ["model"] + [i.replace("/material", "/m") for i in items]
                + (["multi mean PSNR"] if multi else []))
    if multi:
        hsh_beats = all(table[i]["hsh3"]["psnr_db"] > table[i]["ptm"]["psnr_db"] for i in multi)
        mean = {k: np.mean([table[i][k]["psnr_db"] for i in multi])
                for k in ("hsh3", "rbf", "rbf-adaptive", "rbf-web")}
        print(f"\nHSH3 beats PTM on every multi-material item: {'yes' if hsh_beats else 'NO'}")
        for k in ("rbf", "rbf-adaptive", "rbf-web"):
            verdict = "yes" if mean[k] > mean["hsh3"] else "NO"
            print(f"{k} beats HSH3 on the multi-material mean: {verdict} "
                  f"({mean[k]:.2f} vs {mean['hsh3']:.2f} dB)")
    print("\n== Normals against Dome/normals.png (mean / median angular error, degrees)")
    nsum = []
    for i in items:
        row = {"item": i}
        for r in normals[i]:
            row[r["method"]] = f"{r['mean_deg']:.2f} / {r['median_deg']:.2f}"
        nsum.append(row)
    print_table(nsum, ["item", "none", "trim", "mu-sigma"])
    return 0
