"""Decode-only baseline: the time to decode every frame of a folder with ``read_image``.

``python -m rtiacq.bench decode [FOLDER] [--repeat R] [--json]``. Other benchmarks call
:func:`decode_seconds` on their own frames and report their time as a ratio to it, since the
machine may be shared and noisy.
"""

from __future__ import annotations

import argparse
import json
import os
from collections.abc import Sequence
from pathlib import Path

from rtiacq.bench import shared_data_dir
from rtiacq.bench._timing import peak_rss_mb, print_table, timed
from rtiacq.core.imageio import read_gray, read_image


def decode_seconds(paths: Sequence[str | os.PathLike], *, repeat: int = 1,
                   luma: bool = False) -> float:
    """Best wall time (s) over ``repeat`` runs to decode every file of ``paths`` once: to
    RGB (``read_image``), or with ``luma`` to gray as calibration does (``read_gray``: a
    JPEG's own Y channel)."""
    files = [Path(p) for p in paths]

    def run() -> int:
        total = 0
        for p in files:
            total += read_gray(p).size if luma else read_image(p).pixels.size
        return total

    return timed(run, repeat=repeat).seconds


def _default_folder() -> Path | None:
    cand = shared_data_dir() / "realrti" / "item1"
    return cand if cand.is_dir() else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench decode",
                                 description="Decode every frame of a folder; report s/MP.")
    ap.add_argument("folder", nargs="?", help="input folder (INTERFACES.md §1); default: "
                                              "../shared/data/realrti/item1")
    ap.add_argument("--repeat", type=int, default=3, help="runs; the best is reported")
    ap.add_argument("--json", action="store_true", help="print one JSON object per row")
    ap.add_argument("--no-mlic", action="store_true",
                    help="skip the MLIC rows (in memory, and forced into the on-disk cache)")
    args = ap.parse_args(argv)
    folder = Path(args.folder) if args.folder else _default_folder()
    if folder is None:
        ap.error("give a folder (the default ../shared/data/realrti/item1 is absent)")
    from rtiacq.core.errors import RtiacqError
    from rtiacq.core.inputs import find_input

    try:
        found = find_input(folder)
    except RtiacqError as exc:
        print(f"rtiacq.bench decode: {exc}")
        return 2
    paths = found.frame_paths
    w, h = found.size_px
    mp = len(paths) * w * h / 1e6
    sec = decode_seconds(paths, repeat=args.repeat)
    row = {"what": "decode (read_image)", "folder": str(folder), "frames": len(paths), "size": f"{w}x{h}",
           "megapixels": round(mp, 6), "seconds": round(sec, 4),
           "s_per_mp": round(sec / mp, 5), "ratio": 1.0, "peak_rss_mb": round(peak_rss_mb(), 1)}
    rows = [row]
    if not args.no_mlic:
        rows += _mlic_rows(folder, sec, mp, repeat=args.repeat)
    if args.json:
        for r in rows:
            print(json.dumps(r))
    else:
        print_table(rows, ["what", "frames", "size", "megapixels", "seconds", "s_per_mp",
                           "ratio", "peak_rss_mb"])
    return 0


def _mlic_rows(folder: Path, decode_s: float, mp: float, *, repeat: int) -> list[dict]:
    """MLIC.from_folder in memory and through the on-disk cache, plus one pass of bands."""
    import tempfile

    from rtiacq.core.mlic import MLIC

    out = []
    with tempfile.TemporaryDirectory(prefix="rtiacq-bench-") as cache:
        for what, budget in (("mlic in memory", 1e9), ("mlic on-disk cache", 0.0)):
            def build(budget=budget):
                m = MLIC.from_folder(folder, memory_budget_mb=budget, cache_dir=cache)
                for _ in m.bands(rows=64):
                    pass
                m.close()
                return m

            t = timed(build, repeat=repeat)
            out.append({"what": what + " + bands", "frames": t.value.n_frames,
                        "megapixels": round(mp, 6), "seconds": round(t.seconds, 4),
                        "s_per_mp": round(t.seconds / mp, 5),
                        "ratio": round(t.seconds / decode_s, 3),
                        "peak_rss_mb": round(peak_rss_mb(), 1)})
    return out
