"""Per-pixel light fields: a direction and an intensity factor per frame on a coarse grid.

INTERFACES.md §3: ``lightfield.npz`` holds ``frames`` (N names), ``grid_u`` (Gu), ``grid_v``
(Gv) pixel coordinates of the grid nodes (by default G = 17 nodes from pixel centre to pixel
centre), ``directions`` float32 (N, Gv, Gu, 3) unit vectors (axis 1 runs down the image along
``grid_v``, axis 2 across along ``grid_u``) and ``intensity`` float32 (N, Gv, Gu). A stage
interpolates bilinearly in (u, v) and renormalises the direction.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rtiacq.core.atomic import atomic_path
from rtiacq.core.errors import FormatError, InputError, VersionError

DEFAULT_GRID = 17


def _weights(nodes: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices i, i+1 and the weight t of the upper node for linear interpolation (clamped)."""
    n = nodes.shape[0]
    if n == 1:
        z = np.zeros(x.shape, dtype=np.intp)
        return z, z, np.zeros(x.shape)
    xc = np.clip(x, nodes[0], nodes[-1])
    i = np.clip(np.searchsorted(nodes, xc, side="right") - 1, 0, n - 2)
    t = (xc - nodes[i]) / (nodes[i + 1] - nodes[i])
    return i, i + 1, t


