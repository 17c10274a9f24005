"""Benchmark: calibration time against decode-only time on the same frames, same run.

``python -m rtiacq.bench calibrate [FOLDER] [--align auto|off] [--memory-budget-mb MB]``: by
default the 41 frames of 4608×2592 in ``../shared/data/simplertidome/coin_two_spheres``.
Reports the decode-only time (``rtiacq.bench.decode.decode_seconds``: to RGB, the target's
baseline; and to luma alone, as calibration decodes a JPEG), the calibration time (its own
decoding included, outputs written to a temporary folder), their ratios, the peak RSS
of the process and the peak of its anonymous memory during calibration (RSS less the file
pages: with ``--memory-budget-mb 0`` the full-resolution gray is memory-mapped and leaves it).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from rtiacq.bench import shared_data_dir
from rtiacq.bench._timing import AnonPeak, peak_rss_mb, print_table


def _default_folder() -> Path | None:
    cand = shared_data_dir() / "simplertidome" / "coin_two_spheres"
    return cand if cand.is_dir() else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench calibrate",
                                 description="Calibration time as a ratio to decode time.")
    ap.add_argument("folder", nargs="?", help="input folder (default: simplertidome coin)")
    ap.add_argument("--align", default="auto", choices=["auto", "off"])
    ap.add_argument("--repeat", type=int, default=1, help="decode runs; the best is kept")
    ap.add_argument("--memory-budget-mb", type=float, default=None, metavar="MB",
                    help="calibration's memory budget for the full-resolution gray (default "
                    "half the memory available, ≤ 4 GiB); 0 memory-maps it")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--loo", action="store_true",
                    help="also score leave-one-out HSH3 relighting (frames downscaled 4×, 6 "
                    "held-out frames, 8-bit sRGB PSNR) with rtiacq's lights and with the "
                    "peer's (output/info.json or .relight)")
    args = ap.parse_args(argv)
    folder = Path(args.folder) if args.folder else _default_folder()
    if folder is None or not folder.is_dir():
        print("no input folder (pass one, or set RTIACQ_SHARED_DATA)")
        return 2
    from calibration.entry import CalibrationOptions, calibrate
    from rtiacq.bench.decode import decode_seconds
    from rtiacq.core.inputs import find_input

    found = find_input(folder)
    t_dec = decode_seconds(found.frame_paths, repeat=args.repeat)
    t_luma = decode_seconds(found.frame_paths, repeat=args.repeat, luma=True)
    with tempfile.TemporaryDirectory() as tmp:
        opts = CalibrationOptions(align=args.align, memory_budget_mb=args.memory_budget_mb)
        with AnonPeak() as anon:
            t0 = time.perf_counter()
            res = calibrate(folder, opts, out=Path(tmp) / "cal")
            t_cal = time.perf_counter() - t0
    steps = {s.name: round(s.seconds, 2) for s in res.steps if s.seconds >= 0.01}
    if args.loo:
        _loo(found, res)
    row = {"folder": folder.name, "frames": len(res.frames),
           "size": f"{res.size_px[0]}x{res.size_px[1]}", "spheres": len(res.spheres),
           "decode_s": t_dec, "luma_s": t_luma, "calibrate_s": t_cal,
           "ratio": t_cal / t_dec, "ratio_luma": t_cal / t_luma,
           "peak_rss_mb": peak_rss_mb(), "peak_anon_mb": anon.peak_mb,
           "model": res.model.chosen}
    if args.json:
        print(json.dumps({**row, "steps_s": steps}))
    else:
        print_table([row], list(row))
        print("steps (s): " + ", ".join(f"{k} {v}" for k, v in steps.items()))
        print(f"target: ratio ≤ 2.0 and peak RSS < 2048 MB → "
              f"{'PASS' if row['ratio'] <= 2.0 and row['peak_rss_mb'] < 2048 else 'FAIL'}")
    return 0


def _peer_lights(folder: Path):
    import numpy as np

    info = folder / "output" / "info.json"
    rel = folder / ".relight"
    if rel.is_file():
        from rtiacq.core.relight_project import read_relight_project

        return "relight", read_relight_project(rel).directions()
    if info.is_file():
        return "info.json", np.array(json.loads(info.read_text())["lights"]).reshape(-1, 3)
    return None, None


def _loo(found, res, *, reduce: int = 4, frames: int = 6) -> None:
    rows = loo_rows(found, res, reduce=reduce, frames=frames)
    if not rows:
        print("leave-one-out: no peer lights next to the frames")
        return
    print_table(rows, ["lights", "mean_psnr_db", "mean_ssim", "frames"])


def loo_rows(found, res, *, reduce: int = 4, frames: int = 6) -> list[dict]:
    """Leave-one-out HSH3 with rtiacq's fused lights and with the peer's lights.

    Returns one row per light set: ``lights``, ``mean_psnr_db`` (8-bit sRGB, whole frame),
    ``mean_ssim`` and the per-frame scores; empty when no peer lights are found.
    """
    import cv2
    import numpy as np

    from rtiacq.core.imageio import read_image
    from rtiacq.core.mlic import MLIC
    from rtiacq.fit.lights import FitLights
    from rtiacq.leave_one_out import leave_one_out

    label, peer = _peer_lights(Path(found.folder))
    if peer is None:
        return []
    px = []
    for p in found.frame_paths:
        a = read_image(p).pixels
        px.append(cv2.resize(a, (a.shape[1] // reduce, a.shape[0] // reduce),
                             interpolation=cv2.INTER_AREA))
    ours = np.asarray(res.lights.directions, dtype=np.float64)
    ok = np.all(np.isfinite(ours), axis=1)
    ours[~ok] = peer[~ok]  # frames without a light: the peer's, so both sets are complete
    stack = MLIC.from_arrays(np.stack(px), None, encoding="srgb", names=res.frames)
    rows = []
    for name, dirs in (("rtiacq", ours), (label, peer)):
        ev = leave_one_out(stack, FitLights(dirs), "hsh3", frames=frames, names=res.frames)
        rows.append({"lights": name, "mean_psnr_db": ev.mean_psnr_db,
                     "mean_ssim": ev.mean_ssim,
                     "frames": " ".join(f"{s.name}:{s.psnr_db:.2f}" for s in ev.images)})
    return rows
