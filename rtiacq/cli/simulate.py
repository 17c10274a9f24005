"""``rtiacq simulate OUT``: render an MLIC with its truth (CLI.md, INTERFACES.md §2)."""

from __future__ import annotations

import argparse
import time

from rtiacq.cli._common import Reporter, add_output_options
from rtiacq.core.errors import InputError


def _size(text: str) -> tuple[int, int]:
    try:
        parts = [int(p) for p in text.lower().split("x")]
    except ValueError:
        parts = []
    if len(parts) == 1:
        return parts[0], parts[0]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise InputError(f"--size {text!r} is not W or WxH in pixels")


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "simulate", help="render a synthetic MLIC with its ground truth",
        description="Render a bas-relief with reflective spheres under a simulated dome, "
        "with the truth (normals, albedo, depth, lights, shadows, highlights, drift) as "
        "INTERFACES.md §2 lays out.")
    p.add_argument("out", metavar="OUT", help="output folder (replaced as a whole)")
    p.add_argument("--lights", default="49",
                   help="49 (SynthRTI ring), N (even spread) or a dome geometry FILE")
    p.add_argument("--size", default="1024", metavar="W[xH]",
                   help="frame size in px (default 1024)")
    p.add_argument("--spheres", type=int, default=2, help="0-4 spheres at the corners (default 2)")
    p.add_argument("--sphere-diameter", type=float, default=150.0, metavar="PX")
    p.add_argument("--sphere-kind", default="black", help="black (default) or chrome")
    p.add_argument("--material", default="stone",
                   help="stone, metal, ceramic, wood, plaster, gold or multi")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--near", default=None, metavar="RADIUS",
                   help="near lights on a dome of RADIUS field widths (e.g. 3), or 'dome' for "
                   "the --lights geometry file's own LED positions")
    g.add_argument("--directional", action="store_true", help="ideal directional lights (default)")
    p.add_argument("--noise", action=argparse.BooleanOptionalAction, default=True,
                   help="camera shot and read noise (default on)")
    p.add_argument("--vignetting", action="store_true", help="cos^4 lens vignetting")
    p.add_argument("--shadows", action=argparse.BooleanOptionalAction, default=True,
                   help="cast shadows of the relief (default on)")
    p.add_argument("--sphere-reflections", action=argparse.BooleanOptionalAction,
                   default=False, help="the spheres mirror the lit base plane, brightest at "
                                       "the rim, as real glossy spheres do (default off: a "
                                       "stress test of the rim fit)")
    p.add_argument("--drift", type=float, default=0.0, metavar="PX",
                   help="shift each frame after the first by up to PX px")
    p.add_argument("--white", default="none", help="patches, strip or none (default)")
    p.add_argument("--format", default="jpg", help="jpg (default), png16 or tiff16")
    p.add_argument("--perspective", type=float, default=None, metavar="FOCAL_MM",
                   help="perspective camera of this focal length (default orthographic); "
                   "JPEG and PNG frames state it in EXIF, as a camera does")
    p.add_argument("--sensor-mm", type=float, default=36.0)
    p.add_argument("--led-mm", type=float, default=5.0, help="LED disc diameter (default 5)")
    p.add_argument("--led-spread", type=float, default=0.0, metavar="PCT",
                   help="per-LED intensity and colour spread in %% (default 0)")
    p.add_argument("--psf", type=float, default=0.7, metavar="PX", help="PSF sigma (default 0.7)")
    p.add_argument("--ambient", type=float, default=0.0, metavar="F")
    p.add_argument("--mm-per-px", type=float, default=0.1)
    p.add_argument("--relief-mm", type=float, default=2.0)
    p.add_argument("--seed", type=int, default=0)
    add_output_options(p)
    return p


def config_from_args(args: argparse.Namespace):
    """The :class:`SceneConfig` the options describe (checked)."""
    from simulators.scene import SceneConfig, validate

    try:
        near = float(args.near)
    except (TypeError, ValueError):
        near = args.near          # None, 'dome', or a word validate() names
    cfg = SceneConfig(size_px=_size(str(args.size)), lights=args.lights, spheres=args.spheres,
                      sphere_diameter_px=args.sphere_diameter, sphere_kind=args.sphere_kind,
                      material=args.material, near_radius=near, noise=args.noise,
                      vignetting=args.vignetting, drift_px=args.drift, white=args.white,
                      format=args.format, focal_mm=args.perspective, sensor_mm=args.sensor_mm,
                      led_mm=args.led_mm, led_spread_pct=args.led_spread, psf_px=args.psf,
                      ambient=args.ambient, mm_per_px=args.mm_per_px, relief_mm=args.relief_mm,
                      seed=args.seed, shadows=args.shadows,
                      sphere_reflections=args.sphere_reflections)
    validate(cfg)
    return cfg


def summary(doc: dict, out: str, seconds: float) -> dict:
    """The truth summary ``--json`` prints."""
    return {"out": out, "seconds": round(seconds, 3), "frames": len(doc["frames"]),
            "size_px": doc["size_px"], "format": doc["format"], "lights": doc["lights"]["kind"],
            "radius_mm": doc["lights"]["radius_mm"],
            "spheres": [{"center_px": s["center_px"], "radius_px": s["radius_px"],
                         "kind": s["kind"]} for s in doc["spheres"]],
            "white": doc["white"], "materials": [m["name"] for m in doc["materials"]],
            "max_drift_px": max((abs(c) for d in doc["drift_px"] for c in d), default=0.0),
            "noise": doc["noise"], "truth": f"{out}/truth/truth.json"}


def run(args: argparse.Namespace) -> int:
    from simulators.scene import simulate

    rep = Reporter(args)
    cfg = config_from_args(args)
    t0 = time.perf_counter()
    try:
        doc = simulate(cfg, args.out, progress=rep.track)
    except OSError as exc:
        raise InputError(f"cannot write the output folder: {exc.strerror or exc}",
                         path=args.out) from None
    secs = time.perf_counter() - t0
    s = summary(doc, str(args.out), secs)
    rep.emit_json(s)
    rep.say(f"wrote {s['frames']} frames of {cfg.width_px}x{cfg.height_px} ({cfg.format}, "
            f"{s['lights']} lights) with {len(doc['spheres'])} sphere(s) to {args.out} "
            f"in {secs:.1f} s; truth in {s['truth']}")
    return 0
