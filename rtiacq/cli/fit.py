"""``rtiacq fit DIR --model M``: fit one model into a model folder (INTERFACES.md §4)."""

from __future__ import annotations

import argparse
from pathlib import Path

from rtiacq.cli._common import Reporter, add_input_options, add_output_options
from rtiacq.fit.fitting import MODEL_CHOICES, FitOptions


def add_fit_options(p: argparse.ArgumentParser) -> None:
    """Options shared by ``fit``, ``build`` and ``evaluate --leave-one-out``."""
    p.add_argument("--lp", help="light-position file (default: found in DIR)")
    p.add_argument("--fit-space", choices=["srgb", "linear"], default="srgb",
                   help="values the model reproduces (default srgb, as viewers show them)")
    p.add_argument("--planes", type=int, help="PCA planes for rbf/bilinear (default 9)")
    p.add_argument("--sigma", type=float,
                   help="rbf fixed kernel width (default: from the light density)")
    p.add_argument("--grid", type=int, default=8, help="bilinear light grid side (3-20)")
    p.add_argument("--robust", choices=["none", "trim", "mu-sigma"], default="mu-sigma",
                   help="photometric-stereo outlier handling (default mu-sigma)")
    p.add_argument("--seed", type=int, default=0, help="seed of the PCA pixel sample")
    p.add_argument("--max-memory", default="2G", help="memory budget, e.g. 2G or 512M")


def options_from(args: argparse.Namespace) -> FitOptions:
    return FitOptions(fit_space=args.fit_space, planes=args.planes, sigma=args.sigma,
                      grid=args.grid, robust=args.robust, seed=args.seed)


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "fit", help="fit a relighting model (ptm, hsh, rbf, bilinear, normals)",
        description="Fit one model to an MLIC (or a calibrated folder, whose per-pixel lights "
                    "it uses) into rtiacq's model folder. hshK has K² terms (hsh3 = 9); lptm "
                    "is the luminance PTM. A light set that cannot support the model is "
                    "refused with the reason.")
    p.add_argument("dir", help="folder of frames (with an .lp) or a calibrated folder")
    p.add_argument("--model", required=True, help=f"one of {', '.join(MODEL_CHOICES)}")
    p.add_argument("--out", help="model folder to write (default DIR/models/MODEL)")
    add_fit_options(p)
    add_input_options(p)
    add_output_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    from rtiacq.fit.fitting import parse_model
    from rtiacq.pipeline import fit_folder, parse_memory_mb

    rep = Reporter(args)
    parse_model(args.model)
    out = Path(args.out) if args.out else Path(args.dir) / "models" / args.model
    model = fit_folder(args.dir, args.model, out, lp=args.lp, space=args.input_space,
                       options=options_from(args), max_memory_mb=parse_memory_mb(args.max_memory))
    W, H = model.size_px
    cond = model.conditioning
    rep.say(f"fitted {args.model} ({model.fit_space}) on {len(model.lights)} frames of "
            f"{W}x{H} in {model.info.get('seconds', 0):.1f} s -> {out}")
    rep.say(f"residual rms {model.residual_rms:.4f}"
            + (f", kappa {cond.kappa:.3g}, rank {cond.rank}" if cond is not None else ""))
    rep.emit_json({"model": model.model, "name": args.model, "out": str(out),
                   "size_px": [W, H], "fit_space": model.fit_space,
                   "residual_rms": model.residual_rms, "params": model.params,
                   "conditioning": cond.to_json() if cond else None,
                   "seconds": model.info.get("seconds")})
    return 0
