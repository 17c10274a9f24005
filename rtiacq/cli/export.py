"""``rtiacq export MODEL_DIR --format F``: write a model for a viewer (CLI.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rtiacq.cli._common import Reporter, add_output_options
from rtiacq.export.writer import FORMATS


def default_out(model_path: Path, fmt: str) -> Path:
    """Where an export goes without ``--out``: beside the model, named for the format."""
    base = model_path.parent if model_path.is_file() else model_path
    stem = base.name or "model"
    names = {"ptm": f"{stem}.ptm", "rti": f"{stem}.rti", "web": f"{stem}_web",
             "dzi": f"{stem}_dzi", "normals": f"{stem}_normals.png", "albedo": f"{stem}_albedo.png"}
    return base.parent / names[fmt]


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "export", help="write a model for a viewer (.ptm, .rti, web, deep zoom, maps)",
        description="Writes the model for a viewer: .ptm (RTIViewer), .rti (HSH universal "
                    "RTI), web (OpenLIME/Relight folder: info.json + planes), dzi (web folder "
                    "tiled as deep zoom, 256 px, no overlap), normal map and albedo images. "
                    "MODEL may also be an exported model (.ptm, .rti, info.json) to convert.")
    p.add_argument("model", help="model folder (or an exported .ptm, .rti, info.json)")
    p.add_argument("--format", required=True, choices=FORMATS, help="what to write")
    p.add_argument("--out", help="output file or folder (default: beside the model)")
    p.add_argument("--quality", type=int, default=95, help="JPEG quality (default 95)")
    p.add_argument("--planes-as", choices=["jpg", "png"], default="jpg",
                   help="web/dzi plane images: jpg (Relight's) or png (lossless)")
    p.add_argument("--range-quantile", type=float, default=0.995,
                   help="web/dzi: share of each plane's values inside its 8-bit range (0.995)")
    p.add_argument("--ptm-jpeg", action="store_true",
                   help="lptm: write PTM_FORMAT_JPEG_LRGB instead of uncompressed LRGB")
    p.add_argument("--with-normals", action="store_true",
                   help="web/dzi: also write the normal map OpenLIME's normals option loads")
    p.add_argument("--bits", type=int, choices=[8, 16], default=8,
                   help="normal map depth (16 is an rtiacq extension)")
    add_output_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    from rtiacq.core.errors import InputError
    from rtiacq.export.writer import write_export
    from rtiacq.relight import load_model

    rep = Reporter(args)
    if not 1 <= args.quality <= 100:
        raise InputError(f"--quality {args.quality}: give 1-100")
    if not 0.5 <= args.range_quantile <= 1.0:
        raise InputError(f"--range-quantile {args.range_quantile}: give 0.5-1.0")
    src = Path(args.model)
    model = load_model(src)
    out = Path(args.out) if args.out else default_out(src, args.format)
    written = write_export(model, args.format, out, quality=args.quality,
                           planes_as=args.planes_as, range_quantile=args.range_quantile,
                           ptm_jpeg=args.ptm_jpeg, bits=args.bits, normals=args.with_normals)
    rep.say(f"exported {model.model} as {args.format} -> {written}")
    rep.emit_json({"model": model.model, "format": args.format, "out": str(written)})
    return 0

