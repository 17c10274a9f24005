"""Speed and memory of the whole ``rtiacq fit`` against a decode-only baseline.

Generates synthetic Lambertian frames (a height field with a colour texture, lit from the
SynthRTI 49-light ring layout, 8-bit sRGB JPEG quality 95) into a temporary folder, then in
one run measures:

* ``decode``: reading every frame with ``rtiacq.core.imageio.read_image`` (the baseline);
* ``fit MODEL``: ``rtiacq.pipeline.fit_folder`` — what ``rtiacq fit`` runs: find the inputs,
  decode, fit, write the model folder — and its ratio to the decode time;
* a 24 MP stack (``--big``) fitted by a child ``rtiacq fit`` process with ``--max-memory 2G``,
  reporting the child's peak RSS (streamed in row bands through the on-disk frame cache).

Run ``python -m rtiacq.bench fit [--size 2048] [--models ptm,hsh3,rbf] [--big]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rtiacq.bench._timing import peak_rss_mb, print_table


def make_frames(folder: Path, width: int, height: int, *, n: int = 49, seed: int = 0) -> Path:
    """Write ``n`` synthetic frames (W×H JPEG) and ``lights.lp`` into ``folder``."""
    from rtiacq.core.colour import linear_to_srgb
    from rtiacq.core.dome import even_directions, synthrti_ring_directions
    from rtiacq.core.imagewrite import write_image
    from rtiacq.core.lp import write_lp

    folder.mkdir(parents=True, exist_ok=True)
    L = np.asarray(synthrti_ring_directions() if n == 49 else even_directions(n), np.float64)
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    x /= width
    y /= height
    hx = np.zeros_like(x)
    hy = np.zeros_like(x)
    for _ in range(6):   # sum of sines: analytic gradient of the height field
        fx, fy, ph = rng.uniform(2, 30), rng.uniform(2, 30), rng.uniform(0, 6.28)
        a = rng.uniform(0.002, 0.01)
        arg = 2 * np.pi * (fx * x + fy * y) + ph
        c = np.cos(arg) * (2 * np.pi * a)
        hx += c * fx
        hy += c * fy
    nrm = np.stack([-hx, hy, np.ones_like(hx)], axis=-1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    albedo = np.stack([0.55 + 0.25 * np.sin(9 * x + 2 * y), 0.45 + 0.2 * np.cos(7 * y),
                       0.35 + 0.15 * np.sin(5 * (x + y))], axis=-1).astype(np.float32)
    names = []
    # linear → 8-bit sRGB through a 4096-entry table (exact to the 8-bit output step)
    lut = np.round(linear_to_srgb(np.linspace(0.0, 1.0, 4096)) * 255).astype(np.uint8)
    alb = (albedo * 0.9 * 4095).astype(np.float32)
    for i, d in enumerate(L):
        shade = np.clip(nrm @ d.astype(np.float32), 0, None)
        idx = (alb * shade[..., None]).astype(np.uint16)
        name = f"image{i + 1:02d}.jpg"
        write_image(folder / name, lut[idx], quality=95)
        names.append(name)
    write_lp(folder / "lights.lp", names, L)
    return folder


def decode_all(folder: Path) -> float:
    """Seconds to decode every frame of ``folder`` with read_image (sequential)."""
    from rtiacq.bench.decode import decode_seconds
    return decode_seconds(sorted(folder.glob("*.jpg")))


def open_only(folder: Path) -> float:
    """Seconds for MLIC.from_folder alone (rtiacq's threaded decode into the stack)."""
    from rtiacq.pipeline import open_stack
    t0 = time.perf_counter()
    mlic, _ = open_stack(folder)
    sec = time.perf_counter() - t0
    mlic.close()
    return sec


def fit_once(folder: Path, model: str, out: Path) -> float:
    from rtiacq.pipeline import fit_folder
    t0 = time.perf_counter()
    fit_folder(folder, model, out)
    return time.perf_counter() - t0


_CHILD = """
import resource
import sys
from rtiacq.cli import main
rc = main(sys.argv[1:])
hwm = 0.0
try:
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            hwm = float(line.split()[1]) / 1024.0
except OSError:
    hwm = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(f"VmHWM_MiB {hwm:.1f}", file=sys.stderr)
sys.exit(rc)
"""


def fit_child(folder: Path, model: str, out: Path, max_memory: str) -> tuple[float, float, int]:
    """Run ``rtiacq fit`` in a child process; returns (seconds, child peak RSS MiB, rc).

    The peak is the child's own ``VmHWM`` (high-water mark of its address space after exec);
    ``getrusage`` is not used because Linux carries the forked copy of the parent's RSS
    across ``execve`` into ``ru_maxrss``.
    """
    cmd = [sys.executable, "-c", _CHILD, "fit", str(folder), "--model", model, "--out",
           str(out), "--max-memory", max_memory, "-q"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env={**os.environ}, check=False, capture_output=True, text=True)
    sec = time.perf_counter() - t0
    hwm = float("nan")
    for line in proc.stderr.splitlines():
        if line.startswith("VmHWM_MiB"):
            hwm = float(line.split()[1])
        else:
            print(line, file=sys.stderr)
    return sec, hwm, proc.returncode


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench fit", description=__doc__)
    ap.add_argument("--size", type=int, default=2048, help="frame side in pixels")
    ap.add_argument("--frames", type=int, default=49)
    ap.add_argument("--models", default="ptm,hsh3,rbf")
    ap.add_argument("--repeat", type=int, default=3, help="runs of decode + every fit")
    ap.add_argument("--big", action="store_true", help="also the 49-frame 24 MP memory run")
    ap.add_argument("--big-size", default="6000x4000")
    ap.add_argument("--tmp", type=Path, default=None, help="where to generate the frames")
    args = ap.parse_args(argv)
    models = [m for m in args.models.split(",") if m]
    with tempfile.TemporaryDirectory(dir=args.tmp) as td:
        tmp = Path(td)
        t0 = time.perf_counter()
        frames = make_frames(tmp / "frames", args.size, args.size, n=args.frames)
        print(f"generated {args.frames} frames of {args.size}x{args.size} in "
              f"{time.perf_counter() - t0:.1f} s -> {frames}", flush=True)
        rows = []
        for rep in range(args.repeat):
            dec = decode_all(frames)
            row = {"run": rep + 1, "decode_s": dec, "open_s": open_only(frames)}
            for m in models:
                t = fit_once(frames, m, tmp / f"model-{m}")
                row[f"fit {m} s"] = t
                row[f"{m} / decode"] = t / dec
            rows.append(row)
            print(f"run {rep + 1}: " + ", ".join(f"{k} {v:.2f}" for k, v in row.items()
                                                 if k != "run"), flush=True)
            if rep == 0:
                print(f"cpu count {os.cpu_count()}, load average "
                      f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}", flush=True)
        best = {"run": "best"}
        best["decode_s"] = min(r["decode_s"] for r in rows)
        best["open_s"] = min(r["open_s"] for r in rows)
        for m in models:
            best[f"fit {m} s"] = min(r[f"fit {m} s"] for r in rows)
            best[f"{m} / decode"] = best[f"fit {m} s"] / best["decode_s"]
        med = {"run": "median of runs", "decode_s": float(np.median([r["decode_s"] for r in rows])),
               "open_s": float(np.median([r["open_s"] for r in rows]))}
        for m in models:
            med[f"fit {m} s"] = float(np.median([r[f"fit {m} s"] for r in rows]))
            med[f"{m} / decode"] = float(np.median([r[f"{m} / decode"] for r in rows]))
        cols = ["run", "decode_s", "open_s"] + [c for m in models for c in (f"fit {m} s", f"{m} / decode")]
        print(f"\n== rtiacq fit on {args.frames} frames of {args.size}x{args.size} "
              f"(decode + fit + model folder) vs decode only; peak RSS {peak_rss_mb():.0f} MiB")
        print("baseline decode_s: rtiacq.core.imageio.read_image of every frame in turn on one "
              "thread (cv2.imdecode + BGR->RGB, files already in the page cache), measured in "
              "the same run right before the fits; open_s: MLIC.from_folder alone (threaded "
              "decode into the stack, for information); fit MODEL s: "
              "rtiacq.pipeline.fit_folder, i.e. the whole `rtiacq fit` (find inputs, decode, "
              "fit, write the model folder)")
        print_table(rows + [best, med], cols)
        print("ratios: 'best' = best fit time / best decode time; 'median of runs' = median "
              "of the per-run ratios (decode and fits measured back to back in each run)")
        limits = {"ptm": 2.0, "lptm": 2.0, "hsh2": 2.0, "hsh3": 2.0, "hsh4": 2.0, "rbf": 3.0,
                  "bilinear": 3.0}
        for m in models:
            lim = limits.get(m)
            if lim:
                ok = best[f"{m} / decode"] <= lim
                print(f"{m}: {best[f'{m} / decode']:.2f}x decode (limit {lim:g}x): "
                      f"{'ok' if ok else 'OVER'}")
        for m in models:
            shutil.rmtree(tmp / f"model-{m}", ignore_errors=True)
        if args.big:
            w, h = (int(v) for v in args.big_size.lower().split("x"))
            t0 = time.perf_counter()
            big = make_frames(tmp / "big", w, h, n=args.frames, seed=1)
            print(f"\ngenerated {args.frames} frames of {w}x{h} in "
                  f"{time.perf_counter() - t0:.1f} s", flush=True)
            dec = decode_all(big)
            sec, rss, rc = fit_child(big, "ptm", tmp / "model-big", "2G")
            print(f"== 24 MP stack: rtiacq fit --model ptm --max-memory 2G: rc {rc}, "
                  f"{sec:.1f} s ({sec / dec:.2f}x decode {dec:.1f} s), child peak RSS "
                  f"{rss:.0f} MiB (limit 2048): {'ok' if rc == 0 and rss < 2048 else 'OVER'}")
    return 0
