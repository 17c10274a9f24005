"""One decoding pass over a stack: reduced-resolution statistics and full-resolution gray.

Each frame is decoded once (by the caller's reader); this module keeps

* a reduced linear-luminance stack (``cv2.resize`` with ``INTER_AREA``) for detection and the
  stack statistics (max, median), and
* the full-resolution gray frames at native depth (uint8 / uint16, the encoded values), from
  which the sub-pixel steps cut crops around the spheres and convert them to linear light.

The full-resolution gray is the big part (a 24 MP, 105-frame 16-bit stack is 5 GB): when it
would not fit the memory budget (default half the memory available, at most 4 GiB) it is
kept in a memory map on a nameless temporary file instead, so crops are read back from the
page cache as they are cut and the operating system, not the process, decides what stays
in memory.

Gray is the Rec. 601 weighting of the encoded RGB (``cv2.COLOR_RGB2GRAY``), linearised with
the stack's curve: close to linear luminance for the near-neutral highlights and rims it is
used for.
"""

from __future__ import annotations

import mmap
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from rtiacq.core.colour import srgb_to_linear
from rtiacq.core.errors import InputError


@dataclass(frozen=True)
class StackScan:
    """What one pass over the frames keeps.

    Attributes
    ----------
    size_px : (W, H) of the frames.
    scale : reduction factor of ``reduced`` (1 = full resolution).
    reduced : (N, h, w) float32 linear luminance in [0, 1].
    gray : (N, H, W) uint8 or uint16 encoded gray at full resolution.
    encoding : "srgb" or "linear".
    full_scale : 255 or 65535, the native white.
    """

    size_px: tuple[int, int]
    scale: int
    reduced: np.ndarray
    gray: np.ndarray
    encoding: str
    full_scale: float
    offset_px: float = 0.0

    def to_full(self, uv_reduced):
        """Reduced-stack pixel coordinates → full-resolution pixel coordinates."""
        return np.asarray(uv_reduced, dtype=np.float64) * self.scale + self.offset_px

    def to_reduced(self, uv_full):
        """Full-resolution pixel coordinates → reduced-stack pixel coordinates."""
        return (np.asarray(uv_full, dtype=np.float64) - self.offset_px) / self.scale

    @property
    def n_frames(self) -> int:
        return int(self.gray.shape[0])

    def to_linear(self, gray: np.ndarray) -> np.ndarray:
        """Native encoded gray values → float32 linear light in [0, 1]."""
        return gray_to_linear(gray, self.encoding, self.full_scale)

    def crop_linear(self, frame: int, box: tuple[int, int, int, int]) -> np.ndarray:
        """Linear float32 crop ``[v0:v1, u0:u1]`` of one frame; box = (u0, v0, u1, v1)."""
        u0, v0, u1, v1 = box
        return self.to_linear(self.gray[frame, v0:v1, u0:u1])

    def crop_stack(self, box: tuple[int, int, int, int]) -> np.ndarray:
        """Native (N, h, w) crop of all frames."""
        u0, v0, u1, v1 = box
        return self.gray[:, v0:v1, u0:u1]


_LUT8: np.ndarray | None = None


def gray_to_linear(gray: np.ndarray, encoding: str, full_scale: float) -> np.ndarray:
    """Encoded gray (uint8/uint16) → float32 linear values in [0, 1]."""
    global _LUT8
    if gray.dtype == np.uint8 and encoding == "srgb":
        if _LUT8 is None:
            _LUT8 = srgb_to_linear(np.arange(256, dtype=np.float64) / 255.0).astype(np.float32)
        return _LUT8[gray]
    x = gray.astype(np.float32) / np.float32(full_scale)
    return srgb_to_linear(x).astype(np.float32) if encoding == "srgb" else x


def reduction_for(size_px: tuple[int, int], *, target_px: int = 1280) -> int:
    """Integer reduction factor so that the long side is at most about ``target_px``."""
    return max(1, int(np.ceil(max(size_px) / float(target_px) - 1e-9)))


_BUDGET_CAP_BYTES = 4 * 1024**3


