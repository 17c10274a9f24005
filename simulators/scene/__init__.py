"""The scene renderer that knows the truth (INTERFACES.md §2).

``SceneConfig`` → :func:`build_scene` (geometry once) → :func:`render_frame` (one frame,
linear light) or :func:`simulate` (the whole ``OUT`` folder with its truth);
:func:`read_truth` reads ``OUT/truth`` back.

Modules: ``config`` (options), ``heightfield`` (relief), ``materials``, ``layout``,
``lights`` (LEDs and the irradiance model), ``spheres`` and ``perspective`` (camera
models, highlights), ``shadows``, ``camera`` (noise, vignetting, drift), ``render``,
``truth``, ``writer``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator

from simulators.scene.config import SceneConfig, validate
from simulators.scene.render import Scene, build_scene, render_frame

__all__ = ["Scene", "SceneConfig", "build_scene", "read_truth", "render_frame", "simulate",
           "validate"]


def simulate(config: SceneConfig, out_dir: str | os.PathLike, *,
             progress: Callable[[Iterable, int, str], Iterator] | None = None) -> dict:
    """Render every frame of ``config`` into ``out_dir`` with its truth (atomically).

    See :func:`simulators.scene.writer.simulate`; returns the ``truth.json`` document.
    """
    from simulators.scene.writer import simulate as _simulate
    return _simulate(config, out_dir, progress=progress)


def read_truth(out_dir: str | os.PathLike, *, shadows: bool = False) -> dict:
    """Read ``out_dir/truth``; see :func:`simulators.scene.truth.read_truth`."""
    from simulators.scene.truth import read_truth as _read
    return _read(out_dir, shadows=shadows)
