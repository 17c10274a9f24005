"""Corrections calibration applies while it measures: dark-frame subtraction and the flat
field from white references (the maths lives in calibration.intensity / flatfield)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calibration.scan import StackScan
from calibration.spheres import Sphere
from rtiacq.core.errors import CalibrationError
from rtiacq.core.lightfield import LightField


def with_dark_frame(names, paths, reader, encoding, dark):
    """Drop the dark frame from the stack (when it is one of the frames) and subtract it,
    in linear light, from every frame the reader returns. Returns (names, paths, reader,
    the dark frame's path, the dark frame (H, W, 3) float32 linear), the dark decoded as
    every later reader of the calibration decodes it (``read_float``)."""
    from calibration.intensity import subtract_dark
    from rtiacq.core.colour import linear_to_srgb
    from rtiacq.core.imageio import read_float, to_float

    dp = Path(dark)
    idx = [i for i, p in enumerate(paths) if Path(p).name == dp.name]
    if not dp.is_file() and idx:
        dp = Path(paths[idx[0]])
    elif not dp.is_file() and paths and (Path(paths[0]).parent / dark).is_file():
        dp = Path(paths[0]).parent / dark  # a name in the input folder
    d_lin = read_float(dp)
    keep = [i for i in range(len(paths)) if i not in idx]

    def sub_reader(k: int) -> np.ndarray:
        a = reader(keep[k])
        if a.shape != d_lin.shape:
            raise CalibrationError(f"dark frame {dp.name} is {d_lin.shape[1]}x"
                                   f"{d_lin.shape[0]}, the frames {a.shape[1]}x{a.shape[0]}",
                                   path=dp)
        x = subtract_dark(to_float(a, encoding), d_lin)  # both in [0, 1]: so is x
        if encoding == "srgb":
            x = linear_to_srgb(x)
        if a.dtype.kind != "u":  # a float stack holds [0, 1] values
            return x.astype(a.dtype)
        return np.round(x * np.iinfo(a.dtype).max).astype(a.dtype)

    return [names[i] for i in keep], [paths[i] for i in keep], sub_reader, dp, d_lin


def auto_white(scan: StackScan, spheres: list[Sphere], finder) -> list[tuple]:
    """White rectangles in full-resolution pixels, found on the reduced mean image with the
    spheres masked out."""
    mean = scan.reduced.mean(axis=0)
    h, w = mean.shape
    vv, uu = np.mgrid[0:h, 0:w]
    excl = np.zeros((h, w), bool)
    for s in spheres:
        c = scan.to_reduced(s.center_px)
        excl |= np.hypot(uu - c[0], vv - c[1]) <= 1.2 * s.radius_px / scan.scale
    out = []
    for u0, v0, rw, rh in finder(mean, exclude=excl):
        k = scan.scale
        out.append((int(u0 * k + k - 1), int(v0 * k + k - 1), int(rw * k - 2 * (k - 1)),
                    int(rh * k - 2 * (k - 1))))
    return [r for r in out if r[2] > 2 and r[3] > 2]


def flat_field_step(scan: StackScan, opt, lf: LightField, positions, directions: np.ndarray,
                    spheres=(), dark_linear=None) -> tuple[dict | None, LightField, bool, str]:
    """Flat field from white references (calibration.flatfield, or separate white-target
    frames: calibration.white_frames), into ``lf.intensity``.

    Returns (document for calibration.json or None, light field, done, reason).
    """
    if opt.white_frames:
        return _white_frames_step(scan, opt, lf, dark_linear)
    rects = [tuple(int(x) for x in r) for r in opt.white_regions]
    if not rects and opt.white in ("auto", "patches"):
        try:
            from calibration.white import find_white_references
        except ImportError:
            return None, lf, False, (f"--white {opt.white}: automatic white-patch detection "
                                     "is not available; pass --white-region x,y,w,h")
        rects = auto_white(scan, spheres, find_white_references)
        if not rects:
            return None, lf, False, (f"--white {opt.white}: no matte white reference found "
                                     "in the mean image; pass --white-region")
    if not rects:
        return None, lf, False, "no white reference (--white none)"
    from calibration.flatfield import fit_flat_field, intensity_grid, sample_white

    # only the rectangles' bounding box is converted to linear light, not the whole frame
    box = (min(r[0] for r in rects), min(r[1] for r in rects),
           max(r[0] + r[2] for r in rects), max(r[1] + r[3] for r in rects))
    samples = [sample_white(scan.crop_linear(i, box), rects, origin_px=box[:2])
               for i in range(scan.n_frames)]
    pts = samples[-1][0]
    vals = np.asarray([v for _p, v in samples])
    lit = np.all(np.isfinite(directions), axis=1)
    dirs = np.where(lit[:, None], directions, np.array([0.0, 0.0, 1.0]))
    pos = None
    if positions is not None:
        pos = positions.positions_px.copy()
        bad = ~np.all(np.isfinite(pos), axis=1)
        if bad.any():
            med = float(np.nanmedian(np.linalg.norm(pos[~bad], axis=1)))
            pos[bad] = dirs[bad] * med
    flat = fit_flat_field(vals, pts, scan.size_px, positions_mm=pos,
                          directions=None if pos is not None else dirs, mm_per_px=1.0)
    k = intensity_grid(flat, lf.grid_u, lf.grid_v)
    lf = LightField(lf.frames, lf.grid_u, lf.grid_v, lf.directions, k.astype(np.float32))
    reason = (f"{len(rects)} white region(s), {flat.n_samples} samples per frame "
              f"({flat.n_rejected} rejected), residual RMS {flat.residual_rms:.4f}")
    return ({"regions_px": [list(r) for r in rects], "residual_rms": flat.residual_rms,
             "vignetting_focal_px": flat.focal_px, "samples": flat.n_samples}, lf, True, reason)


def _white_frames_step(scan: StackScan, opt, lf: LightField, dark_linear):
    from calibration.white_frames import intensity_from_white_frames, match_white_frames

    paths, how = match_white_frames(opt.white_frames, list(lf.frames))
    k, doc = intensity_from_white_frames(paths, lf, scan.size_px, dark_linear=dark_linear)
    doc["matched_by"] = how
    lf = LightField(lf.frames, lf.grid_u, lf.grid_v, lf.directions, k)
    reason = (f"{len(paths)} white-target frames from {opt.white_frames} (matched by {how}), "
              f"low-passed at σ {doc['sigma_px']:.1f} px, divided by the board's cosine; "
              f"board texture RMS {doc['board_texture_rms']:.2%}")
    return doc, lf, True, reason
