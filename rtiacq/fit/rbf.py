"""RBF fitter: PCA of the per-pixel samples at the input lights, interpolated between the
lights at render time (Relight ``rbf``, ``mrgb``; CALIBRATION.md §5c).

The fixed kernel width is chosen from the light density
(:func:`rtiacq.fit.basis.rbf_sigma_from_density`), stored as ``params["sigma"]`` (for older
viewers, and used by ``relight`` of the model folder); the exported web model is rendered
with OpenLIME's adaptive width (:func:`rtiacq.fit.basis.rbf_weights_adaptive`).
"""

from __future__ import annotations

import time

import numpy as np

from rtiacq import __version__
from rtiacq.core.errors import FitError
from rtiacq.fit._pca import fit_pca
from rtiacq.fit.base import Conditioning, Model
from rtiacq.fit.basis import nearest_neighbour_chord, rbf_sigma_from_density
from rtiacq.fit.conditioning import cone_half_angle_deg
from rtiacq.fit.lights import FitLights, Stack
from rtiacq.fit.sinks import CoeffSink

DEFAULT_PLANES = 9
#: fixed width = this factor × mean nearest-neighbour chord distance of the lights
SIGMA_DENSITY_FACTOR = 1.0


def interpolation_operator(targets: np.ndarray, sources: np.ndarray, *, sigma: float,
                           ridge: float = 1e-6) -> np.ndarray:
    """Gaussian RBF interpolation (N_t, N_s) from values at ``sources`` to ``targets``:
    ``K(t, s)·(K(s, s) + ridge·I)⁻¹`` (identity when the two sets coincide)."""
    t = np.asarray(targets, np.float64)
    s = np.asarray(sources, np.float64)
    def k(a, b):
        return np.exp(-np.sum((a[:, None] - b[None]) ** 2, axis=-1) / sigma ** 2)
    kss = k(s, s) + ridge * np.eye(len(s))
    return np.linalg.solve(kss, k(t, s).T).T


def fit_rbf(stack: Stack, lights: FitLights, *, planes: int = DEFAULT_PLANES,
            sigma: float | None = None, fit_space: str = "srgb", seed: int = 0,
            sink: CoeffSink | None = None, budget_mb: float = 256.0) -> Model:
    """Fit an RBF model with ``planes`` PCA planes.

    Parameters
    ----------
    sigma : fixed kernel width (chord units); default from the light density.

    Returns
    -------
    Model ``rbf``: coeffs (H, W, planes, 1), basis (planes, N, 3), mean (N, 3).
    With per-pixel light directions, each pixel's samples are first interpolated from its own
    lights to the frames' (image-centre) lights (:func:`interpolation_operator`, blended from
    the light-field nodes), so that the basis lives at one light set; intensity factors are
    divided out.
    """
    t0 = time.perf_counter()
    L = lights.directions
    if lights.n < 3:
        raise FitError(f"rbf needs at least 3 lights, got {lights.n}")
    if cone_half_angle_deg(L) < 5.0:
        raise FitError("rbf: all lights lie within 5° of one direction; spread the lights")
    if float(nearest_neighbour_chord(L).min()) < 1e-6:
        raise FitError("rbf: two lights have the same direction; remove the duplicate frame")
    width = float(sigma) if sigma is not None else rbf_sigma_from_density(
        L, factor=SIGMA_DENSITY_FACTOR)
    fn = None
    if lights.per_pixel:
        def fn(d):
            return interpolation_operator(L, d, sigma=width)
    coeffs, basis, mean, rms, clip = fit_pca(stack, lights, planes=planes, fit_space=fit_space,
                                             resample_fn=fn, seed=seed, sink=sink,
                                             budget_mb=budget_mb)
    return Model(model="rbf", params={"planes": planes, "sigma": width,
                                      "sigma_source": "given" if sigma is not None
                                      else f"{SIGMA_DENSITY_FACTOR:g} x mean nearest-"
                                           "neighbour chord of the lights",
                                      "interpolation": "fixed", "colorspace": "mrgb"},
                 coeffs=coeffs, basis=basis, mean=mean, lights=L, fit_space=fit_space,
                 size_px=tuple(int(s) for s in stack.size_px), residual_rms=rms,
                 conditioning=Conditioning(kappa=1.0, rank=planes),
                 per_pixel_lights=lights.per_pixel,
                 info={"lights": lights.describe(), "clipped_values": clip.clipped,
                       "seconds": time.perf_counter() - t0, "rtiacq_version": __version__})
