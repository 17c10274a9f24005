"""``rtiacq relight MODEL --light X,Y[,Z] | --lp FILE``: render images at new lights."""

from __future__ import annotations

import argparse
from pathlib import Path

from rtiacq.cli._common import Reporter, add_output_options


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "relight", help="render a model at new light directions",
        description="Render images at new light directions from a model folder or any "
                    "exported model (.ptm, .rti, web info.json). Output: one image per light "
                    "named as in the .lp, plus relit.lp.")
    p.add_argument("model", help="model folder, .ptm, .rti or web info.json")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--light", help="one light LX,LY[,LZ]")
    g.add_argument("--lp", help="light-position file with the lights to render")
    p.add_argument("--out", default="relit", help="output folder (default ./relit)")
    p.add_argument("--format", choices=["png", "png16", "jpg"], default="png",
                   help="image format (default 8-bit sRGB PNG)")
    p.add_argument("--rbf", choices=["fixed", "adaptive"],
                   help="rbf interpolation (default: the model's own)")
    add_output_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    from rtiacq.core.lp import read_lp
    from rtiacq.relight import load_model, parse_light, relight_to_folder

    rep = Reporter(args)
    model = load_model(args.model)
    if args.light:
        dirs = parse_light(args.light)[None]
        names = ["relit_001"]
    else:
        lp = read_lp(args.lp, check_names=False)
        dirs, names = lp.directions, lp.names
    files = relight_to_folder(model, names, dirs, Path(args.out), fmt=args.format, rbf=args.rbf)
    rep.say(f"relit {model.model} at {len(files)} light(s) -> {args.out}")
    rep.emit_json({"model": model.model, "out": str(args.out),
                   "images": [str(f) for f in files]})
    return 0
