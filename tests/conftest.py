"""Shared fixtures: the real datasets beside the project, simulated scenes in tmp dirs."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

_REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = Path(os.environ.get("RTIACQ_SHARED_DATA", _REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data``; tests that need it skip with a reason when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real datasets not found at {SHARED_DATA} (set RTIACQ_SHARED_DATA)")
    return SHARED_DATA
