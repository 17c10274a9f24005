"""The Multi-Light Image Collection: frames, their lights, a mask, metadata — decoded once.

A stack that fits ``memory_budget_mb`` stays in memory at native depth; a larger one lives in
one on-disk ``.npy`` cache (uint8 or uint16, (N, H, W, 3)) and is read in row bands with plain
file reads into a reused buffer, so resident memory stays bounded (ARCHITECTURE.md, "Big
stacks"). Values leave the MLIC as float32 in [0, 1] in the asked space.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rtiacq.core.errors import InputError
from rtiacq.core.framecache import FrameStore
from rtiacq.core.imagefacts import exposure_s
from rtiacq.core.imageio import read_image, to_float
from rtiacq.core.lightfield import LightField, read_lightfield
from rtiacq.core.stack_corrections import corrections_from_calibration, intensity_applied

DEFAULT_MEMORY_BUDGET_MB = 2048


@dataclass(frozen=True, eq=False)
class Frame:
    """One frame: file ``name``, source ``path`` (or None), light ``direction`` (3,) float64
    unit vector or None, ``band`` name, ``exposure_s`` (None when unknown)."""

    name: str
    path: str | None
    direction: np.ndarray | None
    band: str = "white"
    exposure_s: float | None = None


class MLIC:
    """A stack of frames with their lights, mask and metadata.

    Attributes
    ----------
    frames : list of Frame
    size_px : (W, H)
    encoding : {"srgb", "linear"}
        How the native pixels are encoded.
    lightfield : LightField or None
        Per-pixel lights (frames in the same order), when calibration made one.
    mask : ndarray or None
        (H, W) bool, True where pixels are valid.
    metadata : dict
        Where the stack came from and what was chosen (notes, ``.lp``, matching, cache).
    """

    def __init__(self, frames: Sequence[Frame], store: FrameStore, *, encoding: str,
                 lightfield: LightField | None = None, mask: np.ndarray | None = None,
                 metadata: dict[str, Any] | None = None) -> None:
        n, h, w, _ = store.shape
        if len(frames) != n:
            raise ValueError(f"{len(frames)} frames for a stack of {n}")
        if encoding not in ("srgb", "linear"):
            raise ValueError("encoding must be 'srgb' or 'linear'")
        if lightfield is not None and lightfield.n_frames != n:
            raise InputError(f"light field has {lightfield.n_frames} frames, the stack {n}")
        if mask is not None and np.shape(mask) != (h, w):
            raise ValueError(f"mask must be (H, W) = ({h}, {w}), got {np.shape(mask)}")
        self.frames = list(frames)
        self._store = store
        self.encoding = encoding
        self.lightfield = lightfield
        self.mask = None if mask is None else np.asarray(mask, dtype=bool)
        self.metadata = dict(metadata or {})
        self.size_px = (w, h)

    # ------------------------------------------------------------ construction

    @classmethod
    def from_arrays(cls, pixels: np.ndarray, directions: np.ndarray | None, *,
                    encoding: str, names: Sequence[str] | None = None,
                    lightfield: LightField | None = None, mask: np.ndarray | None = None,
                    metadata: dict | None = None, bands: Sequence[str] | None = None,
                    memory_budget_mb: float = DEFAULT_MEMORY_BUDGET_MB,
                    cache_dir: str | os.PathLike | None = None) -> MLIC:
        """A stack from pixels (N, H, W, 3) uint8/uint16 (native) or float32 in [0, 1].

        ``directions`` (N, 3) are normalised; None when the lights are not known yet.
        """
        px = np.asarray(pixels)
        if px.ndim != 4 or px.shape[3] != 3:
            raise ValueError(f"pixels must be (N, H, W, 3), got {px.shape}")
        if px.dtype not in (np.uint8, np.uint16):
            px = px.astype(np.float32)
        n = px.shape[0]
        names = list(names) if names is not None else [f"image{i + 1:02d}" for i in range(n)]
        dirs = _unit_rows(directions, n)
        store = FrameStore(px.shape, px.dtype, on_disk=px.nbytes > memory_budget_mb * 2**20,
                       cache_dir=cache_dir)
        for i in range(n):
            store.put(i, px[i])
        frames = [Frame(nm, None, None if dirs is None else dirs[i],
                        (bands[i] if bands else "white")) for i, nm in enumerate(names)]
        meta = {"source": "arrays", "cache": None if store.path is None else str(store.path)}
        meta.update(metadata or {})
        return cls(frames, store, encoding=encoding, lightfield=lightfield, mask=mask,
                   metadata=meta)

    @classmethod
    def from_folder(cls, dir: str | os.PathLike, *, lp: str | os.PathLike | None = None,
                    space: str = "auto", band: str | None = None,
                    memory_budget_mb: float = DEFAULT_MEMORY_BUDGET_MB,
                    cache_dir: str | os.PathLike | None = None,
                    raw_wb: tuple[float, float, float, float] | None = None) -> MLIC:
        """Find the frames and lights of a folder (INTERFACES.md §1) and decode every frame
        once, into memory or, above ``memory_budget_mb``, into the on-disk cache.
        ``raw_wb`` is the one white balance every RAW frame gets (default: the camera's
        daylight multipliers).

        Raises :class:`InputError` (missing, unreadable, truncated, mismatched frames) and
        :class:`FormatError` (bad `.lp`).
        """
        from rtiacq.core.inputs import find_input

        found = find_input(dir, lp=lp, space=space, band=band)
        paths = found.frame_paths
        w, h = found.size_px
        first = read_image(paths[0], space=space, raw_wb=raw_wb)
        corr = _corrections(found, dir)
        # corrected frames are kept as 16-bit linear (the corrections work in linear light)
        dtype = np.dtype(np.uint16) if corr is not None else first.pixels.dtype
        shape = (len(paths), h, w, 3)
        nbytes = int(np.prod(shape)) * dtype.itemsize
        store = FrameStore(shape, dtype, on_disk=nbytes > memory_budget_mb * 2**20,
                       cache_dir=cache_dir)
        try:
            for i, (p, d) in enumerate(zip(paths, _decode_ahead(paths, first, space, raw_wb),
                                           strict=True)):
                if d.pixels.shape != (h, w, 3):
                    raise InputError(f"mismatched frame sizes: {p.name} decodes to "
                                     f"{d.pixels.shape[1]}x{d.pixels.shape[0]}, the frames "
                                     f"are {w}x{h}", path=p)
                if d.pixels.dtype != first.pixels.dtype or d.encoding != first.encoding:
                    raise InputError(f"{p.name} is {d.pixels.dtype}/{d.encoding} but "
                                     f"{paths[0].name} is {first.pixels.dtype}/"
                                     f"{first.encoding}; use one depth for the stack", path=p)
                if corr is None:
                    store.put(i, d.pixels, adopt=True)
                else:
                    lin = corr.apply(to_float(d.pixels, d.encoding, space="linear"), p.name)
                    store.put(i, np.rint(lin * 65535.0).astype(np.uint16), adopt=True)
        except BaseException:
            store.close()
            raise
        dirs = found.directions
        frames = [Frame(p.name, str(p), None if dirs is None else dirs[i], band or "white",
                        exposure_s(p))
                  for i, p in enumerate(paths)]
        lf = None
        if found.lightfield_path is not None:
            lf = _lightfield_for(read_lightfield(found.lightfield_path), frames,
                                 found.lightfield_path)
            if found.calibration is not None and intensity_applied(found.calibration):
                lf = LightField(lf.frames, lf.grid_u, lf.grid_v, lf.directions,
                                np.ones_like(lf.intensity))
        meta = {"source": "folder", "folder": str(found.folder),
                "lp": None if found.lp_path is None else str(found.lp_path),
                "matched_by": found.matched_by, "ignored": [str(p) for p in found.ignored],
                "notes": list(found.notes), "calibration": found.calibration,
                "cache": None if store.path is None else str(store.path)}
        mask = None
        if corr is not None:
            meta["notes"].append(f"applied the calibration's {' and '.join(corr.listed)} "
                                 f"in linear light (16-bit linear stack)")
            meta["corrections"] = corr.listed
            if corr.warps:
                mask = corr.valid_mask((w, h))
        return cls(frames, store, encoding="linear" if corr is not None else first.encoding,
                   lightfield=lf, mask=mask, metadata=meta)

    # ------------------------------------------------------------ access

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.frames]

    @property
    def dtype(self) -> np.dtype:
        """Native sample type (uint8, uint16, or float32 for float input)."""
        return self._store.dtype

    @property
    def on_disk(self) -> bool:
        """True when the stack lives in the on-disk cache."""
        return self._store.path is not None

    @property
    def directions(self) -> np.ndarray | None:
        """(N, 3) float64 unit light directions, or None if any frame has none."""
        if any(f.direction is None for f in self.frames):
            return None
        return np.stack([f.direction for f in self.frames]).astype(np.float64)

    def native(self, i: int) -> np.ndarray:
        """Frame i at native depth, (H, W, 3), RGB (a read-only view for in-memory stacks)."""
        out = self._store.frame(i)
        if self._store.in_memory:
            out = out.view()
            out.flags.writeable = False
        return out

    def frame(self, i: int, *, space: str = "linear") -> np.ndarray:
        """Frame i as float32 (H, W, 3) in [0, 1], in ``space`` ("linear" or "srgb")."""
        return to_float(self._store.frame(i), self.encoding, space=space)

    def default_band_rows(self) -> int:
        """Rows per band so that one float32 band is about 256 MiB (at least 1)."""
        n, (w, h) = self.n_frames, self.size_px
        return int(max(1, min(h, (256 * 2**20) // max(1, n * w * 3 * 4))))

    def bands(self, rows: int | None = None, *, space: str = "linear"
              ) -> Iterator[tuple[int, int, np.ndarray]]:
        """Row bands of the whole stack, top to bottom.

        Yields
        ------
        v0, v1 : int
            The band covers rows v0 … v1 − 1.
        band : ndarray
            float32 (N, v1 − v0, W, 3) in [0, 1] in ``space``; a new array per band.
        """
        step = int(rows) if rows else self.default_band_rows()
        if step < 1:
            raise ValueError("rows must be at least 1")
        h = self.size_px[1]
        for v0 in range(0, h, step):
            v1 = min(h, v0 + step)
            yield v0, v1, to_float(self._store.band(v0, v1), self.encoding, space=space)

    def native_band(self, v0: int, v1: int) -> list[np.ndarray]:
        """Rows v0 … v1 − 1 of every frame at native depth (RGB): a list of N arrays
        (v1 − v0, W, 3), views of in-memory frames (read-only use) or read from the cache.
        Safe to call from several threads."""
        return self._store.band_frames(v0, v1)

    def light_rows(self, i: int, v0: int, v1: int) -> tuple[np.ndarray, np.ndarray]:
        """Frame i's light at every pixel of rows v0 … v1−1.

        Returns (directions (v1 − v0, W, 3) float32 unit, intensity (v1 − v0, W) float32):
        from the light field when there is one, else the frame's direction and 1.
        """
        w = self.size_px[0]
        if self.lightfield is not None:
            return self.lightfield.rows(i, v0, v1, w)
        d = self.frames[i].direction
        if d is None:
            raise InputError(f"frame {self.frames[i].name} has no light direction; give an .lp")
        dirs = np.broadcast_to(np.asarray(d, np.float32), (v1 - v0, w, 3)).copy()
        return dirs, np.ones((v1 - v0, w), np.float32)

    def with_lights(self, directions: np.ndarray | None, *,
                    lightfield: LightField | None = None) -> MLIC:
        """A stack sharing these pixels with new lights (N, 3) and light field."""
        dirs = _unit_rows(directions, self.n_frames)
        frames = [Frame(f.name, f.path, None if dirs is None else dirs[i], f.band,
                        f.exposure_s) for i, f in enumerate(self.frames)]
        return MLIC(frames, self._store, encoding=self.encoding, lightfield=lightfield,
                    mask=self.mask, metadata=self.metadata)

    def close(self) -> None:
        """Remove the on-disk cache (if any). Stacks sharing it become unusable."""
        self._store.close()

    def __enter__(self) -> MLIC:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        w, h = self.size_px
        where = "on disk" if self.on_disk else "in memory"
        return f"MLIC({self.n_frames} frames, {w}x{h}, {self.dtype}, {self.encoding}, {where})"


def _decode_ahead(paths: Sequence[Path], first, space: str, raw_wb, *, ahead: int = 4):
    """Decoded frames in order; a few threads decode ahead (OpenCV releases the GIL)."""
    from collections import deque
    from concurrent.futures import ThreadPoolExecutor

    yield first
    workers = max(1, min(4, (os.cpu_count() or 1)))
    with ThreadPoolExecutor(max_workers=workers) as ex:
        pending: deque = deque()
        todo = iter(paths[1:])
        for p in todo:
            pending.append(ex.submit(read_image, p, space=space, raw_wb=raw_wb))
            if len(pending) >= ahead:
                break
        while pending:
            d = pending.popleft().result()
            nxt = next(todo, None)
            if nxt is not None:
                pending.append(ex.submit(read_image, nxt, space=space, raw_wb=raw_wb))
            yield d


def _corrections(found, root):
    """The dark frame and registration a calibrated folder still asks for (or None)."""
    if found.calibration is None:
        return None
    return corrections_from_calibration(found.calibration, Path(root), found.folder)


def _unit_rows(directions: np.ndarray | None, n: int) -> np.ndarray | None:
    if directions is None:
        return None
    d = np.asarray(directions, dtype=np.float64)
    if d.shape != (n, 3):
        raise ValueError(f"directions must be ({n}, 3), got {d.shape}")
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    if np.any(norm < 1e-12) or not np.all(np.isfinite(norm)):
        raise InputError("a light direction is zero or not finite")
    return d / norm


def _lightfield_for(lf: LightField, frames: list[Frame], path: Path) -> LightField:
    """Reorder a light field to the frames (matched by name, case-insensitive, else by stem:
    a written corrected stack keeps the stems as PNG)."""
    from rtiacq.core.lp import base_stem

    index = {name.casefold(): k for k, name in enumerate(lf.frames)}
    stems = {base_stem(name): k for k, name in enumerate(lf.frames)}
    if len(stems) != len(lf.frames):
        stems = {}
    order = []
    for f in frames:
        k = index.get(f.name.casefold(), stems.get(base_stem(f.name)))
        if k is None:
            raise InputError(f"light field has no entry for frame {f.name}; recalibrate",
                             path=path)
        order.append(k)
    if order == list(range(lf.n_frames)):
        return lf
    return LightField([lf.frames[k] for k in order], lf.grid_u, lf.grid_v,
                      lf.directions[order], lf.intensity[order])


__all__ = ["DEFAULT_MEMORY_BUDGET_MB", "MLIC", "Frame"]
