"""The demo's steps, in order. Each takes the :class:`DemoContext` and returns
``(result, error)`` strings for its table row; ``STEPS`` lists them with the modules each
needs (a step whose modules are not built is shown as skipped)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from rtiacq.core.geometry import angle_between_deg

_SEED = 1


def _scene_config(ctx: Any, lights: str | int):
    from simulators.scene import SceneConfig

    return SceneConfig(size_px=(ctx.size_px, ctx.size_px), lights=lights, spheres=2,
                       sphere_diameter_px=max(60, ctx.size_px // 7), material="multi",
                       format="jpg", seed=_SEED)


def _fresh(path: Path) -> Path:
    if path.exists():
        shutil.rmtree(path)
    return path


def simulate_step(ctx: Any) -> tuple[str, str]:
    from simulators.scene import simulate

    ctx.scene_dir = _fresh(ctx.out / "scene")
    ctx.truth = simulate(_scene_config(ctx, "49"), ctx.scene_dir)
    # The same object under 20 other lights: held-out photographs for the relighting error.
    ctx.test_dir = _fresh(ctx.out / "test-lights")
    simulate(_scene_config(ctx, 20), ctx.test_dir)
    n = len(ctx.truth["lights"]["leds"])
    return (f"{n} frames {ctx.size_px}x{ctx.size_px} + 20 test frames, 2 spheres", "")


def calibrate_step(ctx: Any) -> tuple[str, str]:
    from calibration import calibrate

    out = _fresh(ctx.out / "calibrated")
    res = calibrate(ctx.scene_dir / "frames", out=out)
    ctx.calibration_dir = out
    true_dirs = np.array([led["direction"] for led in ctx.truth["lights"]["leds"]], float)
    est = np.asarray(res.lights.directions, float)
    ok = np.all(np.isfinite(est), axis=1)
    err = angle_between_deg(est[ok], true_dirs[ok])
    return (f"{len(res.spheres)} spheres found, {int(ok.sum())} lights, "
            f"model {res.model.chosen}",
            f"light error mean {err.mean():.2f} deg, max {err.max():.2f} deg")


def _fit_source(ctx: Any) -> Path:
    return ctx.calibration_dir if ctx.calibration_dir is not None else ctx.scene_dir


def _normal_error(ctx: Any, model) -> str:
    true_n = np.load(ctx.scene_dir / "truth" / "normals.npy")
    est = np.asarray(model.normals, np.float64)
    h, w = true_n.shape[:2]
    # The relief fills the centre; judge it there (spheres and patches sit at the edges).
    sl = (slice(h // 4, 3 * h // 4), slice(w // 4, 3 * w // 4))
    err = angle_between_deg(est[sl].reshape(-1, 3), true_n[sl].reshape(-1, 3).astype(np.float64))
    return f"normal error mean {np.nanmean(err):.2f} deg (object centre)"


def fit_normals_step(ctx: Any) -> tuple[str, str]:
    from rtiacq.fit.fitting import FitOptions
    from rtiacq.pipeline import fit_folder

    out = _fresh(ctx.out / "models" / "normals")
    model = fit_folder(_fit_source(ctx), "normals", out,
                       options=FitOptions(robust="mu-sigma"))
    ctx.models["normals"] = out
    return (f"photometric stereo (robust) -> {out}", _normal_error(ctx, model))


def _test_set(ctx: Any) -> tuple[list[str], np.ndarray, list[np.ndarray]]:
    """The held-out photographs (decoded on first use, then kept for the other models)."""
    if ctx.test_set is None:
        from rtiacq.core.imageio import read_float
        from rtiacq.core.inputs import find_input

        test = find_input(ctx.test_dir)
        ctx.test_set = ([Path(p).name for p in test.frame_paths], test.directions,
                        [read_float(p, space="srgb") for p in test.frame_paths])
    return ctx.test_set


def _relight_psnr(ctx: Any, model) -> str:
    from rtiacq.evaluate import evaluate_model

    names, directions, photos = _test_set(ctx)
    ev = evaluate_model(model, photos, directions, names, space="srgb")
    return f"held-out PSNR {ev.mean_psnr_db:.2f} dB, SSIM {ev.mean_ssim:.3f} (20 lights)"


def _fit_rti(ctx: Any, name: str) -> tuple[str, str]:
    from rtiacq.pipeline import fit_folder

    out = _fresh(ctx.out / "models" / name)
    model = fit_folder(_fit_source(ctx), name, out)
    ctx.models[name] = out
    return (f"{name} model folder -> {out}", _relight_psnr(ctx, model))


def fit_hsh_step(ctx: Any) -> tuple[str, str]:
    return _fit_rti(ctx, "hsh3")


def fit_ptm_step(ctx: Any) -> tuple[str, str]:
    return _fit_rti(ctx, "ptm")


def fit_rbf_step(ctx: Any) -> tuple[str, str]:
    if ctx.quick:
        return ("skipped with --quick", "")
    return _fit_rti(ctx, "rbf")


def export_step(ctx: Any) -> tuple[str, str]:
    from rtiacq.fit.model_folder import read_model_folder
    from rtiacq.pipeline import export_model

    written: list[str] = []
    plan = [("hsh3", "web"), ("hsh3", "rti"), ("ptm", "ptm"), ("normals", "normals")]
    for name, fmt in plan:
        if name not in ctx.models:
            continue
        model = read_model_folder(ctx.models[name])
        written += export_model(model, fmt, _fresh(ctx.out / "export" / f"{name}-{fmt}"))
    size_mb = sum(_size(Path(p)) for p in written) / 1e6
    return (f"{len(written)} exports ({size_mb:.1f} MB): "
            + ", ".join(Path(p).name for p in written), "")


def _size(p: Path) -> int:
    if p.is_dir():
        return sum(f.stat().st_size for f in p.rglob("*") if f.is_file())
    return p.stat().st_size if p.exists() else 0


STEPS = [
    ("simulate", ["simulators.scene"], simulate_step),
    ("calibrate", ["calibration.entry"], calibrate_step),
    ("fit normals", ["rtiacq.pipeline"], fit_normals_step),
    ("fit ptm", ["rtiacq.pipeline"], fit_ptm_step),
    ("fit hsh3", ["rtiacq.pipeline"], fit_hsh_step),
    ("fit rbf", ["rtiacq.pipeline"], fit_rbf_step),
    ("export", ["rtiacq.export"], export_step),
]
