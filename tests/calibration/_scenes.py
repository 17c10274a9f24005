"""Simulated scenes shared by the calibration tests (rendered once per session)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

_CACHE: dict[tuple, Path] = {}


def scene(tmp_factory, **cfg) -> Path:
    """Render ``SceneConfig(**cfg)`` once per session; returns the folder."""
    from simulators.scene import simulate
    from simulators.scene.config import SceneConfig

    key = tuple(sorted(cfg.items()))
    if key not in _CACHE:
        out = tmp_factory.mktemp("scene") / "sim"
        simulate(SceneConfig(**cfg), out)
        _CACHE[key] = out
    return _CACHE[key]


def truth(folder: Path) -> dict:
    return json.loads((folder / "truth" / "truth.json").read_text())


def angle_deg(a, b) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def true_directions(t: dict) -> np.ndarray:
    """(N, 3) the truth's light directions, one per frame."""
    return np.array([led["direction"] for led in t["lights"]["leds"]])


def light_error_deg(res, t: dict) -> np.ndarray:
    """(N,) angle between a calibration's fused light directions and the truth's."""
    return angle_deg(res.lights.directions, true_directions(t))


def true_sphere(t: dict, center_px) -> dict:
    return min(t["spheres"], key=lambda s: np.hypot(s["center_px"][0] - center_px[0],
                                                     s["center_px"][1] - center_px[1]))


# a synthetic stack for rim fits: a dark disc, its background level per frame
DISC_CENTRE = (60.3, 58.7)
DISC_RADIUS = 30.0


def disc_stack(levels: list[float], *, size: int = 120, sigma_px: float = 0.7,
               disc: float = 1000.0) -> np.ndarray:
    """(N, size, size, 3) uint16 linear frames: a dark disc (level ``disc``) on a flat
    background at each of ``levels`` (clipped at 65535), its edge blurred by a Gaussian."""
    from scipy.special import erf

    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64)
    rho = np.hypot(xx - DISC_CENTRE[0], yy - DISC_CENTRE[1]) - DISC_RADIUS
    outside = 0.5 * (1.0 + erf(rho / (np.sqrt(2.0) * sigma_px)))
    frames = [np.clip(disc + (b - disc) * outside, 0, 65535) for b in levels]
    return np.repeat(np.round(np.array(frames))[..., None], 3, axis=-1).astype(np.uint16)
