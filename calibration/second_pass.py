"""Calibration's second pass: the drift refined under the lights of the first pass, the
affine check, and the highlights and directions again where the spheres then sit.

The first pass places each frame's highlights by the graph's drifts (good to ~1 px where
consistent); its lights are only good enough to predict every frame's shading, which the
refinement (:func:`calibration.drift_use.refine_with_lights`) matches to measure the drift
again, sub-pixel, and :func:`calibration.affine_use.affine_stage` in eight more squares.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from calibration.affine_use import affine_stage
from calibration.drift_use import MIN_MATCH, decide_refined, refine_with_lights
from calibration.highlights import Highlight
from calibration.lights import FusedLights, choose_light_model, fuse_directions
from calibration.near import light_rays, near_field
from calibration.per_sphere import sphere_directions, sphere_highlights
from calibration.register import warps_from_shifts
from calibration.rim_drift import rims_for_untrusted, rims_in_every_frame
from calibration.scan import StackScan
from calibration.silhouette import sphere_cones, sphere_outlines
from calibration.spheres import Sphere, refit_registered, refit_still

# a drift above this (px) smears the spheres' rims in the stack statistics: they are
# found again on the stack registered by the measured drift
SMEAR_PX = 1.0

# a refinement under the provisional near field whose median match is below this is tried
# again with one direction per frame: a wrong field mispredicts everything (the rolled stone
# of tests/calibration/test_affine.py, whose first pass read near lights: −0.06), while a
# scene that is not Lambertian still matches about half (the metal coin: 0.54) and another
# refinement would not help it (0.5 s of the coin's 9 s)
_WRONG_FIELD_MATCH = 0.3

# a sphere refitted on the stack registered by the refined drift replaces the earlier fit
# where its rim RMS is below this times the earlier one's (a credible refinement), or below
# _REFIT_GAIN (the graph's drift again: a wrong drift must not move a good sphere)
_TRUSTED_REFIT_GAIN = 1.25
_REFIT_GAIN = 0.8

# the graph's readings seed the refinement alone when at least this fraction of its frames
# were consistent (:func:`_other_starts`)
_CONSISTENT_GRAPH = 2.0 / 3.0


@dataclass(frozen=True)
class SpherePass:
    """The spheres, their highlights and directions at one placement of the frames;
    ``shifts_px`` (N, 2): the drift the highlights were searched at (a similarity per frame
    maps them instead when the second pass registers one); ``rims_px``: the drift the rim
    cones were read at, ``shifts_px`` or each sphere's own (S, N, 2) after a similarity."""

    spheres: list[Sphere]
    highlights: list[list[Highlight]]
    directions: np.ndarray
    uncertainty_deg: np.ndarray
    normals: np.ndarray
    fused: FusedLights
    shifts_px: np.ndarray
    rims_px: np.ndarray


def directions_pass(scan: StackScan, spheres: list[Sphere], highlights, shifts_px, f_px,
                    cones: dict, *, warps=None, offsets_px=None) -> SpherePass:
    """Per-sphere directions of ``highlights`` mapped by ``shifts_px`` (or ``warps``) and
    their fusion. ``offsets_px`` (S, N, 2): where the affine maps put each sphere, which
    is where its rim cone is read (the translation otherwise)."""
    n = scan.n_frames
    seen = shifts_px if offsets_px is None else offsets_px
    dirs, unc, normals = sphere_directions(spheres, highlights, shifts_px, n, f_px,
                                           scan.size_px, warps=warps,
                                           cones=sphere_cones(scan, spheres, f_px, cache=cones,
                                                              shifts_px=seen))
    fused = fuse_directions(dirs, unc, sphere_ids=[s.id for s in spheres],
                            usable=np.isfinite(dirs[..., 0]))
    return SpherePass(spheres, highlights, dirs, unc, normals, fused, shifts_px, seen)


