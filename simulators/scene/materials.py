"""Materials: albedo, a GGX specular lobe with roughness and metalness, region layouts.

Shading per INTERFACES.md §2: ``I = k · (albedo · max(0, n·l) + specular)``. With the
BRDF ``f = albedo/π + f_spec`` and ``E⊥ = π k`` the specular term is
``π · f_spec · (n·l) = D'·F·G / (4 (n·v))`` where ``D' = π D`` (GGX, α = roughness²),
``F`` Schlick's Fresnel from ``F0``, ``G`` Smith–Schlick. ``albedo`` is the diffuse albedo:
``(1 − metalness) · base colour``; metals take ``F0 = base colour``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simulators.scene._fastops import map_times_vec


@dataclass(frozen=True)
class Material:
    """One material; colours linear RGB in [0, 1]."""

    name: str
    albedo_rgb: tuple[float, float, float]
    specular: float      # F0 of a dielectric (ignored where metalness = 1)
    roughness: float     # perceptual roughness in (0, 1]; 0 = mirror
    metalness: float

    @property
    def diffuse_rgb(self) -> np.ndarray:
        return (1.0 - self.metalness) * np.asarray(self.albedo_rgb, np.float64)

    @property
    def f0_rgb(self) -> np.ndarray:
        base = np.asarray(self.albedo_rgb, np.float64)
        return (1.0 - self.metalness) * self.specular + self.metalness * base

    def to_json(self, index: int) -> dict:
        return {"index": index, "name": self.name, "albedo_rgb": list(self.albedo_rgb),
                "specular": self.specular, "roughness": self.roughness,
                "metalness": self.metalness}


LIBRARY = {
    "stone": Material("stone", (0.42, 0.40, 0.36), 0.04, 0.75, 0.0),
    "metal": Material("metal", (0.62, 0.62, 0.64), 0.0, 0.35, 1.0),
    "ceramic": Material("ceramic", (0.74, 0.71, 0.65), 0.05, 0.2, 0.0),
    "wood": Material("wood", (0.45, 0.30, 0.18), 0.04, 0.55, 0.0),
    "plaster": Material("plaster", (0.80, 0.79, 0.76), 0.0, 1.0, 0.0),
    "gold": Material("gold", (1.0, 0.77, 0.34), 0.0, 0.3, 1.0),
    "white": Material("white", (0.90, 0.90, 0.90), 0.0, 1.0, 0.0),
    "black_sphere": Material("black_sphere", (0.03, 0.03, 0.03), 0.04, 0.0, 0.0),
    "chrome_sphere": Material("chrome_sphere", (0.55, 0.55, 0.55), 0.0, 0.0, 1.0),
}

#: the materials of ``--material multi``, in region order
MULTI = ("stone", "ceramic", "metal", "wood", "gold", "plaster")


def region_map(size_px: tuple[int, int], n_regions: int, seed: int) -> np.ndarray:
    """Voronoi regions over the frame centre: (H, W) int index into ``range(n_regions)``.

    The seeds lie in the relief area; the first region also holds the border.
    """
    w, h = size_px
    f = float(min(w, h))
    rng = np.random.default_rng([int(seed), 3003])
    seeds = rng.uniform(-0.25, 0.25, (2 * n_regions, 2))
    s = (np.arange(w) - (w - 1) / 2) / f
    t = (np.arange(h) - (h - 1) / 2) / f
    best = np.full((h, w), np.inf)
    idx = np.zeros((h, w), np.int32)
    for j, (s0, t0) in enumerate(seeds):
        d = (s[None, :] - s0) ** 2 + (t[:, None] - t0) ** 2
        closer = d < best
        best = np.where(closer, d, best)
        idx[closer] = j % n_regions
    border = np.maximum(np.abs(s)[None, :], np.abs(t)[:, None]) > 0.34
    idx[border] = 0
    return idx


@dataclass(frozen=True, eq=False)
class SpecularSetup:
    """Per-pixel GGX constants that do not depend on the light (orthographic view).

    ``alpha2`` (α²), ``k`` (Smith–Schlick k = α/2) and ``c = G1(v) / (4 n·v)`` are (H, W)
    float32; ``c`` is 0 where the material has no specular lobe. ``f0`` is (3,) for a single
    material or (H, W, 3).
    """

    alpha2: np.ndarray
    k: np.ndarray
    c: np.ndarray
    f0: np.ndarray


def specular_setup(n_dot_v: np.ndarray, roughness: np.ndarray, f0: np.ndarray,
                   active: np.ndarray) -> SpecularSetup:
    """Pre-compute :class:`SpecularSetup` (float32)."""
    a = np.maximum(np.asarray(roughness, np.float32), np.float32(0.02)) ** 2
    kk = a / 2
    nv = np.maximum(n_dot_v, np.float32(1e-4))
    c = (nv / (nv * (1 - kk) + kk)) / (4 * nv) * active
    return SpecularSetup((a * a).astype(np.float32), kk.astype(np.float32),
                         c.astype(np.float32), np.asarray(f0, np.float32))


def specular_term(sp: SpecularSetup, n_dot_l: np.ndarray, n_dot_h: np.ndarray,
                  v_dot_h: np.ndarray | float) -> np.ndarray:
    """Specular term ``π f_spec (n·l)`` (module notes) as (H, W, 3) float32.

    ``n_dot_l`` must already be 0 where the point is unlit; ``v_dot_h`` is a scalar for a
    directional light (orthographic view) or (H, W).
    """
    f32 = np.float32
    nl = np.maximum(n_dot_l, f32(0))
    den = n_dot_h * n_dot_h * (sp.alpha2 - f32(1)) + f32(1)
    base = sp.alpha2 / (den * den)
    base *= nl / (nl * (f32(1) - sp.k) + sp.k + f32(1e-12))
    base *= sp.c
    fres = np.asarray((f32(1) - np.clip(v_dot_h, 0, 1)) ** 5, np.float32)
    fresnel = sp.f0 + (f32(1) - sp.f0) * (fres[..., None] if fres.ndim else fres)
    if fresnel.ndim == 1:      # one colour for the whole frame
        return map_times_vec(base, fresnel)
    return base[..., None] * fresnel
