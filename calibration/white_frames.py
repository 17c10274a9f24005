"""Flat field from separate white-target frames (CALIBRATION.md §2.5, second method).

A matte white board shot in the object plane under every light records
``W_i(p) = ρ · k_i(p) · l_z,i(p)``: the irradiance factor of INTERFACES.md §2 (LED gain,
falloff, vignetting, flat field, all together) times the board's own cosine. Low-passed
(Gaussian, σ ≈ 1.5 % of the width, against the board's texture and dust) and divided by
``l_z`` from the light field, it gives ``k_i`` at the light-field grid nodes, which keeps the
object's own ``n·l`` shading in the corrected images. Valid only where the board lay at the
object's height (a height error changes the distance to near LEDs).
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from calibration.intensity import normalise_intensity, subtract_dark
from rtiacq.core.errors import CalibrationError, InputError
from rtiacq.core.lightfield import LightField

_MIN_LZ = 0.05  # below ~3° elevation the board's cosine is too small to divide by
_WORK_PX = 512  # the low-pass is computed on copies about this wide


def match_white_frames(folder: str | os.PathLike, names: list[str]) -> tuple[list[Path], str]:
    """One white frame per object frame: by file stem when every stem matches, else by
    sorted order when the counts agree. Returns (paths in ``names`` order, how matched).

    Raises
    ------
    InputError
        The folder is missing or empty, or its frame count differs from the stack's.
    """
    from rtiacq.core.inputs import list_images
    from rtiacq.core.lp import base_stem

    root = Path(folder)
    if not root.is_dir():
        raise InputError("--white-frames folder not found", path=root)
    images = sorted(list_images(root))
    by_stem = {base_stem(p.name): p for p in images}
    if len(by_stem) == len(images) and all(base_stem(n) in by_stem for n in names):
        return [by_stem[base_stem(n)] for n in names], "name"
    if len(images) != len(names):
        raise InputError(f"{len(images)} white frames for {len(names)} lit frames; give one "
                         f"white-target frame per light (same names, or the same order)",
                         path=root)
    return images, "order"


def _blur(a: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian with zeros beyond the border (the moments then say how much weight is in)."""
    return cv2.GaussianBlur(a, (0, 0), sigma_px, borderType=cv2.BORDER_CONSTANT)


