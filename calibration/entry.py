"""Calibration's one entry point: ``calibrate(mlic, options) -> CalibrationResult``.

Order: one decoding pass (reduced stack + full-resolution gray), drift measurement,
spheres (given or found), highlights, per-sphere directions and uncertainties, the light
model (directional / near / affine) and the per-pixel light field, intensity factors.
Every step is recorded with whether it ran and why.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calibration.corrections import flat_field_step, with_dark_frame
from calibration.diagnostics import worst_frames
from calibration.drift_use import drift_report
from calibration.highlights import Highlight
from calibration.lens import camera_focal_px
from calibration.lights import FusedLights, ModelChoice, choose_light_model, fuse_directions
from calibration.near import (
    Positions,
    affine_lightfield,
    light_rays,
    lp_directions_from_positions,
    near_field,
)
from calibration.per_sphere import search_tilt_deg, sphere_directions, sphere_highlights
from calibration.register import warps_from_shifts
from calibration.report import overlay_inputs
from calibration.rim_drift import verify_shifts
from calibration.scan import frame_source, gray_reader, scan_frames
from calibration.second_pass import SMEAR_PX, SpherePass, second_pass
from calibration.silhouette import sphere_cones, sphere_outlines
from calibration.spheres import (
    Sphere,
    find_spheres,
    refit_registered,
    refit_still,
    renumber,
    saturated_everywhere,
)
from calibration.vet import drop_rejected, rejection_summary
from rtiacq.core.errors import CalibrationError, InputError
from rtiacq.core.lightfield import LightField


@dataclass(frozen=True)
class CalibrationOptions:
    """What ``rtiacq calibrate`` lets the user choose (CLI.md)."""

    spheres: tuple[Sphere, ...] | None = None
    sphere_kind: str = "black"
    light_model: str = "auto"
    focal_mm: float | None = None
    sensor_width_mm: float | None = None
    dome_radius_mm: float | None = None
    mm_per_px: float | None = None
    align: str = "auto"
    drift_threshold_px: float = 0.25
    max_tilt_deg: float = 50.0
    grid: int = 17
    white: str = "none"
    white_regions: tuple[tuple[int, int, int, int], ...] = ()
    dark_frame: str | None = None
    write_stack: bool = False
    white_frames: str | None = None
    memory_budget_mb: float | None = None


@dataclass(frozen=True)
class Step:
    name: str
    done: bool
    reason: str
    seconds: float = 0.0


@dataclass(frozen=True)
class CalibrationResult:
    """Everything INTERFACES.md §3 serialises.

    ``sphere_directions`` (S, N, 3) NaN where missing; ``sphere_uncertainty_deg`` (S, N);
    ``lights`` the fused per-frame estimate; ``lp_directions`` (N, 3) what ``lights.lp``
    holds (NaN rows for frames without light); ``positions`` for the near model.
    """

    frames: list[str]
    frame_paths: list[str]
    size_px: tuple[int, int]
    spheres: list[Sphere]
    highlights: list[list[Highlight]]
    sphere_directions: np.ndarray
    sphere_uncertainty_deg: np.ndarray
    lights: FusedLights
    light_flags: list[list[str]]
    model: ModelChoice
    positions: Positions | None
    lp_directions: np.ndarray
    lightfield: LightField
    alignment: dict
    intensity: dict
    no_light: list[str]
    steps: list[Step]
    mm_per_px: float | None = None
    notes: list[str] = field(default_factory=list)
    overlays: dict = field(default_factory=dict)
    disagreement: list = field(default_factory=list)
    rejected: list = field(default_factory=list)
    dark_linear: np.ndarray | None = None  # the subtracted dark frame, for --write-stack


def _timed(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    return out, time.perf_counter() - t0


class _Timer:
    def __init__(self) -> None:
        self.t0 = time.perf_counter()

    def __call__(self) -> float:
        t = time.perf_counter() - self.t0
        self.t0 = time.perf_counter()
        return t


def _check_white_regions(regions, size_px: tuple[int, int]) -> None:
    w, h = size_px
    for u, v, rw, rh in regions:
        if u < 0 or v < 0 or u + rw > w or v + rh > h:
            raise InputError(f"--white-region {u},{v},{rw},{rh} reaches outside the {w}x{h} "
                             f"frames; give x,y,w,h inside them")


def calibrate(mlic, options: CalibrationOptions | None = None, *, out=None,
              lp=None, space: str = "auto", report: bool = True,
              progress=None) -> CalibrationResult:
    """Find spheres and lights of an MLIC and build its light field.

    Parameters
    ----------
    mlic : an input folder (path), an ``MLIC`` (``frames``, ``native(i)``), an ``InputSet``
        (``frame_paths``) or a list of frame paths.
    options : CalibrationOptions
    out : optional output folder: INTERFACES.md §3 files are written there atomically.
    lp, space : for a folder, as :func:`rtiacq.core.inputs.find_input`.
    progress : optional callable ``(done, total, what)`` called after each frame is
        decoded (``what`` = "decoding") and, with ``write_stack``, written ("writing").

    Raises
    ------
    CalibrationError
        No sphere found (hint: ``--spheres``), a sphere saturated in every frame.
    InputError
        Frames of different sizes, a corrupt frame.
    """
    opt = options or CalibrationOptions()
    input_folder = None
    lp_used = None
    if isinstance(mlic, (str, Path)):
        from rtiacq.core.inputs import find_input

        found = find_input(mlic, lp=lp, space=space)
        input_folder = str(found.folder)
        lp_used = None if found.lp_path is None else str(found.lp_path)
        mlic = found
    res = _calibrate(mlic, opt, progress=progress)
    if out is not None:
        from calibration.output import write_calibration

        if input_folder is None:
            input_folder = str(Path(res.frame_paths[0]).parent)
        writer = None
        if opt.write_stack:
            from calibration.stack_output import stack_writer

            writer = stack_writer(frame_source(mlic), res, progress=progress)
        write_calibration(res, out, input_folder=input_folder, lp_path=lp_used, report=report,
                          stack_writer=writer)
    return res


def _calibrate(mlic, opt: CalibrationOptions, *, progress=None) -> CalibrationResult:
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(max_workers=1)
    try:
        return _calibrate_in(mlic, opt, pool, progress=progress)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _calibrate_in(mlic, opt: CalibrationOptions, pool, *, progress=None) -> CalibrationResult:
    steps: list[Step] = []
    notes: list[str] = []
    tick = _Timer()
    names, paths, reader, encoding = frame_source(mlic)
    dark_name = dark_path = dark_linear = None
    if opt.dark_frame:
        names, paths, reader, dark_path, dark_linear = with_dark_frame(
            names, paths, reader, encoding, opt.dark_frame)
        dark_name = dark_path.name
    n = len(names)
    if n < 2:
        raise CalibrationError(f"{n} frame(s): calibration needs a stack of frames")
    budget = None if opt.memory_budget_mb is None else int(opt.memory_budget_mb * 1024**2)
    # a JPEG stack is decoded straight to luma, unless the dark frame is subtracted in RGB
    read = reader if dark_name else gray_reader(mlic, paths, reader)
    scan = scan_frames(read, n, encoding=encoding, names=names, progress=progress,
                       memory_budget_bytes=budget)
    _check_white_regions(opt.white_regions, scan.size_px)
    if opt.white_frames:  # a folder that cannot serve fails before the work, not after
        from calibration.white_frames import match_white_frames

        match_white_frames(opt.white_frames, names)
    steps.append(Step("decode", True, f"{n} frames {scan.size_px[0]}x{scan.size_px[1]} "
                      f"{encoding}, one pass; statistics at 1/{scan.scale}"
                      + ("; the full-resolution gray is memory-mapped on a temporary file "
                         "(over the memory budget)" if isinstance(scan.gray, np.memmap) else ""),
                      tick()))

    # --- alignment: measured in a worker thread while the spheres are found (numpy and
    # OpenCV release the GIL), joined before the highlights are turned into directions
    drift_job = None
    if opt.align == "off":
        alignment = {"measured_drift_px": None, "applied": False, "model": None,
                     "reason": "--align off", "warps": None}
        steps.append(Step("alignment", False, "--align off", tick()))
    else:
        drift_job = pool.submit(_timed, drift_report, scan, opt)
    shifts = np.zeros((n, 2))
    graph_raw = None
    cones: dict = {}  # rim cones (pinhole camera) by circle, silhouette and shifts

    # --- spheres (the camera model tells a rim from a mirrored horizon)
    f_px, lens_why = camera_focal_px(opt.focal_mm, opt.sensor_width_mm, paths,
                                     scan.size_px[0])
    if opt.spheres:
        spheres = renumber(list(opt.spheres))
        steps.append(Step("find_spheres", False, f"{len(spheres)} sphere(s) given "
                          f"({spheres[0].source})", tick()))
    else:
        spheres = find_spheres(scan, kind=opt.sphere_kind, f_px=f_px)
        if not spheres:
            raise CalibrationError(
                f"no reflective sphere found in the {n} frames (no highlight trail with a "
                f"circular rim)", hint="pass --spheres SPHERES.json or a .relight project")
        steps.append(Step("find_spheres", True, f"{len(spheres)} sphere(s) found from the "
                          f"highlight trails; rims fitted to sub-pixel on full-resolution "
                          f"crops", tick()))
    for s in spheres:
        if saturated_everywhere(scan, s):
            raise CalibrationError(
                f"sphere {s.id} at ({s.center_px[0]:.0f}, {s.center_px[1]:.0f}) is saturated "
                f"in every frame; nothing to locate", hint="shoot with a shorter exposure")

    # --- alignment joined: the highlights are searched where each frame's sphere sits
    if drift_job is not None:
        alignment, t_drift = drift_job.result()
        tick()  # the wait for the worker is part of measure_drift, already counted
        graph_over = alignment["applied"]  # before the rims' check
        shifts = alignment.pop("_shifts")
        graph_raw = alignment.pop("_raw")
        steps.append(Step("measure_drift", True, alignment["reason"], t_drift))
        if alignment["applied"]:
            shifts, rejected = verify_shifts(
                scan, spheres, shifts, opt.drift_threshold_px,
                outlines_px=sphere_outlines(scan, spheres, f_px, cache=cones, n=180))
            if rejected:
                alignment["reason"] += (f"; {rejected} shift(s) not confirmed by the "
                                        f"spheres' rims were not applied")
            if not np.any(shifts):
                alignment.update(applied=False, model=None, warps=None)
            else:
                alignment["warps"] = warps_from_shifts(shifts).tolist()
                if not opt.spheres and np.abs(graph_raw).max() > SMEAR_PX:
                    # the drift smears the rims in the stack statistics: find the spheres
                    # again on the stack seen registered by the measured drift
                    spheres, k = refit_registered(scan, spheres, graph_raw, f_px=f_px)
                    steps.append(Step("find_spheres_registered", k > 0,
                                      f"{k} of {len(spheres)} sphere(s) refitted on the stack "
                                      f"registered by the measured drift (max "
                                      f"{np.abs(graph_raw).max():.1f} px) where the rim fits "
                                      f"markedly better", tick()))
        else:
            shifts = np.zeros((n, 2))
        if not opt.spheres and not alignment["applied"] and np.abs(graph_raw).max() <= SMEAR_PX:
            # a stack that does not drift: the rims are read again clear of the contact
            # shadow (a quantile above the median would shrink a drifting stack's disc)
            spheres = refit_still(scan, spheres)
        steps.append(Step("registration", alignment["applied"],
                          ("highlights mapped to frame 1 by the measured shifts"
                           if alignment["applied"] else "not applied: " + alignment["reason"]),
                          tick()))

    # --- highlights
    s_count = len(spheres)
    # first pass at the graph's raw drifts when they exceed the dead band (good to ~1 px
    # where consistent: the lights from it only seed the refinement below)
    first = graph_raw if graph_raw is not None and alignment["applied"] else shifts
    all_hl: list[list[Highlight]] = sphere_highlights(scan, spheres, first, opt, f_px,
                                                      cones=cones)
    t_hl = tick()

    # --- per-sphere directions
    rims_px = first  # where the rim cones are read
    dirs, unc, normals = sphere_directions(spheres, all_hl, first, n, f_px, scan.size_px,
                                           cones=sphere_cones(scan, spheres, f_px, cache=cones,
                                                              shifts_px=rims_px))
    rejected = []
    if not opt.spheres:
        spheres, all_hl, (dirs, unc, normals), rejected = drop_rejected(
            spheres, all_hl, [dirs, unc, normals], dirs, normals=normals, scan=scan)
        s_count = len(spheres)
        if not spheres:
            raise CalibrationError(
                f"no reflective sphere found in the {n} frames: "
                f"{rejection_summary(rejected)}",
                hint="pass --spheres SPHERES.json or a .relight project")
        if rejected:
            steps.append(Step("vet_spheres", True, rejection_summary(rejected), tick()))
    n_found = int(np.isfinite(dirs[..., 0]).sum())
    tilts = "" if f_px is None else "; widened by half the off-axis angle: " + ", ".join(
        f"{search_tilt_deg(s, opt.max_tilt_deg, f_px, scan.size_px):.1f}°" for s in spheres)
    steps.append(Step("highlights", True, f"{n_found} of {s_count * n} sphere-frame highlights "
                      f"located (search disc tilt ≤ {opt.max_tilt_deg:g}°{tilts})", t_hl + tick()))
    steps.append(Step("perspective", f_px is not None, lens_why, 0.0))

    # --- fusion; the second pass (drift refined under these lights, affine check)
    fused = fuse_directions(dirs, unc, sphere_ids=[s.id for s in spheres],
                            usable=np.isfinite(dirs[..., 0]))
    if drift_job is not None and graph_raw is not None:
        def record(name: str, done: bool, reason: str) -> None:
            # a step taken again (registration) replaces the first pass's
            steps[:] = [st for st in steps if st.name != name]
            steps.append(Step(name, done, reason, tick()))

        placed = second_pass(scan, opt, SpherePass(spheres, all_hl, dirs, unc, normals, fused,
                                                   first, rims_px),
                             shifts, alignment=alignment, graph_raw=graph_raw,
                             graph_over=graph_over, names=names, f_px=f_px, cones=cones,
                             record=record)
        spheres, all_hl, fused = placed.spheres, placed.highlights, placed.fused
        dirs, unc, normals = placed.directions, placed.uncertainty_deg, placed.normals
        rims_px = placed.rims_px
    overlays = overlay_inputs(scan, spheres, f_px, cones, shifts_px=rims_px)

    # --- flags, model
    flags: list[list[str]] = [[] for _ in range(n)]
    for k, hl in enumerate(all_hl):
        for h in hl:
            if h.saturated:
                flags[h.frame].append(f"sphere {spheres[k].id} clipped")
            if h.on_rim:
                flags[h.frame].append(f"sphere {spheres[k].id} near the rim")
            if h.in_shadow:
                flags[h.frame].append(f"sphere {spheres[k].id} in shadow")
    requested = opt.light_model
    if requested in ("near", "affine") and s_count < (2 if requested == "near" else 3):
        raise CalibrationError(f"--light-model {requested} needs at least "
                               f"{2 if requested == 'near' else 3} spheres; {s_count} found",
                               hint="use --light-model directional")
    rays = light_rays(spheres, normals, dirs, scan.size_px) if s_count > 1 else None
    model = choose_light_model(dirs, unc, requested=requested,
                               meet_deg=None if rays is None else rays.median_residual_deg)
    steps.append(Step("light_model", True, f"{model.chosen}: {model.reason}", tick()))
    no_light = [names[i] for i in range(n) if not np.isfinite(fused.directions[i, 0])]
    disagreement = worst_frames(names, dirs, unc, fused, flags)
    for i in range(n):
        if not np.isfinite(fused.directions[i, 0]):
            flags[i].append("no light: every sphere in shadow")

    positions = None
    mm = opt.mm_per_px
    lit = np.isfinite(fused.directions[:, 0])
    if model.chosen == "near":
        positions = rays
        lf = near_field(positions, fused.directions, names, scan.size_px, opt.grid)
        ok = np.isfinite(positions.positions_px[:, 0])
        lp_dirs = np.full((n, 3), np.nan)
        lp_dirs[ok] = lp_directions_from_positions(positions.positions_px[ok])
        lp_dirs[~ok & lit] = fused.directions[~ok & lit]
        if mm is None and opt.dome_radius_mm:
            # the LEDs sit on the dome: its radius in mm over the median distance in px
            med_px = float(np.nanmedian(np.linalg.norm(positions.positions_px[ok], axis=1)))
            mm = float(opt.dome_radius_mm) / med_px
            notes.append(f"scale {mm:.5f} mm/px from --dome-radius {opt.dome_radius_mm:g} mm "
                         f"and the median light distance {med_px:.1f} px")
        steps.append(Step("positions", True, f"{int(ok.sum())} light positions by least-squares "
                          f"ray intersection over {s_count} spheres (median conditioning "
                          f"{float(np.nanmedian(positions.conditioning[ok])):.3g})", tick()))
        steps.append(Step("inverse_square", True, "1/d² factors from the 3D positions", 0.0))
    elif model.chosen == "affine":
        centres = np.array([s.center_px for s in spheres])
        lf = affine_lightfield(names, centres, dirs, scan.size_px, grid=opt.grid)
        lp_dirs = fused.directions.copy()
        steps.append(Step("positions", False, "affine per-pixel interpolation over the sphere "
                          "positions (RTITool)", tick()))
        steps.append(Step("inverse_square", False, "affine model has no positions", 0.0))
    else:
        lp_dirs = fused.directions.copy()
        fill = np.where(lit[:, None], fused.directions, np.array([0.0, 0.0, 1.0]))
        lf = LightField.constant(names, fill, scan.size_px, grid=opt.grid)
        steps.append(Step("positions", False, "directional model: lights at infinity", 0.0))
        steps.append(Step("inverse_square", False, "directional model: no falloff", 0.0))
    flat_doc, lf, done, why = flat_field_step(scan, opt, lf,
                                              positions if model.chosen == "near" else None,
                                              fused.directions, spheres=spheres,
                                              dark_linear=dark_linear)
    steps.append(Step("flat_field", done, why, tick()))
    steps.append(Step("dark_frame", dark_name is not None,
                      f"{dark_name} subtracted in linear light from every frame before any "
                      "measurement" if dark_name else "no dark frame given (--dark)", 0.0))
    intensity = {"flat_field": flat_doc, "inverse_square": model.chosen == "near",
                 "dark_frame": dark_name,
                 "dark_frame_path": None if dark_path is None else str(dark_path.resolve())}
    return CalibrationResult(
        frames=names, frame_paths=paths, size_px=scan.size_px, spheres=spheres,
        highlights=all_hl, sphere_directions=dirs, sphere_uncertainty_deg=unc, lights=fused,
        light_flags=flags, model=model, positions=positions, lp_directions=lp_dirs,
        lightfield=lf, alignment=alignment, intensity=intensity, no_light=no_light,
        steps=steps, mm_per_px=mm, notes=notes, overlays=overlays,
        disagreement=disagreement, rejected=rejected, dark_linear=dark_linear)
