"""Light → basis values and interpolation weights, exactly as the peer viewers evaluate them.

All functions take unit light directions ``(..., 3)`` (x right, y up, z to the camera) and
return float64 arrays. PTM terms are in Relight's order (FORMATS.md §4.6), HSH terms as
FORMATS.md §3.3 / CALIBRATION.md §5b, RBF and bilinear weights as FORMATS.md §4.6.
"""

from __future__ import annotations

import numpy as np

#: ``.ptm`` file index of each Relight-order PTM term: relight term k is file coefficient
#: ``RELIGHT_TO_PTM_INDEX[k]`` (file order a0…a5 = lx², ly², lx·ly, lx, ly, 1).
RELIGHT_TO_PTM_INDEX = (5, 3, 4, 0, 2, 1)
#: Relight-order index of each ``.ptm`` file coefficient (the inverse permutation).
PTM_TO_RELIGHT_INDEX = (3, 5, 4, 1, 2, 0)

#: θ clamps (radians below the horizon) used by the peers for HSH.
HSH_CLAMP_RELIGHT = 0.01
HSH_CLAMP_RTIVIEWER = 0.04
HSH_CLAMP_OPENLIME = 0.15

HSH_TERMS = (1, 4, 9, 16)


def _as_dirs(dirs: np.ndarray) -> np.ndarray:
    d = np.asarray(dirs, dtype=np.float64)
    if d.shape[-1] != 3:
        raise ValueError(f"directions must have a last axis of 3, got shape {d.shape}")
    return d


def ptm_basis(dirs: np.ndarray, terms: int = 6) -> np.ndarray:
    """PTM basis in Relight order ``[1, lx, ly, lx², lx·ly, ly²]`` (first 3 for ``terms=3``).

    Parameters
    ----------
    dirs : (..., 3) unit light directions.
    terms : 3 (first degree) or 6 (second degree).

    Returns
    -------
    (..., terms) float64.
    """
    d = _as_dirs(dirs)
    x, y = d[..., 0], d[..., 1]
    cols = [np.ones_like(x), x, y, x * x, x * y, y * y]
    if terms not in (3, 6):
        raise ValueError("PTM has 3 or 6 terms")
    return np.stack(cols[:terms], axis=-1)


def ptm_file_basis(dirs: np.ndarray) -> np.ndarray:
    """PTM basis in ``.ptm`` file order ``[lx², ly², lx·ly, lx, ly, 1]``, (..., 6) float64."""
    b = ptm_basis(dirs, 6)
    return b[..., list(PTM_TO_RELIGHT_INDEX)]


def hsh_basis(dirs: np.ndarray, terms: int = 9, *,
              theta_clamp_rad: float = HSH_CLAMP_RELIGHT) -> np.ndarray:
    """Hemispherical harmonics H0…H(terms−1) of FORMATS.md §3.3.

    Parameters
    ----------
    dirs : (..., 3) unit light directions.
    terms : 1, 4, 9 or 16.
    theta_clamp_rad : θ is clamped to ``π/2 − theta_clamp_rad`` (Relight 0.01, RTIViewer 0.04,
        OpenLIME 0.15).

    Returns
    -------
    (..., terms) float64.
    """
    if terms not in HSH_TERMS:
        raise ValueError("HSH has 1, 4, 9 or 16 terms")
    d = _as_dirs(dirs)
    phi = np.arctan2(d[..., 1], d[..., 0])
    phi = np.where(phi < 0, phi + 2 * np.pi, phi)
    theta = np.minimum(np.arccos(np.clip(d[..., 2], -1.0, 1.0)), np.pi / 2 - theta_clamp_rad)
    c = np.cos(theta)
    s = np.sqrt(np.maximum(c - c * c, 0.0))
    pi = np.pi
    out = [np.full_like(c, 1.0 / np.sqrt(2 * pi))]
    if terms >= 4:
        out += [np.sqrt(6 / pi) * np.cos(phi) * s,
                np.sqrt(3 / (2 * pi)) * (2 * c - 1),
                np.sqrt(6 / pi) * np.sin(phi) * s]
    if terms >= 9:
        cc = c * c - c
        out += [np.sqrt(30 / pi) * np.cos(2 * phi) * cc,
                np.sqrt(30 / pi) * np.cos(phi) * (2 * c - 1) * s,
                np.sqrt(5 / (2 * pi)) * (6 * c * c - 6 * c + 1),
                np.sqrt(30 / pi) * np.sin(phi) * (2 * c - 1) * s,
                np.sqrt(30 / pi) * np.sin(2 * phi) * cc]
    if terms >= 16:
        cc = c * c - c
        q = 5 * c * c - 5 * c + 1
        out += [2 * np.sqrt(35 / pi) * np.cos(3 * phi) * s ** 3,
                np.sqrt(210 / pi) * np.cos(2 * phi) * (2 * c - 1) * cc,
                2 * np.sqrt(21 / pi) * np.cos(phi) * s * q,
                np.sqrt(7 / (2 * pi)) * (20 * c ** 3 - 30 * c * c + 12 * c - 1),
                2 * np.sqrt(21 / pi) * np.sin(phi) * s * q,
                np.sqrt(210 / pi) * np.sin(2 * phi) * (2 * c - 1) * cc,
                2 * np.sqrt(35 / pi) * np.sin(3 * phi) * s ** 3]
    return np.stack(out, axis=-1)


