"""``rtiacq build DIR --model M [--model M2] [--export web,ptm]``: calibrate, fit, export."""

from __future__ import annotations

import argparse

from rtiacq.cli._common import Reporter, add_input_options, add_output_options
from rtiacq.cli.fit import add_fit_options, options_from


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "build", help="the whole chain: calibrate (if spheres), fit, export",
        description="Calibrate when spheres are present (else use the given .lp), fit each "
                    "model, export; prints each planned step with its reason before running.")
    p.add_argument("dir", help="folder of frames")
    p.add_argument("--model", action="append", required=True,
                   help="model to fit (repeatable), e.g. hsh3")
    p.add_argument("--export", default="web",
                   help="comma-separated formats: web,ptm,rti,dzi,normals,albedo")
    p.add_argument("--out", default="rtiacq-build", help="output folder")
    add_fit_options(p)
    add_input_options(p)
    add_output_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    from rtiacq.pipeline import build, parse_memory_mb

    rep = Reporter(args)
    exports = [e.strip() for e in args.export.split(",") if e.strip()]
    res = build(args.dir, args.out, models=args.model, exports=exports, lp=args.lp,
                space=args.input_space, options=options_from(args),
                max_memory_mb=parse_memory_mb(args.max_memory), say=rep.say)
    rep.say(f"built {len(res.models)} model(s) -> {args.out}")
    rep.emit_json(res.to_json())
    return 0
