"""Flat field from matte white references: per-frame intensity factors ``k_i(p)``.

A matte white patch of albedo ``a`` on the base plane (normal ``+z``) records
``W_i(p) = a · k_i(p) · l_{z,i}(p)`` (INTERFACES.md §2), so ``W_i / l_z`` samples ``k_i``.
With only a few patches at the frame's edges, a free surface per frame (RTITool's quadratic,
CALIBRATION.md §2.5) must extrapolate into the centre and corners from small patches; it is
poorly conditioned. This module fits a physical model instead, in the log domain:

``log k_i(p) = c_i + [b_i·û + e_i·v̂] + log G_i(p) + log V(p; f)``

* ``G_i = cos^m α · (R/d)²`` from the 3D light positions (near model; 1 for directional
  lights) — the geometry that makes the field non-uniform;
* ``V = 1/(1 + r²/f²)²`` natural (cos⁴) vignetting, shared by every frame (one lens), its
  focal ``f`` fitted (or given) — the only part that bends the field at the corners;
* ``c_i`` the per-LED gain, and optionally a per-frame tilt ``b_i, e_i`` (``tilt=True``) that
  absorbs small lateral errors of calibrated positions.

``f`` is found by a bounded 1-D search (each trial solves the per-frame terms in closed form);
samples under half their frame's median (a cast shadow on a patch) are left out, then
samples more than 4 robust sigmas off are dropped, twice (dust, a partial shadow).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from calibration.intensity import (
    emission_factors,
    grid_points_mm,
    inverse_square_factors,
    light_z_components,
    normalise_intensity,
    vignetting_cos4,
)
from rtiacq.core.errors import CalibrationError
from rtiacq.core.geometry import uv_to_xy

__all__ = ["FlatField", "fit_flat_field", "geometry_intensity_grid", "intensity_grid",
           "sample_white", "white_frame_intensity"]


def sample_white(frame: np.ndarray, rects_px: list[tuple[int, int, int, int]], *,
                 cells: int = 5, inset: float = 0.1, saturation: float | None = 0.98,
                 origin_px: tuple[int, int] = (0, 0)) -> tuple[np.ndarray, np.ndarray]:
    """Mean linear value of ``cells × cells`` regular cells inside each white rectangle.

    Parameters
    ----------
    frame : (H, W) or (H, W, 3) float array, linear (RGB averaged)
        The whole frame, or a crop of it that holds every rectangle (see ``origin_px``).
    rects_px : list of (u0, v0, w, h)
        In full-frame pixels.
    cells : int
        Cells per rectangle side.
    inset : float
        Fraction of the rectangle left out at each side (edges blur into the background).
    saturation : float or None
        A cell with any channel of any pixel at or above this value is clipped: its value is
        NaN (:func:`fit_flat_field` leaves it out).
    origin_px : (u, v) int
        Full-frame pixel of ``frame[0, 0]`` when ``frame`` is a crop.

    Returns
    -------
    points_px : (S, 2) float64 cell centres (u, v), full-frame pixels
    values : (S,) float64 cell means (NaN where clipped)
    """
    a = np.asarray(frame, np.float32)
    peak = a.max(axis=2) if a.ndim == 3 else a
    if a.ndim == 3:
        a = a.mean(axis=2)
    ou, ov = (int(x) for x in origin_px)
    pts, vals = [], []
    for u0, v0, w, h in rects_px:
        eu, ev = inset * w, inset * h
        ub = np.linspace(u0 - 0.5 + eu, u0 + w - 0.5 - eu, cells + 1)
        vb = np.linspace(v0 - 0.5 + ev, v0 + h - 0.5 - ev, cells + 1)
        for j in range(cells):
            b0, b1 = int(np.ceil(vb[j] + 0.5)), int(np.floor(vb[j + 1] + 0.5))
            for i in range(cells):
                a0, a1 = int(np.ceil(ub[i] + 0.5)), int(np.floor(ub[i + 1] + 0.5))
                if a1 <= a0 or b1 <= b0:
                    continue
                cell = (slice(b0 - ov, b1 - ov), slice(a0 - ou, a1 - ou))
                clipped = saturation is not None and peak[cell].max() >= saturation
                vals.append(float("nan") if clipped else float(a[cell].mean()))
                pts.append(((a0 + a1 - 1) / 2.0, (b0 + b1 - 1) / 2.0))
    return np.asarray(pts, np.float64).reshape(-1, 2), np.asarray(vals, np.float64)


@dataclass(frozen=True)
class FlatField:
    """A fitted intensity field ``k_i(p)`` for every frame (unnormalised).

    Attributes
    ----------
    size_px : (W, H)
    coeffs : (N, 3) float64
        Per frame ``c_i, b_i, e_i`` (log gain and tilts in normalised coordinates).
    focal_px : float or None
        Vignetting focal length (None: no vignetting).
    positions_mm : (N, 3) float64 or None
        Light positions of the near model (None: directional).
    mm_per_px, radius_mm, emission_exponent : the geometry's parameters.
    residual_rms : float
        RMS relative residual on the white samples (report it).
    n_samples, n_rejected : int
        White samples used (all frames together) and dropped as outliers or shadowed.
    """

    size_px: tuple[int, int]
    coeffs: np.ndarray
    focal_px: float | None
    positions_mm: np.ndarray | None
    mm_per_px: float
    radius_mm: float
    emission_exponent: float
    residual_rms: float
    n_samples: int
    n_rejected: int

    def evaluate(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``k_i`` at pixel positions; (N, *u.shape) float64."""
        u = np.asarray(u, np.float64)
        v = np.asarray(v, np.float64)
        uh, vh = _norm_uv(u, v, self.size_px)
        c = self.coeffs
        shape = (len(c),) + (1,) * u.ndim
        logk = (c[:, 0].reshape(shape) + c[:, 1].reshape(shape) * uh[None]
                + c[:, 2].reshape(shape) * vh[None])
        k = np.exp(logk) * vignetting_cos4(u, v, self.size_px, focal_px=self.focal_px)[None]
        if self.positions_mm is not None:
            k *= self._geometry(u, v)
        return k

    def _geometry(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        x, y = uv_to_xy(u, v, self.size_px, mm_per_px=self.mm_per_px)
        pts = np.stack([x, y, np.zeros_like(x)], axis=-1)
        return (inverse_square_factors(self.positions_mm, pts, self.radius_mm)
                * emission_factors(self.positions_mm, pts, exponent=self.emission_exponent))


def _norm_uv(u: np.ndarray, v: np.ndarray, size_px: tuple[int, int]
             ) -> tuple[np.ndarray, np.ndarray]:
    w, h = size_px
    s = max(w - 1, h - 1) / 2.0
    return (u - (w - 1) / 2.0) / s, (v - (h - 1) / 2.0) / s


def fit_flat_field(values: np.ndarray, points_px: np.ndarray, size_px: tuple[int, int], *,
                   positions_mm: np.ndarray | None = None, directions: np.ndarray | None = None,
                   mm_per_px: float = 1.0, radius_mm: float | None = None,
                   emission_exponent: float = 1.0, focal_px: float | None | str = "fit",
                   tilt: bool = False) -> FlatField:
    """Fit every frame's intensity field to white-reference samples.

    Parameters
    ----------
    values : (N, S) float
        Linear white values per frame at the sample points (e.g. :func:`sample_white`).
    points_px : (S, 2) float
        Sample positions (u, v), pixels.
    size_px : (W, H)
    positions_mm : (N, 3) float, optional
        Light positions (scene axes, units of ``mm_per_px``): the near model. Without them the
        lights are directional and ``G_i = 1``.
    directions : (N, 3) float, optional
        Directional lights: their ``l_z`` divides the white values (else taken as constant).
    mm_per_px : float
        Base-plane scale (the unit of ``positions_mm`` per pixel).
    radius_mm : float, optional
        Reference distance of ``(R/d)²`` (default: median light distance).
    emission_exponent : float
        ``m`` of the LED pattern ``cos^m α`` (1: Lambertian LED).
    focal_px : "fit", float or None
        Vignetting focal in pixels: fitted, given, or None for no vignetting.
    tilt : bool
        Also fit a per-frame linear tilt.

    Returns
    -------
    FlatField

    Raises
    ------
    CalibrationError
        No usable (positive) white sample in some frame.
    """
    y = np.asarray(values, np.float64)
    pts = np.asarray(points_px, np.float64).reshape(-1, 2)
    n, s = y.shape
    if s != len(pts):
        raise ValueError(f"{s} values per frame but {len(pts)} points")
    pos = None if positions_mm is None else np.asarray(positions_mm, np.float64).reshape(n, 3)
    if pos is not None and radius_mm is None:
        radius_mm = float(np.median(np.linalg.norm(pos, axis=1)))
    radius = float(radius_mm or 1.0)
    u, v = pts[:, 0], pts[:, 1]
    x, yy = uv_to_xy(u, v, size_px, mm_per_px=mm_per_px)
    p3 = np.stack([x, yy, np.zeros_like(x)], axis=-1)
    if pos is not None:
        lz = light_z_components(pos, p3)
        geo = inverse_square_factors(pos, p3, radius) * emission_factors(
            pos, p3, exponent=emission_exponent)
    else:
        lz = (np.ones((n, s)) if directions is None else
              np.repeat(np.asarray(directions, np.float64).reshape(n, 3)[:, 2:3], s, axis=1))
        geo = np.ones((n, s))
    ok = (y > 0) & (lz > 1e-3) & np.isfinite(y)
    # a sample far below its frame's median is in a cast shadow (a sphere's, at grazing light)
    med = np.array([np.median(y[i, ok[i]]) if ok[i].any() else 0.0 for i in range(n)])
    ok &= y >= 0.5 * med[:, None]
    if not ok.any(axis=1).all():
        bad = int(np.argmin(ok.any(axis=1))) + 1
        raise CalibrationError(f"frame {bad}: no usable white-reference sample (all dark or "
                               "saturated); check the white regions or pass --white none")
    target = np.where(ok, np.log(np.where(ok, y, 1.0)) - np.log(np.where(ok, lz, 1.0))
                      - np.log(np.where(ok, geo, 1.0)), 0.0)
    uh, vh = _norm_uv(u, v, size_px)
    basis = np.stack([np.ones(s), uh, vh], axis=1) if tilt else np.ones((s, 1))
    r2 = (u - (size_px[0] - 1) / 2) ** 2 + (v - (size_px[1] - 1) / 2) ** 2

    def solve(q: float, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lv = -2.0 * np.log1p(q * r2)  # log V with q = 1/f²
        t = target - lv[None]
        coef = np.zeros((n, 3))
        res = np.zeros((n, s))
        for i in range(n):
            m = mask[i]
            c, *_ = np.linalg.lstsq(basis[m], t[i, m], rcond=None)
            coef[i, :basis.shape[1]] = c
            res[i] = t[i] - basis @ c
        return coef, np.where(mask, res, 0.0)

    def cost(q: float, mask: np.ndarray) -> float:
        return float((solve(q, mask)[1] ** 2).sum())

    w_ = max(size_px)
    q_hi = 1.0 / (0.3 * w_) ** 2
    mask = ok.copy()
    q = 0.0
    n_rej = 0
    for _pass in range(3):
        if focal_px == "fit":
            qs = np.linspace(0.0, q_hi, 41)
            cs = [cost(qq, mask) for qq in qs]
            j = int(np.argmin(cs))
            lo, hi = qs[max(j - 1, 0)], qs[min(j + 1, len(qs) - 1)]
            q = float(minimize_scalar(cost, args=(mask,), bounds=(lo, hi),
                                      method="bounded", options={"xatol": q_hi * 1e-5}).x)
            if cost(0.0, mask) <= cost(q, mask):
                q = 0.0
        elif focal_px is None:
            q = 0.0
        else:
            q = 1.0 / float(focal_px) ** 2
        coef, res = solve(q, mask)
        if _pass < 2:
            mad = float(np.median(np.abs(res[mask]))) * 1.4826
            new = mask & (np.abs(res) <= max(4 * mad, 1e-6))
            if new.sum() == mask.sum() or not new.any(axis=1).all():
                break
            n_rej += int(mask.sum() - new.sum())
            mask = new
    rms = float(np.sqrt(np.mean(res[mask] ** 2)))
    f = None if q <= 0 else float(1.0 / np.sqrt(q))
    return FlatField(size_px=(int(size_px[0]), int(size_px[1])), coeffs=coef, focal_px=f,
                     positions_mm=pos, mm_per_px=float(mm_per_px), radius_mm=radius,
                     emission_exponent=float(emission_exponent), residual_rms=rms,
                     n_samples=int(mask.sum()), n_rejected=n_rej)


def intensity_grid(flat: FlatField, grid_u: np.ndarray, grid_v: np.ndarray) -> np.ndarray:
    """The ``intensity`` of ``lightfield.npz``: ``k_i`` at the grid nodes, normalised.

    Parameters
    ----------
    flat : FlatField
    grid_u : (G,) float, grid_v : (G,) float
        Node pixel coordinates (``LightField.grid_nodes``).

    Returns
    -------
    (N, G, G) float32
        Median over the frames at the image centre = 1 (INTERFACES.md §3).
    """
    uu, vv = np.meshgrid(np.asarray(grid_u, np.float64), np.asarray(grid_v, np.float64))
    k = flat.evaluate(uu, vv)
    return normalise_intensity(k, grid_u, grid_v, flat.size_px)


def geometry_intensity_grid(positions_mm: np.ndarray, grid_u: np.ndarray, grid_v: np.ndarray,
                            size_px: tuple[int, int], *, mm_per_px: float = 1.0,
                            radius_mm: float | None = None, emission_exponent: float = 1.0,
                            focal_px: float | None = None) -> np.ndarray:
    """``intensity`` without a white reference: ``cos^m α · (R/d)² · V`` at the nodes, normalised.

    Returns
    -------
    (N, G, G) float32
    """
    pos = np.asarray(positions_mm, np.float64).reshape(-1, 3)
    pts = grid_points_mm(grid_u, grid_v, size_px, mm_per_px=mm_per_px)
    r = float(radius_mm or np.median(np.linalg.norm(pos, axis=1)))
    k = inverse_square_factors(pos, pts, r) * emission_factors(pos, pts,
                                                               exponent=emission_exponent)
    uu, vv = np.meshgrid(np.asarray(grid_u, np.float64), np.asarray(grid_v, np.float64))
    k = k * vignetting_cos4(uu, vv, size_px, focal_px=focal_px)[None]
    return normalise_intensity(k, grid_u, grid_v, size_px)


def white_frame_intensity(white_frame: np.ndarray, grid_u: np.ndarray, grid_v: np.ndarray, *,
                          lz: np.ndarray | None = None, degree: int = 4, block_px: int = 8
                          ) -> np.ndarray:
    """``k_i`` at the grid nodes from a frame of a white board under light i (unnormalised).

    The board fills the view in the object plane (CALIBRATION.md §2.5, separate white-target
    frames): it records ``a · k_i(p) · l_{z,i}(p)``. The frame is averaged in blocks, a
    smooth surface (polynomial of ``degree`` in normalised coordinates, fitted to the log)
    is fitted by least squares, evaluated at the nodes and divided by ``l_z`` when given.
    Unlike a Gaussian low-pass it has no edge bias on the steep falloff of a near light.
    Normalise the stacked result with :func:`calibration.intensity.normalise_intensity`.

    Parameters
    ----------
    white_frame : (H, W) or (H, W, 3) float, linear
    grid_u : (Gu,) float, grid_v : (Gv,) float
    lz : (Gv, Gu) float, optional
        ``l_z`` of light i at the nodes.
    degree : int
    block_px : int

    Returns
    -------
    (Gv, Gu) float64
    """
    import cv2

    a = np.asarray(white_frame, np.float32)
    y = a.mean(axis=2) if a.ndim == 3 else a
    h, w = y.shape
    b = max(1, int(block_px))
    nh, nw = h // b, w // b
    blocks = cv2.resize(y[:nh * b, :nw * b], (nw, nh), interpolation=cv2.INTER_AREA)
    bu = (np.arange(nw) * b + (b - 1) / 2.0)[None, :] * np.ones((nh, 1))
    bv = (np.arange(nh) * b + (b - 1) / 2.0)[:, None] * np.ones((1, nw))
    ok = blocks > 0
    size = (w, h)

    def design(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        uh, vh = _norm_uv(u, v, size)
        return np.stack([uh ** i * vh ** j for i in range(degree + 1)
                         for j in range(degree + 1 - i)], axis=-1)

    coef, *_ = np.linalg.lstsq(design(bu[ok], bv[ok]), np.log(blocks[ok].astype(np.float64)),
                               rcond=None)
    uu, vv = np.meshgrid(np.asarray(grid_u, np.float64), np.asarray(grid_v, np.float64))
    k = np.exp(design(uu, vv) @ coef)
    if lz is not None:
        k = k / np.maximum(np.asarray(lz, np.float64), 1e-6)
    return k
