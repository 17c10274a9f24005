"""`simulate`: render every frame into ``OUT`` with its truth (INTERFACES.md §2), atomically."""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np

from rtiacq.core.atomic import atomic_dir
from rtiacq.core.colour import linear_to_srgb
from rtiacq.core.imagefacts import lens_exif
from rtiacq.core.imagewrite import write_image
from rtiacq.core.jsonio import write_json
from rtiacq.core.lightfield import write_lightfield
from rtiacq.core.lp import write_lp
from simulators.scene.config import SceneConfig
from simulators.scene.render import Scene, build_scene, render_frame_with_mask
from simulators.scene.truth import frame_names, lightfield_truth, truth_doc

Progress = Callable[[Iterable, int, str], Iterator]


@functools.cache
def _srgb8_lut() -> np.ndarray:
    """16-bit linear code → 8-bit sRGB code (exact curve, rounded); built once."""
    x = np.arange(65536, dtype=np.float64) / 65535.0
    return np.rint(linear_to_srgb(x) * 255.0).astype(np.uint8)


def encode_frame(img: np.ndarray, fmt: str) -> np.ndarray:
    """Linear float32 (H, W, 3) → the stored pixels: 8-bit sRGB (``jpg``) or 16-bit linear.

    Values are clipped to [0, 1] (saturation) and quantised with rounding.
    """
    q = np.clip(img, 0.0, 1.0)
    q *= np.float32(65535.0)
    np.rint(q, out=q)
    q16 = q.astype(np.uint16)
    if fmt == "jpg":
        return _srgb8_lut()[q16]
    return q16


def _normals_png(n: np.ndarray) -> np.ndarray:
    return np.rint((np.clip(n, -1, 1) + 1.0) / 2.0 * 65535.0).astype(np.uint16)


def _lens_exif(scene: Scene, config: SceneConfig) -> bytes | None:
    """The perspective camera's lens as a camera's EXIF states it (focal length and
    focal-plane resolution), for JPEG and PNG frames; None for the orthographic camera and
    for TIFF (give ``--focal`` and ``--sensor-width`` to calibrate those)."""
    if scene.pinhole is None or config.format == "tiff16":
        return None
    return lens_exif(config.focal_mm, config.sensor_mm, scene.size_px[0])


def write_truth_arrays(scene: Scene, truth_dir: Path) -> None:
    """normals, albedo, depth and materials of INTERFACES.md §2 into ``truth_dir``."""
    np.save(truth_dir / "normals.npy", scene.normals.astype(np.float32))
    write_image(truth_dir / "normals.png", _normals_png(scene.normals))
    np.save(truth_dir / "albedo.npy", scene.albedo.astype(np.float32))
    write_image(truth_dir / "albedo.png",
                np.rint(np.clip(scene.albedo, 0, 1) * 65535.0).astype(np.uint16))
    np.save(truth_dir / "depth.npy", scene.depth_mm.astype(np.float32))
    write_image(truth_dir / "materials.png", scene.material_index.astype(np.uint8))


def simulate(config: SceneConfig, out_dir: str | os.PathLike, *,
             progress: Progress | None = None) -> dict:
    """Render the MLIC of ``config`` into ``out_dir`` with its truth.

    The folder is built as a temporary sibling and renamed into place, so ``out_dir``
    appears whole or not at all (an existing one is replaced).

    Parameters
    ----------
    config : SceneConfig
    out_dir : path-like
    progress : callable, optional
        ``progress(iterable, total, label)`` yielding the items (e.g. ``Reporter.track``).

    Returns
    -------
    dict
        The ``truth.json`` document.
    """
    scene = build_scene(config)
    names = frame_names(scene.n_frames, config.extension)
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(out) as tmp:
        frames = tmp / "frames"
        truth = tmp / "truth"
        shadow = truth / "shadow"
        for d in (frames, truth, shadow):
            d.mkdir(parents=True, exist_ok=True)
        items: Iterable[int] = range(scene.n_frames)
        if progress is not None:
            items = progress(items, scene.n_frames, "rendering")
        exif = _lens_exif(scene, config)
        for i in items:
            img, lit = render_frame_with_mask(scene, i)
            write_image(frames / names[i], encode_frame(img, config.format),
                        quality=config.jpeg_quality, exif=exif)
            write_image(shadow / (Path(names[i]).stem + ".png"),
                        np.where(lit, np.uint8(255), np.uint8(0)))
        write_lp(tmp / "lights.lp", names, scene.leds.directions)
        write_truth_arrays(scene, truth)
        write_lightfield(truth / "lightfield.npz", lightfield_truth(scene, names))
        doc = truth_doc(scene, names)
        write_json(truth / "truth.json", doc)
    return doc