# --------------------------------------------------------------------------------------------
# RBF light weights


def nearest_neighbour_chord(lights: np.ndarray) -> np.ndarray:
    """Chord distance from each light to its nearest other light, (N,) float64."""
    d = _as_dirs(lights)
    d2 = np.sum((d[:, None, :] - d[None, :, :]) ** 2, axis=-1)
    np.fill_diagonal(d2, np.inf)
    return np.sqrt(d2.min(axis=1))


def rbf_sigma_from_density(lights: np.ndarray, *, factor: float = 1.0) -> float:
    """Fixed RBF kernel width from the light density: ``factor`` × mean nearest-neighbour
    chord distance of the input lights (chord units, as Relight's ``sigma``)."""
    if len(lights) < 2:
        raise ValueError("need at least 2 lights")
    return float(factor * np.mean(nearest_neighbour_chord(lights)))


def rbf_weights_fixed(light: np.ndarray, lights: np.ndarray, sigma: float, *,
                      cut: float = 0.001) -> np.ndarray:
    """Relight's normalised-Gaussian weights (FORMATS.md §4.6, rbf, fixed ``sigma``).

    ``a_i = exp(−|l − L_i|²/σ²)`` normalised, weights ≤ ``cut`` dropped, renormalised.

    Parameters
    ----------
    light : (..., 3) query directions.  lights : (N, 3) sampled directions.

    Returns
    -------
    (..., N) float64 weights summing to 1.
    """
    q = _as_dirs(light)
    L = _as_dirs(lights)
    d2 = np.sum((q[..., None, :] - L) ** 2, axis=-1)
    # subtract the minimum for stability; normalisation removes the factor
    w = np.exp(-(d2 - d2.min(axis=-1, keepdims=True)) / (sigma * sigma))
    w /= w.sum(axis=-1, keepdims=True)
    w = np.where(w > cut, w, 0.0)
    return w / w.sum(axis=-1, keepdims=True)


def rbf_weights_adaptive(light: np.ndarray, lights: np.ndarray) -> np.ndarray:
    """Current OpenLIME adaptive RBF weights (FORMATS.md §4.6, since commit ec4972f).

    ``d_i = |l − L_i|``, ``m = Σ d_i e^{−2d_i} / Σ e^{−2d_i}``, ``ε = 8/m``,
    ``a_i = exp(−ε d_i²)`` normalised over all lights. Returns (..., N) float64.
    """
    q = _as_dirs(light)
    L = _as_dirs(lights)
    d = np.sqrt(np.sum((q[..., None, :] - L) ** 2, axis=-1))
    e = np.exp(-2.0 * d)
    m = np.sum(d * e, axis=-1, keepdims=True) / np.sum(e, axis=-1, keepdims=True)
    eps = 8.0 / np.maximum(m, 1e-12)
    x = eps * d * d
    w = np.exp(-(x - x.min(axis=-1, keepdims=True)))
    return w / w.sum(axis=-1, keepdims=True)


# --------------------------------------------------------------------------------------------
# Octahedral grid (bilinear)


def octahedral_coords(dirs: np.ndarray) -> np.ndarray:
    """Direction → octahedral square ``(X, Y)`` in [−1, 1]² (FORMATS.md §4.6), (..., 2)."""
    d = _as_dirs(dirs)
    s = np.abs(d).sum(axis=-1)
    return np.stack([(d[..., 0] + d[..., 1]) / s, (d[..., 1] - d[..., 0]) / s], axis=-1)


def octahedral_node_directions(resolution: int) -> np.ndarray:
    """Unit direction of every grid node, index ``x + y·R``, (R², 3) float64."""
    R = int(resolution)
    o = 2.0 * np.arange(R) / (R - 1) - 1.0
    oy, ox = np.meshgrid(o, o, indexing="ij")  # row y, column x → index x + y·R
    X = (ox - oy) / 2
    Y = (ox + oy) / 2
    Z = np.maximum(0.0, 1.0 - np.abs(X) - np.abs(Y))
    n = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def bilinear_weights(light: np.ndarray, resolution: int) -> np.ndarray:
    """Bilinear weights of the octahedral grid nodes at ``light`` (FORMATS.md §4.6).

    Returns (..., R²) float64, at most 4 non-zero per light, cell index ``x + y·R``.
    """
    R = int(resolution)
    oc = octahedral_coords(light)
    u = (oc[..., 0] + 1) / 2 * (R - 1)
    v = (oc[..., 1] + 1) / 2 * (R - 1)
    sx = np.clip(np.floor(u), 0, R - 2).astype(np.int64)
    sy = np.clip(np.floor(v), 0, R - 2).astype(np.int64)
    dx = u - sx
    dy = v - sy
    out = np.zeros(u.shape + (R * R,), dtype=np.float64)
    flat = out.reshape(-1, R * R)
    idx = np.arange(flat.shape[0])
    for ox, oy, w in ((0, 0, (1 - dx) * (1 - dy)), (1, 0, dx * (1 - dy)),
                      (0, 1, (1 - dx) * dy), (1, 1, dx * dy)):
        cell = ((sx + ox) + (sy + oy) * R).reshape(-1)
        np.add.at(flat, (idx, cell), w.reshape(-1))
    return out
