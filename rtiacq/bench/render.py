"""Render benchmark: ``python -m rtiacq.bench render [--size 1024] [--lights 49] [--quick]``.

Renders the issue's scene (49 frames of 1024×1024, 4 spheres, noise and shadows, default
materials) with ``simulators.scene`` and reports seconds per frame-megapixel for the
rendering alone and for the whole ``simulate`` (render + encode + write + truth), each also
as a ratio to decoding the written frames (``rtiacq.bench.decode.decode_seconds``) measured
in the same run, since the machine is shared. CPU seconds (all threads of this process) are
given beside wall seconds: on a loaded machine they show what the work itself costs.
The error column is the largest distance between a rendered highlight's centroid (noisy
frames) and the truth's ``highlights_px``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from rtiacq.bench._timing import peak_rss_mb, print_table


def highlight_centroid(img: np.ndarray, guess_uv, *, half: int = 7) -> tuple[float, float]:
    """Intensity-weighted centroid (u, v) px of the pixels above a threshold over the dark
    sphere, in the (2·half + 1)² window around ``guess_uv`` of ``img`` (H, W, 3).

    The threshold is the window's median (the sphere body) plus 2 % of the peak above it.
    The scene tests measure the rendered highlights with it too.
    """
    u0, v0 = int(round(guess_uv[0])) - half, int(round(guess_uv[1])) - half
    win = img[v0:v0 + 2 * half + 1, u0:u0 + 2 * half + 1].mean(axis=2).astype(np.float64)
    bg = np.median(win)
    thr = bg + 0.02 * (win.max() - bg)
    wgt = np.where(win > thr, win - thr, 0.0)
    vv, uu = np.mgrid[0:win.shape[0], 0:win.shape[1]]
    return u0 + float((wgt * uu).sum() / wgt.sum()), v0 + float((wgt * vv).sum() / wgt.sum())


class _Clock:
    """Wall and CPU seconds; can be paused (``with clock.paused():``) and resumed."""

    def __init__(self):
        self.wall = self.cpu = 0.0

    def __enter__(self):
        self.w, self.c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall += time.perf_counter() - self.w
        self.cpu += time.process_time() - self.c

    @contextmanager
    def paused(self) -> Iterator[None]:
        self.__exit__()
        try:
            yield
        finally:
            self.__enter__()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench render",
                                 description="Time the scene renderer (s per frame-megapixel).")
    ap.add_argument("--size", type=int, default=1024, help="frame side in px (default 1024)")
    ap.add_argument("--lights", default="49", help="49 (ring) or N (default 49)")
    ap.add_argument("--spheres", type=int, default=4)
    ap.add_argument("--near", type=float, default=None, help="near lights (field widths)")
    ap.add_argument("--quick", action="store_true", help="512 px, 12 lights")
    ap.add_argument("--out", default=None, help="keep the simulated folder here")
    ap.add_argument("--json", action="store_true", help="one JSON object per row")
    args = ap.parse_args(argv)

    from rtiacq.bench.decode import decode_seconds
    from simulators.scene import SceneConfig, build_scene, simulate
    from simulators.scene.render import render_frame_with_mask
    from simulators.scene.truth import frame_names, sphere_truth
    from simulators.scene.writer import encode_frame

    size, lights = (512, "12") if args.quick else (args.size, args.lights)
    cfg = SceneConfig(size_px=(size, size), lights=lights,
                      spheres=args.spheres, sphere_diameter_px=150 * size / 1024,
                      near_radius=args.near, noise=True, shadows=True)
    tb = _Clock()
    with tb:
        scene = build_scene(cfg)
    n = scene.n_frames
    fmp = n * size * size / 1e6
    truth = sphere_truth(scene)
    worst = 0.0
    tr = _Clock()
    with tr:
        for i in range(n):
            img, _ = render_frame_with_mask(scene, i)
            encode_frame(img, "jpg")
            with tr.paused():   # the error measurement is not timed
                for s in truth:
                    want = s["highlights_px"][i]
                    got = highlight_centroid(img, want)
                    worst = max(worst, float(np.hypot(got[0] - want[0], got[1] - want[1])))
    tmp = tempfile.TemporaryDirectory(prefix="rtiacq-bench-render-")
    out = Path(args.out) if args.out else Path(tmp.name) / "sim"
    ts = _Clock()
    with ts:
        simulate(cfg, out)
    paths = [out / "frames" / name for name in frame_names(n, cfg.extension)]
    dec = decode_seconds(paths, repeat=2)
    rows = [
        {"what": "decode written frames (baseline)", "frames": n, "size": f"{size}x{size}",
         "seconds": dec, "cpu_s": float("nan"), "s_per_fmp": dec / fmp, "ratio": 1.0},
        {"what": "build_scene (geometry, once)", "frames": n, "size": f"{size}x{size}",
         "seconds": tb.wall, "cpu_s": tb.cpu, "s_per_fmp": tb.wall / fmp, "ratio": tb.wall / dec},
        {"what": "render + encode (per frame)", "frames": n, "size": f"{size}x{size}",
         "seconds": tr.wall, "cpu_s": tr.cpu, "s_per_fmp": tr.wall / fmp, "ratio": tr.wall / dec,
         "highlight_err_px": worst},
        {"what": "simulate (all, written)", "frames": n, "size": f"{size}x{size}",
         "seconds": ts.wall, "cpu_s": ts.cpu, "s_per_fmp": ts.wall / fmp, "ratio": ts.wall / dec},
    ]
    for r in rows:
        r["cpu_s_per_fmp"] = r["cpu_s"] / fmp
    rows[-1]["peak_rss_mb"] = peak_rss_mb()
    if args.json:
        for r in rows:
            print(json.dumps({k: (round(v, 5) if isinstance(v, float) else v)
                              for k, v in r.items()}))
    else:
        print(f"scene: {n} frames of {size}x{size}, {cfg.spheres} spheres, noise and shadows, "
              f"{scene.leds.kind} lights; {fmp:.2f} frame-megapixels")
        print_table(rows, ["what", "seconds", "cpu_s", "s_per_fmp", "cpu_s_per_fmp", "ratio",
                           "highlight_err_px", "peak_rss_mb"])
        print("goal: render s_per_fmp <= 0.5 on the 2-core machine")
    tmp.cleanup()
    return 0
