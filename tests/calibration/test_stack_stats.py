"""Unit checks of calibration.stack_stats."""

from __future__ import annotations

import numpy as np

from calibration.stack_stats import stack_median, stack_quantile


def test_stack_quantile_is_numpys_linear_percentile():
    rng = np.random.default_rng(3)
    stack = rng.integers(0, 255, size=(49, 7, 5)).astype(np.uint8)
    for q in (0.0, 0.5, 0.7, 1.0):
        np.testing.assert_allclose(stack_quantile(stack, q),
                                   np.percentile(stack.astype(np.float64), 100 * q, axis=0),
                                   rtol=0, atol=1e-4)


def test_stack_median_in_row_bands_is_numpys_median():
    rng = np.random.default_rng(4)
    for n in (48, 49):
        stack = rng.integers(0, 255, size=(n, 150, 7)).astype(np.uint8)
        np.testing.assert_allclose(stack_median(stack, rows=64),
                                   np.median(stack.astype(np.float64), axis=0),
                                   rtol=0, atol=1e-4)
