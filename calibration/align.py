"""Inter-frame drift, measured on light-robust gradient images and solved over the stack.

Convention (INTERFACES.md §2): a frame's drift ``(du, dv)`` says that a scene point seen at
``(u, v)`` in frame 1 appears at ``(u + du, v + dv)`` in that frame; frame 1 is ``(0, 0)``.

Why a graph: frames of an RTI stack are lit from everywhere, so a frame lit from the left
and one lit from the right of an untextured relief show different images (each is roughly the
relief's slope along its light's azimuth), and no signal matches them reliably. Frames with
*similar* lights do look alike. So every frame is matched against the few frames that look
most like it (chosen by the phase-correlation response on small copies), a spanning tree
keeps the graph connected, and the absolute drifts are the robust least-squares solution of
all those pairwise shifts with frame 1 fixed (CALIBRATION.md §3: chaining along neighbours
instead of matching everything to one frame, but without the error build-up of a chain).

The signal is the gradient magnitude of the luminance divided by a broad local mean, clipped
at its 90th percentile (see :func:`gradient_image`). A pairwise shift is phase correlation
of the whole working crops (any shift up to the margin), then a fit of the slope of the
cross-power spectrum's phase (exact for a sub-pixel shift: no resampling, no interpolation
bias). With light directions, :meth:`DriftEstimator.solve` can also refine the result
against each frame's leave-one-out Lambertian prediction (``calibration._drift_model``).

Limits (measured, tests/calibration/test_align.py): on a textured relief lit from the 49
SynthRTI directions the graph alone is within 0.13 px (mean 0.04). On the simulator's
untextured stone relief the graph alone is biased by up to ~1 px at 10° elevation (a shading
feature appears displaced toward or away from its light; no pairwise match of differently lit
images can tell that from a drift); given the lights, the refinement against leave-one-out
Lambertian predictions brings it to 0.026 px max (mean 0.008) for 20 px drifts and 0.015 px
on a stack that did not move; on the multi-material scene (specular metal and gold regions,
left out of the matching) 0.05 px with 20 px drifts and 0.033 px stationary.

Streaming: :meth:`DriftEstimator.add` takes each frame as it is decoded and keeps only the
small working crop of its signal (default a central square of 192 px plus the margin, at full
resolution); :meth:`DriftEstimator.solve` does the matching once all frames are in.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np

from calibration._drift_model import refine_with_model
from calibration._drift_signal import (
    _LOCAL_SIGMA_PX,
    gradient_image,
    luminance,
    pair_shift,
    phase_shift,
    spectrum,
)

__all__ = ["DriftEstimator", "DriftResult", "gradient_image", "measure_drift"]

_TINY_FACTOR = 4  # downscale of the copies used to choose each frame's neighbours


@dataclass(frozen=True)
class DriftResult:
    """Drift of every frame relative to frame 1 (index 0).

    Attributes
    ----------
    shifts_px : (N, 2) float64
        ``(du, dv)`` per frame in full-resolution pixels; row 0 is ``(0, 0)``.
    confidence : (N,) float64
        Per frame, the best phase-correlation response among its pairs (0–1; below ~0.05 the
        frame matched nothing well).
    residual_px : (N,) float64
        Per frame, the RMS disagreement of its pairwise shifts with the solution (px): a
        measure of the sub-pixel error.
    pairs : (E, 2) int
        The frame pairs that were matched.
    region_px : (u0, v0, w, h)
        The working crop, full-resolution pixels.
    """

    shifts_px: np.ndarray
    confidence: np.ndarray
    residual_px: np.ndarray
    pairs: np.ndarray
    region_px: tuple[int, int, int, int]


class DriftEstimator:
    """Collects each frame's matching signal, then solves the drift of the whole stack.

    Parameters
    ----------
    size_px : (W, H)
        Frame size in pixels.
    region : (u0, v0, w, h), optional
        Scene rectangle to match on (full-resolution pixels, textured, free of spheres);
        default a central square of ``window_px``.
    window_px : int
        Side of the default working square.
    max_drift_px : float
        Largest drift expected; the crop keeps this margin around the region.
    sigma_px : float
        Gaussian blur of the signal, pixels.
    neighbours : int
        How many most-similar frames each frame is matched against.
    """

    def __init__(self, size_px: tuple[int, int], *, region: tuple[int, int, int, int] | None = None,
                 window_px: int = 192, max_drift_px: float = 24.0, sigma_px: float = 1.5,
                 neighbours: int = 6) -> None:
        w, h = (int(size_px[0]), int(size_px[1]))
        self.size_px = (w, h)
        self.margin = int(np.ceil(max_drift_px)) + 2
        m = self.margin
        if region is None:
            side = int(min(window_px, w - 2 * m, h - 2 * m))
            region = ((w - side) // 2, (h - side) // 2, side, side)
        u0, v0, rw, rh = (int(x) for x in region)
        # keep the margin inside the frame; sizes the FFTs like (2^a 3^b 5^c)
        rw, rh = _fft_size_at_most(min(rw, w - 2 * m)), _fft_size_at_most(min(rh, h - 2 * m))
        if rw < 32 or rh < 32:
            raise ValueError(f"frame {w}x{h} too small to match a 32 px window with a {m} px "
                             "drift margin")
        grow = (cv2.getOptimalDFTSize(rw + 2 * m) - rw - 2 * m) // 2
        grow_v = (cv2.getOptimalDFTSize(rh + 2 * m) - rh - 2 * m) // 2
        if grow == grow_v and rw + 2 * (m + grow) <= w and rh + 2 * (m + grow) <= h:
            m = self.margin = m + grow
        u0 = int(np.clip(u0, m, w - m - rw))
        v0 = int(np.clip(v0, m, h - m - rh))
        self.region_px = (u0, v0, rw, rh)
        self.sigma_px = float(sigma_px)
        self.neighbours = int(neighbours)
        self._crops: list[np.ndarray] = []
        self._tiny: list[np.ndarray] = []
        self._lum: list[np.ndarray] = []
        self._cwin = cv2.createHanningWindow((rw + 2 * m, rh + 2 * m), cv2.CV_32F)

    @property
    def n_frames(self) -> int:
        """Frames added so far."""
        return len(self._crops)

    def add(self, frame: np.ndarray) -> None:
        """Keep the working crop of ``frame``'s signal.

        Parameters
        ----------
        frame : (H, W) or (H, W, 3) array
            The frame at full resolution, any dtype, linear or sRGB (one encoding for all).
        """
        a = np.asarray(frame)
        if (a.shape[1], a.shape[0]) != self.size_px:
            raise ValueError(f"frame {len(self._crops) + 1} is {a.shape[1]}x{a.shape[0]}, "
                             f"expected {self.size_px[0]}x{self.size_px[1]}")
        u0, v0, rw, rh = self.region_px
        m = self.margin
        pad = int(np.ceil(3 * max(self.sigma_px, _LOCAL_SIGMA_PX))) + 2
        w, h = self.size_px
        a0, b0 = max(0, u0 - m - pad), max(0, v0 - m - pad)
        a1, b1 = min(w, u0 + rw + m + pad), min(h, v0 + rh + m + pad)
        sig = gradient_image(a[b0:b1, a0:a1], sigma_px=self.sigma_px)
        crop = np.ascontiguousarray(sig[v0 - m - b0:v0 - m - b0 + rh + 2 * m,
                                        u0 - m - a0:u0 - m - a0 + rw + 2 * m])
        self._crops.append(crop)
        lum = luminance(a[v0 - m:v0 + rh + m, u0 - m:u0 + rw + m])
        self._lum.append(np.ascontiguousarray(lum))
        tw, th = max(8, crop.shape[1] // _TINY_FACTOR), max(8, crop.shape[0] // _TINY_FACTOR)
        self._tiny.append(cv2.resize(crop, (tw, th), interpolation=cv2.INTER_AREA))

    # -- solving -----------------------------------------------------------------------------
    def _choose_pairs(self) -> np.ndarray:
        n = self.n_frames
        if n < 2:
            return np.zeros((0, 2), dtype=int)
        tiny = self._tiny
        win = cv2.createHanningWindow((tiny[0].shape[1], tiny[0].shape[0]), cv2.CV_32F)
        sim = np.zeros((n, n))
        for i in range(n):
            for j in range(i + 1, n):
                sim[i, j] = sim[j, i] = phase_shift(tiny[i], tiny[j], win)[2]
        pairs: set[tuple[int, int]] = set()
        k = min(self.neighbours, n - 1)
        for i in range(n):
            row = sim[i].copy()
            row[i] = -np.inf
            for j in np.argsort(row)[::-1][:k]:
                pairs.add((min(i, int(j)), max(i, int(j))))
        # maximum spanning tree (Kruskal) so that every frame connects to frame 1
        parent = list(range(n))

        def find(x: int) -> int:
            while parent[x] != x:
                parent[x] = parent[parent[x]]
                x = parent[x]
            return x

        iu, ju = np.triu_indices(n, 1)
        for e in np.argsort(sim[iu, ju])[::-1]:
            a, b = int(iu[e]), int(ju[e])
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[ra] = rb
                pairs.add((a, b))
        return np.array(sorted(pairs), dtype=int)

    def solve(self, *, directions: np.ndarray | None = None) -> DriftResult:
        """Drift of every added frame relative to the first.

        Parameters
        ----------
        directions : (N, 3) float, optional
            Light direction per frame (nominal or calibrated). With them, the graph's
            solution is refined against each frame's leave-one-out Lambertian prediction, which
            removes the light-dependent bias of matching differently lit frames.

        Returns
        -------
        DriftResult
        """
        n = self.n_frames
        if n == 0:
            raise ValueError("no frames added")
        pairs = self._choose_pairs()
        # every frame is in some pair (the spanning tree): each crop's spectrum once
        spec = [spectrum(c, self._cwin) for c in self._crops] if len(pairs) else []
        shape = self._crops[0].shape
        # (du, dv, response) of frame j's content against frame i's, full-resolution px
        meas = np.array([pair_shift(spec[i], spec[j], shape) for i, j in pairs]).reshape(-1, 3)
        d, resp = meas[:, :2], np.clip(meas[:, 2], 1e-3, None)
        shifts = np.zeros((n, 2))
        resid = np.zeros(n)
        conf = np.ones(n)
        if len(pairs):
            weights = resp.copy()
            for _ in range(8):  # IRLS with Cauchy weights on the residual length
                shifts = _solve_graph(n, pairs, d, weights)
                r = np.linalg.norm(shifts[pairs[:, 1]] - shifts[pairs[:, 0]] - d, axis=1)
                delta = 0.1  # Cauchy weights: gross mismatches (r ≫ 0.1 px) fade out
                weights = resp / (1.0 + (r / delta) ** 2)
            for f in range(n):
                sel = (pairs[:, 0] == f) | (pairs[:, 1] == f)
                resid[f] = float(np.sqrt(np.mean(r[sel] ** 2))) if sel.any() else 0.0
                conf[f] = float(resp[sel].max()) if sel.any() else 0.0
            conf[0] = 1.0
        if directions is not None and n >= 8:  # the graph only needs to be within ~1 px
            _u0, _v0, rw, rh = self.region_px
            shifts, resid, *_quality = refine_with_model(
                self._lum, shifts, np.asarray(directions), margin=self.margin, size=(rw, rh))
        return DriftResult(shifts, conf, resid, pairs, self.region_px)


def _fft_size_at_most(n: int) -> int:
    """Largest size ≤ n whose DFT is fast (only factors 2, 3, 5)."""
    for k in range(int(n), 0, -1):
        if cv2.getOptimalDFTSize(k) == k:
            return k
    return int(n)


def _solve_graph(n: int, pairs: np.ndarray, d: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Weighted least squares for ``s_j − s_i ≈ d_ij`` with ``s_0 = 0``; (N, 2)."""
    a = np.zeros((len(pairs), n))
    a[np.arange(len(pairs)), pairs[:, 1]] = 1.0
    a[np.arange(len(pairs)), pairs[:, 0]] -= 1.0
    sw = np.sqrt(w)[:, None]
    sol, *_ = np.linalg.lstsq(a[:, 1:] * sw, d * sw, rcond=None)
    return np.vstack([np.zeros((1, 2)), sol])


def measure_drift(frames: Iterable[np.ndarray], *, region: tuple[int, int, int, int] | None = None,
                  window_px: int = 192, max_drift_px: float = 24.0, neighbours: int = 6,
                  directions: np.ndarray | None = None) -> DriftResult:
    """Drift of every frame relative to frame 1 (INTERFACES.md §2 sign).

    Parameters
    ----------
    frames : iterable of (H, W) or (H, W, 3) arrays
        The frames in order at full resolution (consumed once; only small crops are kept).
    region, window_px, max_drift_px, neighbours
        As :class:`DriftEstimator`.

    Returns
    -------
    DriftResult
    """
    est: DriftEstimator | None = None
    for fr in frames:
        a = np.asarray(fr)
        if est is None:
            est = DriftEstimator((a.shape[1], a.shape[0]), region=region, window_px=window_px,
                                 max_drift_px=max_drift_px, neighbours=neighbours)
        est.add(a)
    if est is None:
        raise ValueError("no frames given")
    return est.solve(directions=directions)
