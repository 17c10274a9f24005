"""Benchmark of the drift measurement: its cost against decoding the same frames.

``python -m rtiacq.bench align [--folder DIR] [--window PX] [--frames N]``. Default folder:
``../shared/data/simplertidome/coin_two_spheres`` (41 JPEGs of 4608×2592). Decoding is
timed frame by frame; the estimator's ``add`` (run on each decoded frame, as calibration
streams them) and ``solve`` are timed apart and reported as ratios to the decode time, in the
same run. Also prints the largest measured drift (on a rigid dome it should be near 0: what
it shows there is the light-dependent matching bias).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from rtiacq.bench import shared_data_dir
from rtiacq.bench._timing import peak_rss_mb, print_table

_DEFAULT = shared_data_dir() / "simplertidome" / "coin_two_spheres"


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench align")
    ap.add_argument("--folder", type=Path, default=_DEFAULT)
    ap.add_argument("--window", type=int, default=192, help="working window side, px")
    ap.add_argument("--frames", type=int, default=0, help="use only the first N frames")
    ap.add_argument("--lights", type=Path, default=None,
                    help="also time the refinement with these lights (.lp or a web info.json)")
    args = ap.parse_args(argv)
    from calibration.align import DriftEstimator
    from rtiacq.core.imageio import read_image
    from rtiacq.core.inputs import find_input

    files = list(find_input(args.folder).frame_paths)  # the frames (INTERFACES.md §1)
    if args.frames:
        files = files[:args.frames]
    if not files:
        print(f"no frames in {args.folder}")
        return 2
    t_dec = t_add = 0.0
    est = None
    for f in files:
        t0 = time.perf_counter()
        px = read_image(f).pixels
        t1 = time.perf_counter()
        if est is None:
            est = DriftEstimator((px.shape[1], px.shape[0]), window_px=args.window)
        est.add(px)
        t_dec += t1 - t0
        t_add += time.perf_counter() - t1
    t0 = time.perf_counter()
    res = est.solve()
    t_solve = time.perf_counter() - t0
    t_lights = None
    if args.lights is not None:
        dirs = _read_lights(args.lights)[:len(files)]
        t0 = time.perf_counter()
        res_l = est.solve(directions=dirs)
        t_lights = time.perf_counter() - t0
    size = f"{est.size_px[0]}x{est.size_px[1]}"
    rows = [
        {"step": "decode", "seconds": t_dec, "ratio": 1.0},
        {"step": "drift add", "seconds": t_add, "ratio": t_add / t_dec},
        {"step": "drift solve", "seconds": t_solve, "ratio": t_solve / t_dec},
        {"step": "drift total", "seconds": t_add + t_solve, "ratio": (t_add + t_solve) / t_dec},
    ]
    if t_lights is not None:
        rows.append({"step": "solve with lights", "seconds": t_lights, "ratio": t_lights / t_dec})
    print(f"{len(files)} frames of {size}, window {args.window} px, {len(res.pairs)} pairs")
    print_table(rows, ["step", "seconds", "ratio"])
    mag = np.linalg.norm(res.shifts_px, axis=1)
    print(f"largest measured drift {mag.max():.2f} px (frame {int(mag.argmax()) + 1}); "
          f"peak RSS {peak_rss_mb():.0f} MiB")
    if t_lights is not None:
        mag = np.linalg.norm(res_l.shifts_px, axis=1)
        print(f"with lights: largest measured drift {mag.max():.2f} px "
              f"(frame {int(mag.argmax()) + 1})")
    return 0


def _read_lights(path: Path) -> np.ndarray:
    """(N, 3) directions from an ``.lp`` or a web viewer's ``info.json`` (``lights``)."""
    if path.suffix.lower() == ".json":
        import json

        flat = np.asarray(json.loads(path.read_text())["lights"], np.float64)
        return flat.reshape(-1, 3)
    from rtiacq.core.lp import read_lp

    return read_lp(path).directions
