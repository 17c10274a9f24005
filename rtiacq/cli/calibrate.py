"""``rtiacq calibrate DIR``: find the spheres, measure the lights, write INTERFACES.md §3."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from rtiacq.cli._common import Reporter, add_input_options, add_output_options
from rtiacq.core.errors import InputError


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "calibrate", help="find the spheres, estimate the lights, write lights.lp",
        description="Finds the reflective spheres, estimates the light of every frame and "
        "writes lights.lp, calibration.json, lightfield.npz and report/ (INTERFACES.md §3).")
    p.add_argument("dir", metavar="DIR", help="folder of frames (INTERFACES.md §1)")
    p.add_argument("--out", default=None, help="output folder (default: DIR/calibrated)")
    p.add_argument("--spheres", default="auto",
                   help="auto (default), a SPHERES.json (an earlier calibration.json "
                        "serves) or a RelightLab .relight project")
    p.add_argument("--sphere-type", choices=["black", "chrome"], default="black",
                   help="what the spheres are made of (default black)")
    p.add_argument("--focal", type=float, default=None, metavar="MM",
                   help="lens focal length: with a sensor width, reflections use the pinhole "
                   "camera instead of the orthographic one (default: from EXIF when the "
                   "frames have it; 0 keeps the orthographic camera)")
    p.add_argument("--sensor-width", type=float, default=None, metavar="MM",
                   help="sensor width (default: from EXIF's focal-plane resolution)")
    p.add_argument("--light-model", choices=["auto", "directional", "near", "affine"],
                   default="auto", help="auto (default): near when the spheres disagree "
                   "beyond their uncertainties, else directional; near needs 2 spheres, "
                   "affine 3")
    p.add_argument("--dome-radius", type=float, default=None, metavar="MM",
                   help="dome radius, to give near-light positions in mm")
    p.add_argument("--mm-per-px", type=float, default=None, metavar="F",
                   help="scale on the base plane, to give near-light positions in mm")
    p.add_argument("--white", choices=["auto", "none", "patches"], default="none",
                   help="flat field from matte white references: auto or patches finds them, "
                   "none (default) skips it unless --white-region is given")
    p.add_argument("--white-region", action="append", default=[], metavar="x,y,w,h",
                   help="a white reference rectangle in pixels (repeatable)")
    p.add_argument("--white-frames", default=None, metavar="DIR",
                   help="flat field from a matte white board shot under every light: one "
                   "frame per light, matched by name or by sorted order")
    p.add_argument("--dark", default=None, metavar="FRAME",
                   help="dark/ambient frame (a path, or a frame's name in DIR), subtracted in "
                   "linear light from every frame")
    p.add_argument("--align", choices=["auto", "off", "translation", "affine"], default="auto",
                   help="auto: measure the drift (refined under the calibrated lights) and "
                   "register when it exceeds 0.25 px, by translation, or by one similarity "
                   "per frame (roll, scale, shift, from nine working squares) where the "
                   "camera rolled or zoomed beyond that; translation: never the similarity; "
                   "affine: the similarity whenever it can be measured; off")
    p.add_argument("--lp", default=None, help="light file naming the frames (optional)")
    p.add_argument("--write-stack", action="store_true",
                   help="also write the corrected frames to OUT/frames/ (16-bit linear PNG: "
                   "dark frame, registration and intensity applied); without it later stages "
                   "apply the same corrections when they read OUT")
    p.add_argument("--report", dest="report", action="store_true", default=True,
                   help="write report/ (default): an overlay per sphere and the light map")
    p.add_argument("--no-report", dest="report", action="store_false",
                   help="skip report/")
    add_input_options(p)
    add_output_options(p)
    return p


def _rect(text: str) -> tuple[int, int, int, int]:
    try:
        u, v, w, h = (int(float(x)) for x in text.split(","))
    except ValueError:
        raise InputError(f"--white-region {text!r}: expected x,y,w,h in pixels") from None
    if w <= 0 or h <= 0:
        raise InputError(f"--white-region {text!r}: width and height must be positive")
    return u, v, w, h


def run(args: argparse.Namespace) -> int:
    from calibration.entry import CalibrationOptions, calibrate
    from calibration.given import read_spheres

    rep = Reporter(args)
    folder = Path(args.dir)
    if not folder.is_dir():
        raise InputError("input folder not found", path=folder)
    out = Path(args.out) if args.out else folder / "calibrated"
    spheres = None
    if args.spheres != "auto":
        spheres = read_spheres(args.spheres)
    opt = CalibrationOptions(spheres=spheres, sphere_kind=args.sphere_type,
                             light_model=args.light_model, focal_mm=args.focal,
                             sensor_width_mm=args.sensor_width,
                             dome_radius_mm=args.dome_radius, mm_per_px=args.mm_per_px,
                             align=args.align, white=args.white,
                             white_regions=tuple(_rect(r) for r in args.white_region),
                             dark_frame=args.dark, write_stack=args.write_stack,
                             white_frames=args.white_frames)
    with rep.progress("decoding") as tick:
        res = calibrate(folder, opt, out=out, lp=args.lp, space=args.input_space,
                        report=args.report, progress=tick)
    lit = len(res.frames) - len(res.no_light)
    rep.say(f"calibrated {len(res.frames)} frames {res.size_px[0]}x{res.size_px[1]} "
            f"→ {out}")
    for s in res.spheres:
        rep.say(f"  sphere {s.id}: centre ({s.center_px[0]:.2f}, {s.center_px[1]:.2f}) px, "
                f"radius {s.radius_px:.2f} px, rim fit RMS {s.fit_rms_px:.2f} px ({s.source}"
                f"{', Fresnel-ramp rim' if s.rim == 'fresnel' else ''})")
    rep.say(f"  lights: {lit} of {len(res.frames)} frames"
            + (f"; no light for {', '.join(res.no_light)}" if res.no_light else ""))
    rep.say(f"  model: {res.model.chosen} — {res.model.reason}")
    rep.say(f"  alignment: {_alignment_summary(res.alignment)}")
    if args.write_stack:
        rep.say(f"  corrected frames (16-bit linear PNG) → {out / 'frames'}")
    for st in res.steps:
        rep.detail(f"  {'done' if st.done else 'skip'} {st.name}: {st.reason} "
                   f"({st.seconds:.2f} s)")
    if not rep.verbose:
        rep.say("  steps: " + ", ".join(f"{st.name}{'' if st.done else ' (skipped)'}"
                                        for st in res.steps))
    rep.emit_json({"out": str(out), "frames": len(res.frames),
                   "spheres": [{"id": s.id, "center_px": s.center_px, "radius_px": s.radius_px}
                               for s in res.spheres],
                   "light_model": {"chosen": res.model.chosen, "reason": res.model.reason},
                   "no_light": res.no_light,
                   "steps": [{"name": st.name, "done": st.done, "reason": st.reason}
                             for st in res.steps]})
    return 0


def _alignment_summary(al: dict) -> str:
    """One line: whether and how the frames were registered, with the largest drift."""
    drift = al.get("measured_drift_px")
    if drift is None:
        return al.get("reason", "off")
    worst = max((math.hypot(du, dv) for du, dv in drift), default=0.0)
    if not al.get("applied"):
        return f"not registered (largest measured drift {worst:.2f} px)"
    if al.get("model") == "affine":
        roll = max((abs(r) for r in al.get("roll_deg", [])), default=0.0)
        zoom = max((abs(k - 1.0) for k in al.get("scale", [])), default=0.0)
        return (f"registered by one similarity per frame (largest drift {worst:.2f} px, roll "
                f"up to {roll:.3f}°, scale up to {zoom * 100:.3f} %)")
    return f"registered by translation (largest drift {worst:.2f} px)"
