"""Benchmark of registration: translation against one similarity per frame, time and error.

``python -m rtiacq.bench registration [--size PX] [--roll DEG]``: renders the stone scene
(49 lights, two spheres of a quarter of the frame, 16-bit PNG), rolls every frame after the
first by up to ±``--roll``° (scale ±0.2 %, shift ±3 px) about the frame centre, and
calibrates it with ``--align translation`` and ``--align auto`` (which registers the
similarity). Reports each run's time as a ratio to decoding the frames (same run), the
maps' error at the frame corners and the light error against the truth.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from rtiacq.bench._timing import print_table


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench registration",
                                 description="Registration: time against error.")
    ap.add_argument("--size", type=int, default=512, help="frame side, px (default 512)")
    ap.add_argument("--roll", type=float, default=0.15, help="largest roll, degrees")
    args = ap.parse_args(argv)
    from calibration.entry import CalibrationOptions, calibrate
    from rtiacq.bench.decode import decode_seconds
    from rtiacq.core.geometry import angle_between_deg
    from rtiacq.core.inputs import find_input
    from simulators.scene import SceneConfig, simulate
    from simulators.scene.camera_motion import move_camera, registration_error_px

    with tempfile.TemporaryDirectory() as tmp:
        sim = Path(tmp) / "sim"
        truth = simulate(SceneConfig(size_px=(args.size, args.size), lights="49", spheres=2,
                                     sphere_diameter_px=args.size * 120 / 512,
                                     format="png16"), sim)
        shots = Path(tmp) / "rolled"
        maps = move_camera(sim / "frames", shots, roll_deg=args.roll,
                           scale_pct=0.2 if args.roll > 0 else 0.0, shift_px=3.0)
        t_dec = decode_seconds(find_input(shots).frame_paths)
        true = np.array([led["direction"] for led in truth["lights"]["leds"]])
        k = args.size - 1.0
        corners = [[0.0, 0.0], [k, 0.0], [0.0, k], [k, k]]
        rows = []
        for align in ("translation", "auto"):
            t0 = time.perf_counter()
            res = calibrate(shots, CalibrationOptions(align=align))
            sec = time.perf_counter() - t0
            warps = np.array(res.alignment["warps"] or np.tile(np.eye(2, 3), (len(maps), 1, 1)))
            err = registration_error_px(warps, maps, corners)
            light = angle_between_deg(res.lights.directions, true)
            rows.append({"align": align, "model": res.alignment["model"], "seconds": sec,
                         "ratio": sec / t_dec, "corner_mean_px": float(err.mean()),
                         "corner_max_px": float(err.max()), "light_mean_deg": float(light.mean()),
                         "light_max_deg": float(light.max())})
    print(f"{len(maps)} frames of {args.size}x{args.size}, rolls up to ±{args.roll:g}°; "
          f"decode {t_dec:.2f} s")
    print_table(rows, list(rows[0]))
    return 0