def default_memory_budget_bytes() -> int:
    """Half the memory available now (Linux ``MemAvailable``; else half the physical
    memory), at most 4 GiB."""
    avail = None
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        except (ValueError, OSError, AttributeError):
            avail = 2 * _BUDGET_CAP_BYTES
    return int(min(avail // 2, _BUDGET_CAP_BYTES))


def populated_empty(shape: tuple[int, ...], dtype) -> np.ndarray:
    """``np.empty`` whose pages are mapped now, in one call (Linux ``MAP_POPULATE``), rather
    than one page fault per 4 KiB on first write: filling the coin's 490 MB gray store took
    0.90 s that way and 0.16 s populated. Small arrays, and systems without
    ``MAP_POPULATE``, get ``np.empty``."""
    need = int(np.prod(shape)) * np.dtype(dtype).itemsize
    flag = getattr(mmap, "MAP_POPULATE", None)
    if flag is None or need < (64 << 20):
        return np.empty(shape, dtype=dtype)
    try:
        buf = mmap.mmap(-1, need, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | flag)
    except (OSError, ValueError):
        return np.empty(shape, dtype=dtype)
    return np.frombuffer(buf, dtype=dtype).reshape(shape)


def gray_store(shape: tuple[int, int, int], dtype, *,
               budget_bytes: int | None = None) -> np.ndarray:
    """An (N, H, W) array for the full-resolution gray: in memory when it fits
    ``budget_bytes`` (default :func:`default_memory_budget_bytes`), else a memory map on a
    nameless temporary file (removed when the array is freed; ``TMPDIR`` chooses the disk)."""
    need = int(np.prod(shape)) * np.dtype(dtype).itemsize
    budget = default_memory_budget_bytes() if budget_bytes is None else budget_bytes
    if need <= budget:
        return populated_empty(shape, dtype)
    fh = tempfile.TemporaryFile(prefix="rtiacq-gray-")
    try:
        if hasattr(os, "posix_fallocate"):  # room reserved now: a full disk later would
            os.posix_fallocate(fh.fileno(), 0, need)  # kill the process (SIGBUS)
        else:
            fh.truncate(need)
        return np.memmap(fh, dtype=dtype, mode="r+", shape=shape)
    except OSError as exc:
        fh.close()
        raise InputError(f"the full-resolution stack needs {need / 1e9:.1f} GB and neither "
                         f"fits the memory budget ({budget / 1e9:.1f} GB) nor the temporary "
                         f"folder {tempfile.gettempdir()} ({exc.strerror}); set TMPDIR to a "
                         f"disk with room") from exc


def scan_frames(read_native: Callable[[int], np.ndarray], n_frames: int, *, encoding: str,
                names: list[str] | None = None, target_px: int = 1280,
                progress: Callable[[int, int, str], None] | None = None,
                memory_budget_bytes: int | None = None) -> StackScan:
    """Decode every frame once and keep what calibration needs.

    Parameters
    ----------
    read_native : ``i -> (H, W, 3) uint8/uint16 RGB`` decoder of frame i.
    n_frames : number of frames.
    encoding : "srgb" or "linear" (pixel encoding of the native values).
    names : frame names, for error messages.
    memory_budget_bytes : above this the full-resolution gray goes to a memory-mapped
        temporary file (:func:`gray_store`); default half the memory available, ≤ 4 GiB.

    Raises
    ------
    InputError
        A frame whose size differs from the first one.
    """
    gray = None
    reduced = None
    scale = 1
    size = (0, 0)
    full_scale = 255.0
    for i in range(n_frames):
        px = read_native(i)
        g = cv2.cvtColor(px, cv2.COLOR_RGB2GRAY) if px.ndim == 3 else px
        if gray is None:
            h, w = g.shape
            size = (w, h)
            scale = reduction_for(size, target_px=target_px)
            full_scale = 255.0 if g.dtype == np.uint8 else 65535.0
            gray = gray_store((n_frames, h, w), g.dtype, budget_bytes=memory_budget_bytes)
            reduced = populated_empty((n_frames, h // scale, w // scale), np.float32)
        elif (g.shape[1], g.shape[0]) != size or g.dtype != gray.dtype:
            name = names[i] if names else f"frame {i + 1}"
            first = names[0] if names else "frame 1"
            raise InputError(f"mismatched frame sizes: {name} is {g.shape[1]}x{g.shape[0]} "
                             f"{g.dtype}, {first} is {size[0]}x{size[1]} {gray.dtype}; "
                             f"remove or resize the odd frames", path=name)
        gray[i] = g
        reduced[i] = gray_to_linear(_reduce(g, scale, reduced.shape[1:]), encoding, full_scale)
        if progress is not None:
            progress(i + 1, n_frames, "decoding")
    if gray is None:
        raise InputError("no frames to calibrate")
    return StackScan(size, scale, reduced, gray, encoding, full_scale,
                     0.0 if _is_pow2(scale) else (scale - 1) / 2.0)


def _is_pow2(k: int) -> bool:
    return k >= 1 and (k & (k - 1)) == 0


def _reduce(g: np.ndarray, scale: int, shape: tuple[int, int]) -> np.ndarray:
    """Reduce by ``scale``: Gaussian pyramid for powers of two (reduced pixel j sits on full
    pixel ``scale·j``), else area averaging (pixel j covers full pixels ``scale·j … +scale−1``)."""
    hh, ww = shape
    if scale == 1:
        return g
    if _is_pow2(scale):
        out = g
        while out.shape[0] > 2 * hh - 1 and out.shape[1] > 2 * ww - 1:
            out = cv2.pyrDown(out)
        return out[:hh, :ww]
    return cv2.resize(g[: hh * scale, : ww * scale], (ww, hh), interpolation=cv2.INTER_AREA)


@dataclass(frozen=True)
class RegisteredScan(StackScan):
    """A :class:`StackScan` seen in frame 1's grid: frame i's content moved back by
    ``shifts_px[i]`` (INTERFACES.md §2: content at (u, v) in frame 1 sits at
    (u, v) + shift in frame i). Crops are resampled bilinearly on demand; ``gray`` stays the
    frames as decoded."""

    shifts_px: np.ndarray | None = None

    def crop_stack(self, box: tuple[int, int, int, int]) -> np.ndarray:
        u0, v0, u1, v1 = box
        out = np.empty((self.n_frames, v1 - v0, u1 - u0), dtype=self.gray.dtype)
        for i in range(self.n_frames):
            out[i] = self._warp(self.gray[i], self.shifts_px[i], (u0, v0), (u1 - u0, v1 - v0))
        return out

    def crop_linear(self, frame: int, box: tuple[int, int, int, int]) -> np.ndarray:
        u0, v0, u1, v1 = box
        return self.to_linear(self._warp(self.gray[frame], self.shifts_px[frame], (u0, v0),
                                         (u1 - u0, v1 - v0)))

    @staticmethod
    def _warp(img: np.ndarray, shift, origin, size) -> np.ndarray:
        m = np.float32([[1, 0, origin[0] + shift[0]], [0, 1, origin[1] + shift[1]]])
        return cv2.warpAffine(img, m, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_REPLICATE)


def registered_view(scan: StackScan, shifts_px: np.ndarray, *,
                    with_reduced: bool = True) -> RegisteredScan:
    """The stack as if registered to frame 1 by ``shifts_px`` (N, 2) full-resolution pixels:
    the reduced stack is resampled now (or, with ``with_reduced=False``, left as decoded for
    callers that only cut full-resolution crops), full-resolution crops when asked for. Used
    to find the spheres in a drifting stack, whose median and max would smear every rim."""
    s = np.asarray(shifts_px, np.float64).reshape(-1, 2)
    reduced = scan.reduced
    if with_reduced:
        h, w = scan.reduced.shape[1:]
        reduced = np.stack([RegisteredScan._warp(f, s[i] / scan.scale, (0, 0), (w, h))
                            for i, f in enumerate(scan.reduced)])
    return RegisteredScan(scan.size_px, scan.scale, reduced, scan.gray, scan.encoding,
                          scan.full_scale, scan.offset_px, s)


def frame_source(mlic):
    """(names, paths, reader, encoding) from an MLIC, an InputSet or a list of paths."""
    from rtiacq.core.imageio import read_image

    if hasattr(mlic, "native") and hasattr(mlic, "frames"):
        names = [f.name for f in mlic.frames]
        paths = [str(getattr(f, "path", f.name)) for f in mlic.frames]
        return names, paths, mlic.native, getattr(mlic, "encoding", "srgb")
    paths = [Path(p) for p in (mlic.frame_paths if hasattr(mlic, "frame_paths") else mlic)]
    enc = getattr(mlic, "encoding", None)

    def reader(i: int) -> np.ndarray:
        return read_image(paths[i], space=enc if enc in ("srgb", "linear") else "auto").pixels

    if enc is None:
        enc = read_image(paths[0]).encoding
    return [p.name for p in paths], [str(p) for p in paths], reader, enc


def gray_reader(mlic, paths: list[str], reader: Callable[[int], np.ndarray]
                ) -> Callable[[int], np.ndarray]:
    """The decoder :func:`scan_frames` is given: a stack of JPEG files is decoded straight
    to luma (:func:`rtiacq.core.imageio.read_gray`, the JPEG's own Y channel, about 2.3×
    faster than RGB); anything else (an MLIC in memory, PNG, TIFF, RAW) through ``reader``,
    whose RGB ``scan_frames`` turns gray itself."""
    from rtiacq.core.imageio import read_gray

    if hasattr(mlic, "native") or not paths or not all(
            Path(p).suffix.lower() in (".jpg", ".jpeg") for p in paths):
        return reader
    return lambda i: read_gray(paths[i])