def _rims_where_unvouched(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                          refined, graph_raw: np.ndarray, alignment: dict,
                          f_px: float | None, cones: dict, *, refit: bool = True
                          ) -> tuple[np.ndarray, list[Sphere]]:
    """The frames no scene measurement vouches for, shifted as their spheres' rims moved
    (:func:`calibration.rim_drift.rims_for_untrusted`): with a credible refinement, the
    frames that match their prediction poorly (NCC below ``MIN_MATCH``; one untrusted for
    its misfit alone still matches, and its rims can be worse: a 13.5° frame of four 15.7 px
    spheres, matched at 0.953 and 0.09 px off, read 1.62 px off on every rim); without one
    (a scene not Lambertian) every frame, where the rims' check says the stack drifts and
    the rims can be read (:func:`_rims_throughout`), else the frames whose graph reading
    (more than 1 px) was left unused, searched around it. Returns the shifts and the
    spheres (fitted again on the stack the rims register, unless ``refit`` is False)."""
    if not refined.credible and alignment["applied"]:
        read = _rims_throughout(scan, spheres, shifts, alignment, f_px, cones, refit=refit)
        if read is not None:
            return read
    if refined.credible:
        if not alignment["applied"]:
            return shifts, spheres
        check = ~(refined.match >= MIN_MATCH)  # NaN (no light) is checked too
        start, what = None, "matching their prediction poorly"
    else:
        check = np.hypot(*(graph_raw - shifts).T) > 1.0
        start, what = graph_raw, "whose graph measurement was not used"
    if len(spheres) < 2 or not np.any(check[1:]):  # nothing to read: no cone outlines
        return shifts, spheres
    out, replaced = rims_for_untrusted(
        scan, spheres, shifts, check, start,
        outlines_px=sphere_outlines(scan, spheres, f_px, cache=cones, n=180,
                                    shifts_px=shifts))
    if replaced.size:
        measured = np.array(alignment["measured_drift_px"], np.float64)
        measured[replaced] = out[replaced]
        alignment.update(
            measured_drift_px=measured.round(4).tolist(), applied=True, model="translation",
            warps=warps_from_shifts(out).tolist(),
            reason=alignment["reason"] + f"; {replaced.size} frame(s) {what} shifted as "
            "their spheres' rims moved")
    return out, spheres


def _other_starts(scan: StackScan, spheres: list[Sphere], refined, graph_raw: np.ndarray,
                  used_px: np.ndarray, alignment: dict, lights: np.ndarray, field):
    """The refinement under the lights started elsewhere than at the graph's raw readings,
    where those may mislead it: from the readings the checks kept when it was not credible,
    and also from no drift at all when the graph found a third of its frames or more
    inconsistent (a stationary 512 px stack read 2-29 px there: started from it, the
    refinement settled 0.1-0.2 px off for most frames and 2 px for some). The credible
    result that matches its predictions best (median) is kept. A refinement that is not
    credible but still matches about half (:data:`_WRONG_FIELD_MATCH`) is a scene that is
    not Lambertian: no other start would help it (the metal coin, 1.7 s)."""
    if (refined is not None and not refined.credible
            and float(np.nanmedian(refined.match)) >= _WRONG_FIELD_MATCH):
        return refined
    starts = []
    if refined is None or not refined.credible:
        starts.append(used_px)
    if np.mean(alignment["reliable"]) < _CONSISTENT_GRAPH:
        starts.append(np.zeros_like(used_px))
    best = refined
    tried = [graph_raw]
    for start in starts:
        if any(np.hypot(*(start - t).T).max() <= 1.0 for t in tried):
            continue  # (nearly) a start already tried
        tried.append(start)
        again = refine_with_lights(scan, spheres, start, lights, lightfield=field)
        if again is None or not again.credible:
            continue
        if (best is None or not best.credible
                or np.nanmedian(again.match) > np.nanmedian(best.match)):
            best = again
    return best


#: rounds of reading the rims and fitting the spheres again on the stack they register
_RIM_ROUNDS = 3


def _rims_throughout(scan: StackScan, spheres: list[Sphere], shifts: np.ndarray,
                     alignment: dict, f_px: float | None, cones: dict, *, refit: bool = True
                     ) -> tuple[np.ndarray, list[Sphere]] | None:
    """Every frame's shift read from its spheres' rims
    (:func:`calibration.rim_drift.rims_in_every_frame`), then the spheres fitted again on
    the stack those shifts register and the rims read again against them, until the shifts
    settle (0.05 px) or :data:`_RIM_ROUNDS` rounds: the spheres were fitted on the stack
    registered by the graph's shifts, and a rim is read against where its sphere was
    fitted. Sweep scene 2_1 (four 125 px chrome spheres on a wood relief, drifting 4.4 px):
    fused lights 2.95° mean with the graph's shifts, 1.44° after one round, 0.17° after
    three. None where the rims cannot be read in enough frames; a later round that cannot
    keeps the round before."""
    out = None
    for rnd in range(_RIM_ROUNDS):
        if rnd and refit:
            spheres, _k = refit_registered(scan, spheres, out, search=False, gain=_REFIT_GAIN)
        last = shifts if out is None else out
        now = rims_in_every_frame(scan, spheres, last, outlines_px=sphere_outlines(
            scan, spheres, f_px, cache=cones, n=180, shifts_px=last))
        if now is None:
            break
        out = now
        if np.abs(out - last).max() < 0.05:
            break
    if out is None:
        return None
    alignment.update(
        measured_drift_px=out.round(4).tolist(), applied=True, model="translation",
        warps=warps_from_shifts(out).tolist(),
        reason=alignment["reason"] + "; every frame shifted as its spheres' rims moved (the "
        "refinement could not vouch for the graph's shifts)")
    return out, spheres


