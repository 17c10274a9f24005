"""Stress benchmark: calibration on random simulated scenes, judged against their truth.

``python -m rtiacq.bench stress [--scenes N] [--seed S] [--keep DIR] [--jsonl FILE]``

Each scene draws its options at random (seeded, so a run can be repeated): sphere count,
diameter and kind (black or chrome), base material, directional or near lights, drift, an
orthographic or a pinhole camera (35–105 mm), spheres that mirror the lit plane, vignetting,
LED spread and ambient light. It is rendered by the simulator and calibrated with default
options, as a user who gives nothing would. Reported per scene: the spheres found against
the true ones (with the largest centre and radius errors, against the circle of each
sphere's visible outline: :func:`visible_circle_px`), the light error of every found
sphere against the direction that sphere truly sees (lights at ≥ 10° elevation), the fused
lights' error for directional scenes, the model chosen (counted where two or more spheres
were found) and the calibration time as a ratio to the render time of the same scene.

With ``--keep DIR`` the scenes stay in ``DIR/<seed>_<k>`` and a later run with the same
seed calibrates them again without rendering (the way to compare two versions of the code).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import nullcontext
from dataclasses import asdict
from itertools import repeat
from pathlib import Path

import numpy as np

from rtiacq.bench._timing import print_table
from rtiacq.core.geometry import angle_between_deg

#: Lights at or above this elevation are scored; grazing ones are reported apart by the
#: calibration itself.
MIN_ELEVATION_DEG = 10.0


def random_scene(seed: int, index: int, *, size_px: tuple[int, int] | None = None):
    """The ``index``-th random :class:`SceneConfig` of run ``seed`` (always valid)."""
    from simulators.scene.config import MATERIAL_NAMES, SceneConfig

    rng = np.random.default_rng([seed, index])
    if size_px is None:
        size_px = [(640, 640), (800, 600), (1024, 768)][int(rng.integers(3))]
    w, h = size_px
    spheres = int(rng.integers(1, 5))
    d_max = min(160.0, min(w, h) / 4)
    diameter = float(np.exp(rng.uniform(np.log(min(30.0, d_max)), np.log(d_max))))
    perspective = rng.random() < 0.4
    near = rng.random() < 0.4
    drift = rng.random() < 0.4
    return SceneConfig(
        size_px=(w, h),
        lights=["49", 36, 48][int(rng.integers(3))],
        spheres=spheres,
        sphere_diameter_px=round(diameter, 1),
        sphere_kind="chrome" if rng.random() < 0.35 else "black",
        material=[*MATERIAL_NAMES, "multi"][int(rng.integers(len(MATERIAL_NAMES) + 1))],
        near_radius=round(float(rng.uniform(1.5, 6.0)), 2) if near else None,
        drift_px=round(float(rng.uniform(0.5, 6.0)), 2) if drift else 0.0,
        focal_mm=float(rng.choice([35.0, 50.0, 85.0, 105.0])) if perspective else None,
        mm_per_px=round(float(np.exp(rng.uniform(np.log(0.03), np.log(0.2)))), 4),
        relief_mm=round(float(rng.uniform(0.5, 4.0)), 2),
        sphere_reflections=bool(rng.random() < 0.3),
        vignetting=bool(rng.random() < 0.3),
        led_spread_pct=10.0 if rng.random() < 0.3 else 0.0,
        ambient=0.02 if rng.random() < 0.2 else 0.0,
        seed=index,
    )


def visible_circle_px(sphere_truth: dict, truth: dict) -> tuple[tuple[float, float], float]:
    """The circle a detector should find for one true sphere: its centre and radius, or,
    under a pinhole camera, the circle fitted to its outline (the grazing rays' cone, an
    ellipse elongated off axis and larger than the truth's f·r/d ``radius_px``)."""
    from calibration.circle import fit_circle_kasa
    from calibration.silhouette import SphereCone, cone_outline_px
    from calibration.spheres import Sphere

    cam = truth.get("camera") or {}
    centre, radius = tuple(sphere_truth["center_px"]), float(sphere_truth["radius_px"])
    if cam.get("model") != "perspective":
        return centre, radius
    c = np.asarray(sphere_truth["center_mm"], np.float64)  # resting on z = 0: z is r
    half = math.asin(c[2] / math.dist(c, (0.0, 0.0, cam["distance_mm"])))
    rr = cone_outline_px(SphereCone(centre, half, 0.0), Sphere(0, centre, radius),
                         tuple(truth["size_px"]), cam["focal_px"], n=360)
    ang = np.linspace(0.0, 2 * np.pi, len(rr), endpoint=False)
    cu, cv, r = fit_circle_kasa(np.column_stack([centre[0] + rr * np.cos(ang),
                                                 centre[1] + rr * np.sin(ang)]))
    return (cu, cv), r


def score(res, truth: dict) -> dict:
    """Errors of one calibration against its scene's truth (see the module docstring)."""
    true_dirs = np.array([led["direction"] for led in truth["lights"]["leds"]])
    scored = np.degrees(np.arcsin(np.clip(true_dirs[:, 2], -1, 1))) >= MIN_ELEVATION_DEG
    found, errs, missing, centre_px, radius_px = 0, [], 0, [0.0], [0.0]
    for k, sph in enumerate(res.spheres):
        ts = min(truth["spheres"], key=lambda t: math.dist(t["center_px"], sph.center_px))
        if math.dist(ts["center_px"], sph.center_px) > 0.5 * ts["radius_px"]:
            continue
        found += 1
        seen_px, seen_r = visible_circle_px(ts, truth)
        centre_px.append(math.dist(seen_px, sph.center_px))
        radius_px.append(sph.radius_px - seen_r)
        e = angle_between_deg(res.sphere_directions[k], np.array(ts["directions"]))[scored]
        missing += int(np.sum(~np.isfinite(e)))
        errs.append(e[np.isfinite(e)])
    e = np.concatenate(errs) if errs else np.array([])
    row = {"spheres": f"{found}/{len(truth['spheres'])}", "all_found":
           found == len(truth["spheres"]) and len(res.spheres) == found,
           "extra": len(res.spheres) - found, "missing_lights": missing,
           "mean_deg": float(e.mean()) if e.size else math.nan,
           "max_deg": float(e.max()) if e.size else math.nan,
           "fused_mean_deg": math.nan, "fused_max_deg": math.nan,
           "centre_err_px": round(max(centre_px), 3),
           "radius_err_px": round(max(radius_px, key=abs), 3),
           "model": res.model.chosen,
           "true_model": "directional" if truth["lights"]["kind"] == "directional" else "near"}
    if row["true_model"] == "directional":
        f = angle_between_deg(res.lights.directions, true_dirs)[scored]
        f = f[np.isfinite(f)]
        if f.size:
            row["fused_mean_deg"], row["fused_max_deg"] = float(f.mean()), float(f.max())
    return row


def run_scene(seed: int, index: int, keep: Path | None, size_px=None) -> dict:
    """Render (unless kept from an earlier run), calibrate and score one scene."""
    from calibration.entry import calibrate
    from rtiacq.core.errors import RtiacqError
    from simulators.scene import simulate

    cfg = random_scene(seed, index, size_px=size_px)
    name = f"{seed}_{index}"
    with nullcontext(keep) if keep is not None else tempfile.TemporaryDirectory() as where:
        folder = Path(where) / name
        t_render = math.nan
        if not (folder / "truth" / "truth.json").is_file():
            t0 = time.perf_counter()
            simulate(cfg, folder)
            t_render = time.perf_counter() - t0
        truth = json.loads((folder / "truth" / "truth.json").read_text())
        t0 = time.perf_counter()
        try:
            res = calibrate(folder, report=False)
        except RtiacqError as exc:
            row = {"spheres": f"0/{len(truth['spheres'])}", "all_found": False,
                   "error": str(exc).splitlines()[0]}
        else:
            row = score(res, truth)
        t_cal = time.perf_counter() - t0
    return {"scene": name, **row, "calibrate_s": round(t_cal, 2),
            "ratio_to_render": None if math.isnan(t_render) else round(t_cal / t_render, 3),
            "config": {k: v for k, v in asdict(cfg).items() if k in _DRAWN}}


_DRAWN = ("size_px", "lights", "spheres", "sphere_diameter_px", "sphere_kind", "material",
          "near_radius", "drift_px", "focal_mm", "mm_per_px", "relief_mm",
          "sphere_reflections", "vignetting", "led_spread_pct", "ambient")


def summary(rows: list[dict]) -> dict:
    """Counts over a run: found, within 0.5°/2° (mean/max), within 2° mean, over 10°."""
    ok = [r for r in rows if r.get("all_found")]
    means = [r["mean_deg"] for r in ok if r["mean_deg"] == r["mean_deg"]]
    # one sphere cannot tell near lights from directional ones
    model_rows = [r for r in rows if "model" in r and int(r["spheres"].split("/")[0]) >= 2]
    return {
        "scenes": len(rows),
        "all_found": len(ok),
        "within_0.5_2": sum(r["mean_deg"] <= 0.5 and r["max_deg"] <= 2.0 for r in ok),
        "mean_le_2": sum(m <= 2.0 for m in means),
        "over_10": sum(not r.get("mean_deg", math.inf) <= 10.0 for r in rows),
        "median_mean_deg": round(float(np.median(means)), 3) if means else None,
        "model_right": f"{sum(r['model'] == r['true_model'] for r in model_rows)}"
                       f"/{len(model_rows)}",
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rtiacq.bench stress",
                                 description="Calibration on random simulated scenes against "
                                 "their truth.")
    ap.add_argument("--scenes", type=int, default=40, help="how many scenes (default 40)")
    ap.add_argument("--seed", type=int, default=2, help="run seed (default 2)")
    ap.add_argument("--first", type=int, default=0, help="index of the first scene")
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR",
                    help="keep the scenes here and reuse those already rendered")
    ap.add_argument("--size", default=None, metavar="WxH", help="one frame size for all")
    ap.add_argument("--jsonl", type=Path, default=None, metavar="FILE",
                    help="also write one JSON line per scene and the summary")
    ap.add_argument("--jobs", type=int, default=1, help="scenes run at once (default 1)")
    ap.add_argument("--json", action="store_true", help="print JSON lines instead of a table")
    args = ap.parse_args(argv)
    size = None if args.size is None else tuple(int(x) for x in args.size.lower().split("x"))
    if args.keep is not None:
        args.keep.mkdir(parents=True, exist_ok=True)
    rows = []
    indices = range(args.first, args.first + args.scenes)
    jobs = (repeat(args.seed), indices, repeat(args.keep), repeat(size))
    with ProcessPoolExecutor(max_workers=args.jobs) if args.jobs > 1 else nullcontext() as pool:
        for row in (pool.map(run_scene, *jobs) if pool else map(run_scene, *jobs)):
            rows.append(row)
            print(json.dumps(row) if args.json else _line(row), flush=True)
    summ = summary(rows)
    if args.jsonl is not None:
        args.jsonl.write_text("".join(json.dumps(r) + "\n" for r in [*rows, {"summary": summ}]))
    if args.json:
        print(json.dumps({"summary": summ}))
    else:
        print_table([summ], list(summ))
    return 0


def _line(row: dict) -> str:
    c = row["config"]
    what = (f"{c['spheres']}x{c['sphere_diameter_px']:g}px {c['sphere_kind']} {c['material']}"
            f"{' near' if c['near_radius'] else ''}{' f' + str(c['focal_mm']) if c['focal_mm'] else ''}"
            f"{' drift' if c['drift_px'] else ''}{' refl' if c['sphere_reflections'] else ''}")
    if "error" in row:
        return f"{row['scene']:>6}  {what:<48} error: {row['error']}"
    return (f"{row['scene']:>6}  {what:<48} spheres {row['spheres']}  mean {row['mean_deg']:.3f}°"
            f"  max {row['max_deg']:.3f}°  {row['model']}  {row['calibrate_s']:.1f} s")
