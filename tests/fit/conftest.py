"""Fixtures of the fitter tests: light sets and small synthetic light fields."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from rtiacq.core.dome import synthrti_ring_directions
from rtiacq.core.lightfield import LightField


@pytest.fixture(scope="session")
def dome49() -> np.ndarray:
    """The SynthRTI 49-light ring layout (N, 3)."""
    return np.asarray(synthrti_ring_directions(), dtype=np.float64)


@pytest.fixture(scope="session")
def tilted_lights(dome49) -> Callable[..., tuple[LightField, np.ndarray]]:
    """Factory ``(grid, tilt, height, width, *, intensity=None) -> (lf, pixel_dirs)``.

    ``lf``: a 3×3-node light field over the node coordinates ``grid`` (3,) whose directions are
    the dome's tilted by ``tilt`` × (i − 1) in x and −``tilt`` × (j − 1) in y at node (j, i);
    intensity (49, 3, 3) float32, ones by default. ``pixel_dirs``: (49, height, width, 3) unit
    directions interpolated from the nodes as the fitter does.
    """
    from rtiacq.fit.lights import interp_grid_rows

    def make(grid: np.ndarray, tilt: float, height: int, width: int, *,
             intensity: np.ndarray | None = None) -> tuple[LightField, np.ndarray]:
        dirs = np.empty((49, 3, 3, 3))
        for j in range(3):
            for i in range(3):
                d = dome49 + np.array([tilt * (i - 1), -tilt * (j - 1), 0.0])
                dirs[:, j, i] = d / np.linalg.norm(d, axis=1, keepdims=True)
        k = np.ones((49, 3, 3), np.float32) if intensity is None else intensity
        lf = LightField(frames=[f"f{i}" for i in range(49)], grid_u=grid, grid_v=grid,
                        directions=dirs.astype(np.float32), intensity=k)
        pd = interp_grid_rows(dirs, grid, grid, 0, height, width)
        pd /= np.linalg.norm(pd, axis=-1, keepdims=True)
        return lf, pd

    return make
