"""``rtiacq evaluate``: PSNR and SSIM of relit images against photographs, or leave-one-out."""

from __future__ import annotations

import argparse

from rtiacq.cli._common import Reporter, add_input_options, add_output_options
from rtiacq.cli.fit import add_fit_options, options_from


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "evaluate", help="PSNR/SSIM of a model against photos, or leave-one-out",
        description="PSNR and SSIM of relit images against photographs taken at the test "
                    "lights, per image and overall, stating the colour space and mask used. "
                    "`evaluate MODEL TEST_DIR` or `evaluate --leave-one-out DIR --model M`.")
    p.add_argument("model_or_dir", help="MODEL (model folder or exported model), or DIR with "
                                        "--leave-one-out")
    p.add_argument("test_dir", nargs="?", help="folder of test photos with their .lp")
    p.add_argument("--leave-one-out", action="store_true",
                   help="fit without each of --frames evenly spread frames and score it")
    p.add_argument("--model", dest="loo_model", help="model for --leave-one-out")
    p.add_argument("--frames", type=int, help="number of left-out frames (default all)")
    p.add_argument("--mask", help="mask PNG: nonzero pixels are scored")
    p.add_argument("--space", choices=["srgb", "linear"], default="srgb",
                   help="space of the comparison (default srgb, 8-bit)")
    p.add_argument("--rbf", choices=["fixed", "adaptive"], help="rbf interpolation")
    add_fit_options(p)
    add_input_options(p)
    add_output_options(p)
    return p


def _mask(path):
    if not path:
        return None
    from rtiacq.core.imageio import read_image
    return read_image(path).pixels.max(axis=-1) > 0


def run(args: argparse.Namespace) -> int:
    from rtiacq.core.errors import InputError
    from rtiacq.pipeline import open_stack, parse_memory_mb

    rep = Reporter(args)
    mask = _mask(args.mask)
    mem = parse_memory_mb(args.max_memory)
    if args.leave_one_out:
        if not args.loo_model:
            raise InputError("--leave-one-out needs --model M")
        from rtiacq.leave_one_out import leave_one_out
        mlic, lights = open_stack(args.model_or_dir, lp=args.lp, space=args.input_space,
                                  max_memory_mb=mem)
        with mlic:
            ev = leave_one_out(mlic, lights, args.loo_model, frames=args.frames,
                               options=options_from(args), names=mlic.names,
                               space=args.space, mask=mask, mask_name=args.mask,
                               rbf=args.rbf)
        what = f"leave-one-out {args.loo_model} on {args.model_or_dir}"
    else:
        if not args.test_dir:
            raise InputError("give MODEL TEST_DIR, or --leave-one-out DIR --model M")
        from rtiacq.evaluate import evaluate_model
        from rtiacq.relight import load_model
        model = load_model(args.model_or_dir)
        mlic, lights = open_stack(args.test_dir, lp=args.lp, space=args.input_space,
                                  max_memory_mb=mem)
        with mlic:
            photos = [mlic.frame(i, space="srgb") for i in range(mlic.n_frames)]
            ev = evaluate_model(model, photos, lights.directions, mlic.names,
                                space=args.space, mask=mask,
                                mask_name=args.mask, rbf=args.rbf)
        what = f"{model.model} model {args.model_or_dir} against {args.test_dir}"
    rep.say(f"{what}: space {ev.space}, mask {ev.mask or 'none (whole image)'}")
    for s in ev.images:
        rep.detail(f"  {s.name}: PSNR {s.psnr_db:.2f} dB, SSIM {s.ssim:.4f}")
    rep.say(f"mean PSNR {ev.mean_psnr_db:.2f} dB, mean SSIM {ev.mean_ssim:.4f} over "
            f"{len(ev.images)} images")
    rep.emit_json(ev.to_json())
    return 0
