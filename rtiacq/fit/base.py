"""The model data class every fitter returns and every reader/exporter shares.

A :class:`Model` holds one fitted relighting model in memory, with all values on the
0–1 scale of the fitting space (``fit_space``: ``"srgb"`` display values, or ``"linear"``).

Layouts by ``model`` name (INTERFACES.md §4):

``ptm``
    ``coeffs`` (H, W, 6, 3), terms in Relight order ``[1, lx, ly, lx², lx·ly, ly²]``
    (:func:`rtiacq.fit.basis.ptm_basis`; the ``.ptm`` file order is
    :data:`rtiacq.fit.basis.RELIGHT_TO_PTM_INDEX`). colour_c = Σ_k b_k(l)·coeffs[..., k, c].
``lptm``
    ``coeffs`` (H, W, 6, 1) luminance factor polynomial (≈ 1 at the mean colour) and
    ``chroma`` (H, W, 3) the weighted mean colour (0–1); colour = chroma · Σ_k b_k(l)·coeffs[..., k, 0].
``hsh``
    ``coeffs`` (H, W, T, 3), T = 4, 9 or 16 terms of :func:`rtiacq.fit.basis.hsh_basis` with the
    θ clamp ``params["theta_clamp_rad"]``.
``rbf``, ``bilinear``
    ``coeffs`` (H, W, M, 1) PCA coefficients; ``basis`` (M, D, 3) the PCA components sampled at
    the D input lights (rbf) or D = R² octahedral grid nodes (bilinear), ``mean`` (D, 3);
    colour at light l = Σ_i a_i(l)·(mean[i] + Σ_m coeffs[..., m, 0]·basis[m, i]) with the light
    weights a_i of :mod:`rtiacq.fit.basis` (Relight's ``mrgb``).
``normals``
    ``normals`` (H, W, 3) unit vectors (x right, y up, z to the camera), ``albedo`` (H, W, 3)
    linear; ``coeffs`` is None. Renders as Lambertian ``albedo·max(0, n·l)`` (linear light).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

MODEL_NAMES = ("ptm", "lptm", "hsh", "rbf", "bilinear", "normals", "neural")
FIT_SPACES = ("srgb", "linear")


@dataclass(frozen=True)
class Conditioning:
    """How well the light set supports the model (CALIBRATION.md §7).

    ``kappa`` is σ_max/σ_min of the design matrix (float64), ``rank`` counts σ_k > 1e−10·σ_max,
    ``regularisation`` the Tikhonov λ used (0 for none), ``max_leverage`` the largest h_i.
    """

    kappa: float
    rank: int
    regularisation: float = 0.0
    max_leverage: float = float("nan")

    def to_json(self) -> dict[str, Any]:
        return {"kappa": float(self.kappa), "rank": int(self.rank),
                "regularisation": float(self.regularisation),
                "max_leverage": None if not np.isfinite(self.max_leverage)
                else float(self.max_leverage)}


@dataclass(frozen=True, eq=False)
class Model:
    """One fitted relighting model (see the module docstring for the array layouts).

    Attributes
    ----------
    model : str
        One of :data:`MODEL_NAMES`.
    params : dict
        Model parameters: ``terms`` (ptm, lptm, hsh), ``theta_clamp_rad`` (hsh), ``planes``,
        ``sigma`` (rbf fixed kernel width, chord units), ``grid`` (bilinear side R),
        ``colorspace`` (``rgb``/``lrgb``/``mrgb``), ``robust`` (normals).
    coeffs : ndarray or None
        float32 (H, W, K, C).
    lights : ndarray
        (N, 3) float64 unit directions of the frames used in the fit.
    fit_space : str
        ``"srgb"`` or ``"linear"``: the space of the values the model reproduces.
    size_px : tuple of int
        (W, H).
    basis, mean : ndarray or None
        rbf/bilinear PCA basis float32 (M, D, 3) and mean (D, 3).
    chroma : ndarray or None
        lptm base colour float32 (H, W, 3).
    normals, albedo : ndarray or None
        normals model float32 (H, W, 3).
    residual_rms : float
        RMS of the fit residual over all samples (0–1 scale of the fit space).
    conditioning : Conditioning or None
    per_pixel_lights : bool
        True when a non-constant light field was used.
    info : dict
        Free provenance (``input`` frames and checksums, ``seconds``, clipped counts...).
    """

    model: str
    params: dict[str, Any]
    coeffs: np.ndarray | None
    lights: np.ndarray
    fit_space: str
    size_px: tuple[int, int]
    basis: np.ndarray | None = None
    mean: np.ndarray | None = None
    chroma: np.ndarray | None = None
    normals: np.ndarray | None = None
    albedo: np.ndarray | None = None
    residual_rms: float = float("nan")
    conditioning: Conditioning | None = None
    per_pixel_lights: bool = False
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.model not in MODEL_NAMES:
            raise ValueError(f"unknown model {self.model!r}")
        if self.fit_space not in FIT_SPACES:
            raise ValueError(f"unknown fit space {self.fit_space!r}")

    @property
    def n_terms(self) -> int:
        """K, the number of coefficient planes per channel (0 for normals)."""
        return 0 if self.coeffs is None else int(self.coeffs.shape[2])

    def with_info(self, **extra: Any) -> Model:
        """A copy with ``extra`` merged into ``info``."""
        return replace(self, info={**self.info, **extra})


# ``FitResult`` is the name the style guide uses for what a fitter returns; it is the Model.
FitResult = Model
