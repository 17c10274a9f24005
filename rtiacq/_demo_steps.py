"""The demo's steps, in order. Each takes the :class:`DemoContext` and returns
``(result, error)`` strings for its table row."""

from __future__ import annotations

from typing import Any

import numpy as np


def simulate_step(ctx: Any) -> tuple[str, str]:
    from simulators.scene import SceneConfig, simulate

    n_lights = "49"
    cfg = SceneConfig(size_px=(ctx.size_px, ctx.size_px), lights=n_lights, spheres=2,
                      sphere_diameter_px=max(60, ctx.size_px // 7), material="multi",
                      format="jpg", seed=1)
    ctx.scene_dir = ctx.out / "scene"
    if ctx.scene_dir.exists():
        import shutil
        shutil.rmtree(ctx.scene_dir)
    ctx.truth = simulate(cfg, ctx.scene_dir)
    n = len(ctx.truth["lights"]["leds"])
    return (f"{n} frames {ctx.size_px}x{ctx.size_px}, 2 spheres -> {ctx.scene_dir}", "")


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


STEPS = [
    ("simulate", ["simulators.scene"], simulate_step),
]