@lru_cache(maxsize=4)
def _local_linear_weights(shape: tuple[int, int], sigma_px: float
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For :func:`_local_linear_smooth`: the pixel coordinates (uu, vv) and, per pixel, the
    first row (H, W, 3) of the inverse of its Gaussian-weighted moment matrix of
    ``(1, u − u_p, v − v_p)``. They depend on the frame size only: computed once per size."""
    h, w = shape
    vv, uu = np.mgrid[0:h, 0:w].astype(np.float64)
    s0, su, sv = (_blur(a, sigma_px) for a in (np.ones_like(uu), uu, vv))
    suu, suv, svv = (_blur(a, sigma_px) for a in (uu * uu, uu * vv, vv * vv))
    # moments about each pixel (q − p) instead of about the origin
    m_u, m_v = su - uu * s0, sv - vv * s0
    m_uu = suu - 2 * uu * su + uu * uu * s0
    m_vv = svv - 2 * vv * sv + vv * vv * s0
    m_uv = suv - uu * sv - vv * su + uu * vv * s0
    a = np.stack([np.stack([s0, m_u, m_v], -1), np.stack([m_u, m_uu, m_uv], -1),
                  np.stack([m_v, m_uv, m_vv], -1)], -2)
    row = np.linalg.inv(a)[..., 0, :]
    for x in (uu, vv, row):
        x.flags.writeable = False
    return uu, vv, row


def _local_linear_smooth(img: np.ndarray, sigma_px: float) -> np.ndarray:
    """Gaussian-weighted local linear regression of ``img`` (H, W): a low-pass whose value
    at the border is not biased by the image's slope there (a plain blur with reflected
    edges flattens the vignetting fall-off into a ~2 % overestimate at the frame edge)."""
    f = np.asarray(img, np.float64)
    uu, vv, row = _local_linear_weights(f.shape, float(sigma_px))
    f0 = _blur(f, sigma_px)
    r_u, r_v = _blur(uu * f, sigma_px) - uu * f0, _blur(vv * f, sigma_px) - vv * f0
    return row[..., 0] * f0 + row[..., 1] * r_u + row[..., 2] * r_v


def _low_pass_at_nodes(lum: np.ndarray, sigma_px: float, grid_u: np.ndarray,
                       grid_v: np.ndarray) -> tuple[np.ndarray, float]:
    """Gaussian low-pass of a luminance image sampled at the grid nodes (Gv, Gu), and the
    board's texture RMS (relative deviation from the low-pass over the central half)."""
    h, w = lum.shape
    f = max(1, int(round(w / _WORK_PX)))
    small = cv2.resize(lum, (max(1, w // f), max(1, h // f)), interpolation=cv2.INTER_AREA)
    smooth = _local_linear_smooth(small, max(sigma_px / f, 0.5)).astype(np.float32)
    uu, vv = np.meshgrid((np.asarray(grid_u) + 0.5) / f - 0.5,
                         (np.asarray(grid_v) + 0.5) / f - 0.5)
    nodes = cv2.remap(smooth, uu.astype(np.float32), vv.astype(np.float32), cv2.INTER_LINEAR,
                      borderMode=cv2.BORDER_REPLICATE)
    sh, sw = small.shape
    c = (slice(sh // 4, 3 * sh // 4), slice(sw // 4, 3 * sw // 4))
    texture = float(np.std(small[c] / np.maximum(smooth[c], 1e-6) - 1.0))
    return nodes.astype(np.float64), texture


def intensity_from_white_frames(paths: list[Path], lf: LightField, size_px: tuple[int, int], *,
                                dark_linear: np.ndarray | None = None,
                                sigma_frac: float = 0.015) -> tuple[np.ndarray, dict]:
    """``k_i`` at the light field's grid nodes from one white frame per light.

    Parameters
    ----------
    paths : N white-frame paths, in the light field's frame order.
    lf : the calibration's light field (its directions give ``l_z`` at the nodes).
    size_px : (W, H) of the object frames; the white frames must match.
    dark_linear : optional (H, W, 3) linear dark frame, subtracted first.
    sigma_frac : low-pass σ as a fraction of the width.

    Returns
    -------
    intensity : (N, Gv, Gu) float32, normalised as INTERFACES.md §3 says.
    doc : what was done, for ``calibration.json`` ``intensity.flat_field``.
    """
    from rtiacq.core.imageio import read_float

    w, h = size_px
    sigma = sigma_frac * w
    k = np.empty(lf.intensity.shape, np.float64)
    textures, clipped = [], 0
    for i, p in enumerate(paths):
        x = read_float(p)
        if x.shape[:2] != (h, w):
            raise InputError(f"white frame is {x.shape[1]}x{x.shape[0]}, the frames {w}x{h}; "
                             f"shoot the white target with the same camera settings", path=p)
        if dark_linear is not None:
            x = subtract_dark(x, dark_linear)
        clipped += int(np.count_nonzero(x.max(axis=2) >= 0.999))
        lum = x.mean(axis=2, dtype=np.float32)  # the channel mean, as the white patches
        nodes, tex = _low_pass_at_nodes(lum, sigma, lf.grid_u, lf.grid_v)
        textures.append(tex)
        lz = np.asarray(lf.directions[i, ..., 2], np.float64)
        if not np.all(lz > _MIN_LZ):
            raise CalibrationError(f"frame {lf.frames[i]}'s light is within 3° of the horizon "
                                   f"somewhere on the board: a white frame cannot measure it",
                                   path=p)
        if not np.all(nodes > 0):
            raise CalibrationError("white frame is black at some light-field node; is the "
                                   "board in the frame and lit?", path=p)
        k[i] = nodes / lz
    doc = {"method": "white_frames", "frames": [str(p) for p in paths],
           "sigma_px": round(sigma, 2), "board_texture_rms": round(float(np.median(textures)), 5),
           "clipped_fraction": round(clipped / (len(paths) * w * h), 6)}
    return normalise_intensity(k, lf.grid_u, lf.grid_v, size_px), doc