def interpolation_matrix(nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(len(x), len(nodes)) linear-interpolation weights of increasing ``nodes`` at ``x``,
    clamped at the ends (one node: all weight on it)."""
    i0, i1, t = _weights(nodes, x)
    m = np.zeros((x.shape[0], nodes.shape[0]))
    r = np.arange(x.shape[0])
    np.add.at(m, (r, i0), 1 - t)
    np.add.at(m, (r, i1), t)
    return m


def _unit(d: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    return d / np.where(n > 0, n, 1)


@dataclass(frozen=True, eq=False)
class LightField:
    """Per-frame light directions and intensity factors on a grid of pixel positions.

    Attributes
    ----------
    frames : list of str
        N frame names.
    grid_u, grid_v : ndarray
        (Gu,), (Gv,) float64 increasing pixel coordinates of the nodes.
    directions : ndarray
        (N, Gv, Gu, 3) float32 unit vectors (x right, y up, z toward the camera).
    intensity : ndarray
        (N, Gv, Gu) float32 intensity factor k_i (INTERFACES.md §2).
    """

    frames: list[str]
    grid_u: np.ndarray
    grid_v: np.ndarray
    directions: np.ndarray
    intensity: np.ndarray

    def __post_init__(self) -> None:
        n, gu, gv = len(self.frames), len(self.grid_u), len(self.grid_v)
        if self.directions.shape != (n, gv, gu, 3) or self.intensity.shape != (n, gv, gu):
            raise ValueError(f"light field shapes disagree: {n} frames, grid {gv}x{gu}, "
                             f"directions {self.directions.shape}, "
                             f"intensity {self.intensity.shape}")

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    def sample(self, frame_index: int, u: np.ndarray | float,
               v: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear light at pixel(s) (u, v) of one frame (clamped to the grid).

        Returns
        -------
        dirs : ndarray
            (..., 3) float64 unit directions, ``...`` the broadcast shape of u and v.
        intensity : ndarray
            (...) float64.
        """
        u, v = np.broadcast_arrays(np.asarray(u, dtype=np.float64),
                                   np.asarray(v, dtype=np.float64))
        gu = np.asarray(self.grid_u, dtype=np.float64)
        gv = np.asarray(self.grid_v, dtype=np.float64)
        u0, u1, tu = _weights(gu, u)
        v0, v1, tv = _weights(gv, v)
        d = self.directions[frame_index].astype(np.float64)
        k = self.intensity[frame_index].astype(np.float64)

        def lerp(a):
            w00 = ((1 - tv) * (1 - tu))
            w01 = ((1 - tv) * tu)
            w10 = (tv * (1 - tu))
            w11 = (tv * tu)
            if a.ndim == 3:
                w00, w01, w10, w11 = (w[..., None] for w in (w00, w01, w10, w11))
            return (w00 * a[v0, u0] + w01 * a[v0, u1] + w10 * a[v1, u0] + w11 * a[v1, u1])

        return _unit(lerp(d)), lerp(k)

    def rows(self, frame_index: int, v0: int, v1: int, width: int, *,
             u0: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """The light of every pixel of rows v0 … v1−1, columns u0 … u0 + width − 1 (by
        default the whole row: u = 0 … width−1).

        Returns
        -------
        dirs : ndarray
            (v1 − v0, width, 3) float32 unit directions.
        intensity : ndarray
            (v1 − v0, width) float32.
        """
        wu, wv = self._row_weights(v0, v1, width, u0)
        d = np.einsum("rg,ghc,wh->rwc", wv, self.directions[frame_index].astype(np.float64), wu,
                      optimize=True)
        return _unit(d).astype(np.float32), self._intensity(frame_index, wu, wv)

    def intensity_rows(self, frame_index: int, v0: int, v1: int, width: int, *,
                       u0: int = 0) -> np.ndarray:
        """Only the intensity of :meth:`rows`: (v1 − v0, width) float32."""
        return self._intensity(frame_index, *self._row_weights(v0, v1, width, u0))

    def _intensity(self, frame_index: int, wu: np.ndarray, wv: np.ndarray) -> np.ndarray:
        return (wv @ self.intensity[frame_index].astype(np.float64) @ wu.T).astype(np.float32)

    def _row_weights(self, v0: int, v1: int, width: int, u0: int
                     ) -> tuple[np.ndarray, np.ndarray]:
        wu = interpolation_matrix(np.asarray(self.grid_u, np.float64),
                                  np.arange(u0, u0 + width, dtype=np.float64))
        wv = interpolation_matrix(np.asarray(self.grid_v, np.float64),
                                  np.arange(v0, v1, dtype=np.float64))
        return wu, wv

    def is_constant(self, *, atol: float = 1e-6) -> bool:
        """True when every frame has one direction and intensity over the whole grid."""
        d0 = self.directions[:, :1, :1]
        k0 = self.intensity[:, :1, :1]
        return bool(np.all(np.abs(self.directions - d0) <= atol)
                    and np.all(np.abs(self.intensity - k0) <= atol))

    @staticmethod
    def grid_nodes(size_px: tuple[int, int], grid: int = DEFAULT_GRID
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Default node coordinates: ``grid`` nodes from pixel centre 0 to W−1 (and H−1)."""
        w, h = size_px
        return (np.linspace(0.0, w - 1.0, grid), np.linspace(0.0, h - 1.0, grid))

    @classmethod
    def constant(cls, frames: list[str], directions: np.ndarray, size_px: tuple[int, int],
                 grid: int = DEFAULT_GRID, *,
                 intensity: np.ndarray | None = None) -> LightField:
        """A directional model: one direction (N, 3) per frame over the whole image.

        ``intensity`` (N,) defaults to 1.
        """
        d = _unit(np.asarray(directions, dtype=np.float64)).astype(np.float32)
        n = d.shape[0]
        if n != len(frames):
            raise ValueError(f"{len(frames)} frames but {n} directions")
        gu, gv = cls.grid_nodes(size_px, grid)
        dirs = np.broadcast_to(d[:, None, None, :], (n, grid, grid, 3)).copy()
        k = np.ones(n, np.float32) if intensity is None else np.asarray(intensity, np.float32)
        inten = np.broadcast_to(k[:, None, None], (n, grid, grid)).copy()
        return cls(list(frames), gu, gv, dirs, inten)


def write_lightfield(path: str | os.PathLike, lf: LightField) -> None:
    """Write ``lightfield.npz`` atomically (INTERFACES.md §3 keys, plus ``format_version``)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, format_version=np.array("1.0"), frames=np.array(lf.frames, dtype=str),
                 grid_u=np.asarray(lf.grid_u, np.float64),
                 grid_v=np.asarray(lf.grid_v, np.float64),
                 directions=np.asarray(lf.directions, np.float32),
                 intensity=np.asarray(lf.intensity, np.float32))


def read_lightfield(path: str | os.PathLike) -> LightField:
    """Read ``lightfield.npz``; bad keys or shapes raise :class:`FormatError`."""
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            missing = {"frames", "grid_u", "grid_v", "directions", "intensity"} - set(z.files)
            if missing:
                raise FormatError(f"light field lacks {', '.join(sorted(missing))}", path=p)
            if "format_version" in z.files:
                major = str(z["format_version"]).split(".")[0]
                if major.isdigit() and int(major) > 1:
                    raise VersionError(f"format_version {z['format_version']} is newer than "
                                       f"this rtiacq reads (1.x); upgrade rtiacq", path=p)
            frames = [str(f) for f in z["frames"]]
            gu = z["grid_u"].astype(np.float64)
            gv = z["grid_v"].astype(np.float64)
            d = z["directions"].astype(np.float32)
            k = z["intensity"].astype(np.float32)
    except FileNotFoundError:
        raise InputError("light field file not found", path=p) from None
    except (OSError, ValueError) as exc:
        raise FormatError(f"not a readable .npz light field ({exc})", path=p) from None
    try:
        return LightField(frames, gu, gv, d, k)
    except ValueError as exc:
        raise FormatError(str(exc), path=p) from None
