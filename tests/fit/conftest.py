"""Fixtures of the fitter tests: light sets and small synthetic stacks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rtiacq.core.dome import synthrti_ring_directions

SYNTH = "synthrti"
ITEMS = ["Single/Object1/material1", "Multi/Object1/material1", "Multi/Object2/material3",
         "Multi/Object3/material1"]


@pytest.fixture(scope="session")
def dome49() -> np.ndarray:
    """The SynthRTI 49-light ring layout (N, 3)."""
    return np.asarray(synthrti_ring_directions(), dtype=np.float64)


def synth_item(shared_data: Path, item: str) -> Path:
    p = shared_data / SYNTH / item
    if not p.is_dir():
        pytest.skip(f"{p} not present")
    return p