def second_pass(scan: StackScan, opt, first: SpherePass, used_px: np.ndarray, *,
                alignment: dict, graph_raw: np.ndarray, graph_over: bool, names: list[str],
                f_px: float | None, cones: dict,
                record: Callable[[str, bool, str], None]) -> SpherePass:
    """Refine the drift under ``first``'s lights (whenever the graph read more than the
    dead band, confirmed by the rims or not: a drift under ~1.5 px is within the graph's
    own bias; or when ``--align affine`` asks), decide again, check for a roll or zoom, and
    map the highlights again. ``used_px``: the shifts the rims' check left. Updates
    ``alignment``; ``record(name, done, reason)`` notes the steps taken."""
    refined = field = None
    spheres = first.spheres
    if graph_over or opt.align == "affine":
        # near lights: the prediction uses each pixel's light (the provisional field)
        if len(spheres) >= 2 and opt.light_model in ("auto", "near"):
            rays = light_rays(spheres, first.normals, first.directions, scan.size_px)
            if choose_light_model(first.directions, first.uncertainty_deg,
                                  requested=opt.light_model,
                                  meet_deg=rays.median_residual_deg).chosen == "near":
                field = near_field(rays, first.fused.directions, names, scan.size_px,
                                   opt.grid)
        refined = refine_with_lights(scan, spheres, graph_raw, first.fused.directions,
                                     lightfield=field)
        if (field is not None and refined is not None and not refined.credible
                and float(np.nanmedian(refined.match)) < _WRONG_FIELD_MATCH):
            # the provisional near field rests on the first pass's highlights, placed at
            # the graph's drifts: where those are far off, so is the field
            field = None
            refined = refine_with_lights(scan, spheres, graph_raw, first.fused.directions)
        refined = _other_starts(scan, spheres, refined, graph_raw, used_px, alignment,
                                first.fused.directions, field)
    shifts = used_px
    if refined is not None:
        shifts = decide_refined(alignment, refined, used_px, opt.drift_threshold_px)
        shifts, spheres = _rims_where_unvouched(scan, spheres, shifts, refined, graph_raw,
                                                alignment, f_px, cones,
                                                refit=not opt.spheres)
        if not opt.spheres and np.abs(shifts).max() > SMEAR_PX:
            # shifts checked against the calibrated lights register the rims better than
            # the graph's did, though its own smear may have fitted them as regularly (a
            # 60 px sphere left 0.6 px off, RMS 0.046 against 0.043 px): the new fit
            # stands unless its rim is markedly rougher
            spheres, _k = refit_registered(scan, spheres, shifts, search=False,
                                           gain=_TRUSTED_REFIT_GAIN if refined.credible
                                           else _REFIT_GAIN)
    out = first
    highlights = first.highlights
    if np.abs(shifts - first.shifts_px).max() > 0.5:  # the spheres sit elsewhere: again
        highlights = sphere_highlights(scan, spheres, shifts, opt, f_px, cones=cones)
    if refined is not None or np.any(shifts != first.shifts_px):
        out = directions_pass(scan, spheres, highlights, shifts, f_px, cones)
    if refined is None:
        return out
    record("refine_drift", True, alignment["reason"])
    moved = None if opt.align == "translation" else affine_stage(
        scan, out.spheres, refined, out.fused.directions, alignment, lightfield=field,
        asked=opt.align == "affine", refit=not opt.spheres,
        threshold_px=opt.drift_threshold_px)
    if moved is not None:  # each sphere searched where the roll/zoom put it
        spheres, offsets, warps = moved
        highlights = sphere_highlights(scan, spheres, offsets, opt, f_px, cones=cones)
        out = directions_pass(scan, spheres, highlights, shifts, f_px, cones, warps=warps,
                              offsets_px=offsets)
    if "affine" in alignment:
        record("affine", moved is not None, alignment["affine"])
    if refined.credible and not alignment["applied"] and not opt.spheres:
        # the stack is measured not to drift: the rims are read again clear of the
        # contact shadow, and the highlights measured against them
        still = refit_still(scan, out.spheres)
        if still != out.spheres:
            out = directions_pass(scan, still, out.highlights, out.shifts_px, f_px, cones)
    record("registration", alignment["applied"],
           (f"highlights mapped to frame 1 by the "
            f"{'affine maps' if moved is not None else 'refined shifts'}"
            if alignment["applied"] else "not applied: " + alignment["reason"]))
    return out
