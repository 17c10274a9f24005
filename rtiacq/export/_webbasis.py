"""The quantised PCA ``basis`` of rbf/bilinear web models (FORMATS.md §4.5) and ``mycc``.

Layout ``basis[(q·D + i)·3 + k]``: q = 0 the mean (stored ``mean·255``, decoded ``/255``),
q ≥ 1 PCA plane q−1 (stored ``127 + range·eigen`` with ``range = 127/max|eigen|``, decoded
``(stored − 127)/range``); i the light or grid node, k = R, G, B.
"""

from __future__ import annotations

import numpy as np

from rtiacq.export._quant import printed

#: OpenLIME's YCoCg-like → RGB map of ``mycc``: G = Y + Cg/2, B = Y − Cg/2 − Co/2, R = B + Co;
#: rows R, G, B; columns Y, Co, Cg.
YCC_TO_RGB = np.array([[1.0, 0.5, -0.5],
                       [1.0, 0.0, 0.5],
                       [1.0, -0.5, -0.5]])


def encode_basis(mean: np.ndarray, basis: np.ndarray) -> tuple[list[int], list[float]]:
    """Quantise mean (D, 3) (0–1) and basis (M, D, 3) into the flat int list and ``range`` (M,)."""
    M = basis.shape[0]
    mx = np.abs(basis.reshape(M, -1)).max(axis=1)
    rng = 127.0 / np.maximum(mx, 1e-12)
    # the JSON prints the range: use it as it will be read back
    rng = printed(rng)
    q0 = np.clip(np.rint(mean.astype(np.float64) * 255.0), 0, 255)
    qs = np.clip(np.rint(127.0 + rng[:, None, None] * basis.astype(np.float64)), 0, 255)
    flat = np.concatenate([q0.reshape(-1), qs.reshape(-1)]).astype(np.int64)
    return flat.tolist(), rng.tolist()


def decode_basis(stored: np.ndarray, ranges: np.ndarray, n_dims: int,
                 n_planes: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat stored ints → mean (D, 3) and basis (M, D, 3), float64, 0–1 scale (OpenLIME)."""
    a = np.asarray(stored, dtype=np.float64).reshape(n_planes + 1, n_dims, 3)
    mean = a[0] / 255.0
    basis = (a[1:] - 127.0) / np.asarray(ranges, dtype=np.float64)[:n_planes, None, None]
    return mean, basis


def mycc_to_mrgb(mean: np.ndarray, basis: np.ndarray, n_chroma_jpegs: int) -> tuple[np.ndarray, np.ndarray]:
    """Turn a ``mycc`` model into the equivalent ``mrgb`` mean and basis (exact, linear).

    JPEG j < ``n_chroma_jpegs`` (Relight's ``yccplanes[1]`` rule, FORMATS.md §8) holds one Y,
    one Co and one Cg plane, each adding only its own channel of its basis vector; every other
    plane adds its basis vector's Y channel to Y. Then Y, Co, Cg → R, G, B by :data:`YCC_TO_RGB`.
    """
    M = basis.shape[0]
    masked = np.zeros_like(basis)
    for p in range(M):
        j, k = divmod(p, 3)
        if j < n_chroma_jpegs:
            masked[p, :, k] = basis[p, :, k]
        else:
            masked[p, :, 0] = basis[p, :, 0]
    return mean @ YCC_TO_RGB.T, masked @ YCC_TO_RGB.T
