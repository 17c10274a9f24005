"""The procedural bas-relief: height (mm) with exact analytic gradients.

Features, all in frame-relative coordinates ``s = (u - cu) / F``, ``t = (v - cv) / F``
(``F = min(W, H)``, so the relief scales with the frame): broad mounds (reliefs), raised
plateaus with steep tanh edges, engraved strokes (Gaussian grooves along segments) and a
fine sinusoidal texture, multiplied by a smooth window that keeps the frame's border (where
spheres and white patches stand) on the flat base plane ``z = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The relief is flat outside |s|, |t| ≤ WINDOW_OUTER and untouched inside WINDOW_INNER.
WINDOW_INNER = 0.26
WINDOW_OUTER = 0.34


@dataclass(frozen=True)
class Relief:
    """Parameters of one procedural relief (from a seed); heights in relative units."""

    mounds: np.ndarray      # (K, 4): s0, t0, sigma, amplitude
    plateaus: np.ndarray    # (K, 6): s0, t0, radius, edge width, amplitude, aspect
    strokes: np.ndarray     # (K, 6): sA, tA, sB, tB, width, depth
    waves: np.ndarray       # (K, 4): ks, kt, phase, amplitude
    scale: float            # relative units → mm


def make_relief(seed: int, relief_mm: float) -> Relief:
    """Draw a relief from ``seed``, scaled so its height range is ``relief_mm``."""
    rng = np.random.default_rng([int(seed), 1001])
    k = 5
    mounds = np.column_stack([rng.uniform(-0.18, 0.18, k), rng.uniform(-0.18, 0.18, k),
                              rng.uniform(0.04, 0.09, k), rng.uniform(0.3, 0.6, k)])
    k = 3
    plateaus = np.column_stack([rng.uniform(-0.14, 0.14, k), rng.uniform(-0.14, 0.14, k),
                                rng.uniform(0.04, 0.08, k), rng.uniform(0.004, 0.008, k),
                                rng.uniform(0.35, 0.5, k), rng.uniform(0.6, 1.4, k)])
    k = 6
    a = rng.uniform(-0.2, 0.2, (k, 2))
    ang = rng.uniform(0, np.pi, k)
    length = rng.uniform(0.06, 0.18, k)
    b = a + length[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    strokes = np.column_stack([a, b, rng.uniform(0.003, 0.006, k), rng.uniform(0.15, 0.3, k)])
    k = 6
    lam = rng.uniform(0.012, 0.04, k)
    wang = rng.uniform(0, np.pi, k)
    waves = np.column_stack([2 * np.pi / lam * np.cos(wang), 2 * np.pi / lam * np.sin(wang),
                             rng.uniform(0, 2 * np.pi, k), rng.uniform(0.004, 0.008, k)])
    unit = Relief(mounds, plateaus, strokes, waves, 1.0)
    # normalise on a fixed grid so the relief does not depend on the frame size
    g = np.linspace(-0.5, 0.5, 401)
    s, t = np.meshgrid(g, g)
    hv, _, _ = _evaluate(unit, s, t)
    ptp = float(hv.max() - hv.min())
    return Relief(mounds, plateaus, strokes, waves, relief_mm / ptp if ptp > 0 else 0.0)


def _smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """C¹ smoothstep on [0, 1] and its derivative."""
    c = np.clip(x, 0.0, 1.0)
    return c * c * (3 - 2 * c), np.where((x > 0) & (x < 1), 6 * c * (1 - c), 0.0)


def _window_1d(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = (WINDOW_OUTER - np.abs(s)) / (WINDOW_OUTER - WINDOW_INNER)
    w, dw = _smoothstep(x)
    return w, dw * (-np.sign(s)) / (WINDOW_OUTER - WINDOW_INNER)


def _evaluate(rel: Relief, s: np.ndarray, t: np.ndarray):
    """Height and its partial derivatives d/ds, d/dt (relative units, before ``scale``)."""
    f = np.zeros_like(s)
    fs = np.zeros_like(s)
    ft = np.zeros_like(s)
    for s0, t0, sig, amp in rel.mounds:
        ds, dt = s - s0, t - t0
        e = amp * np.exp(-(ds * ds + dt * dt) / (2 * sig * sig))
        f += e
        fs -= e * ds / (sig * sig)
        ft -= e * dt / (sig * sig)
    for s0, t0, rad, wid, amp, asp in rel.plateaus:
        ds, dt = s - s0, (t - t0) * asp
        rho = np.sqrt(ds * ds + dt * dt) + 1e-12
        th = np.tanh((rho - rad) / wid)
        f += 0.5 * amp * (1 - th)
        drho = -0.5 * amp * (1 - th * th) / wid
        fs += drho * ds / rho
        ft += drho * dt * asp / rho
    for sa, ta, sb, tb, wid, depth in rel.strokes:
        es, et = sb - sa, tb - ta
        lam = np.clip(((s - sa) * es + (t - ta) * et) / (es * es + et * et), 0.0, 1.0)
        qs, qt = s - (sa + lam * es), t - (ta + lam * et)
        g = depth * np.exp(-(qs * qs + qt * qt) / (2 * wid * wid))
        f -= g
        fs += g * qs / (wid * wid)
        ft += g * qt / (wid * wid)
    for ks, kt, ph, amp in rel.waves:
        arg = ks * s + kt * t + ph
        f += amp * np.sin(arg)
        c = amp * np.cos(arg)
        fs += c * ks
        ft += c * kt
    ws, dws = _window_1d(s)
    wt, dwt = _window_1d(t)
    win = ws * wt
    return f * win, fs * win + f * dws * wt, ft * win + f * ws * dwt


def height_and_gradient(rel: Relief, u: np.ndarray, v: np.ndarray, *, size_px: tuple[int, int],
                        mm_per_px: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Height (mm) and its gradient in scene axes at pixel positions (u, v).

    Parameters
    ----------
    rel : Relief
    u, v : ndarray
        Pixel coordinates (any matching shape; u right, v down, origin at the centre of the
        top-left pixel).
    size_px : (W, H)
    mm_per_px : float

    Returns
    -------
    h_mm, dh_dx, dh_dy : float64 arrays
        Height above the base plane and its slopes along scene x (right) and y (up), mm/mm.
    """
    w, h = size_px
    frame = float(min(w, h))
    s = (np.asarray(u, np.float64) - (w - 1) / 2) / frame
    t = (np.asarray(v, np.float64) - (h - 1) / 2) / frame
    f, fs, ft = _evaluate(rel, s, t)
    # d/du = fs / frame (per px); x = u * mm_per_px, y = -v * mm_per_px
    k = rel.scale / (frame * mm_per_px)
    return f * rel.scale, fs * k, -ft * k


def normals_from_gradient(dh_dx: np.ndarray, dh_dy: np.ndarray) -> np.ndarray:
    """Unit normals ``normalize(-dh/dx, -dh/dy, 1)``, float64 (..., 3)."""
    n = np.stack([-dh_dx, -dh_dy, np.ones_like(dh_dx)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)
