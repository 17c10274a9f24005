"""The demo chain: simulate a scene, then run every stage that is built, with its error.

Each stage adds a :class:`DemoRow` (what was done, how long it took, its error against the
simulator's truth). Stages whose packages are not built yet are listed as skipped.
"""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rtiacq.core.errors import RtiacqError


@dataclass(frozen=True)
class DemoRow:
    """One line of the demo table."""

    step: str
    seconds: float
    result: str
    error: str = ""


@dataclass
class DemoContext:
    """What the steps hand each other: the folders written so far and the truth."""

    out: Path
    size_px: int
    quick: bool
    scene_dir: Path | None = None
    truth: dict[str, Any] | None = None
    calibration_dir: Path | None = None
    test_dir: Path | None = None
    #: the held-out photographs, decoded once: (names, directions (T, 3), sRGB float images)
    test_set: tuple[list[str], Any, list[Any]] | None = None
    models: dict[str, Path] = field(default_factory=dict)


def _have(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def run_demo(out: str | Path, *, size_px: int = 512, quick: bool = False,
             on_row: Callable[[DemoRow], None] | None = None) -> list[DemoRow]:
    """Run the chain in ``out`` and return the table rows (also passed to ``on_row``).

    A step that fails with an :class:`RtiacqError` is shown as failed and the chain goes on
    with what it has (the fits fall back to the simulator's nominal ``lights.lp``).
    """
    from rtiacq import _demo_steps as steps

    ctx = DemoContext(out=Path(out), size_px=size_px, quick=quick)
    ctx.out.mkdir(parents=True, exist_ok=True)
    rows: list[DemoRow] = []
    for name, needs, fn in steps.STEPS:
        if not all(_have(m) for m in needs):
            row = DemoRow(name, 0.0, "skipped: not built yet")
        else:
            t0 = time.perf_counter()
            try:
                result, error = fn(ctx)
            except RtiacqError as exc:
                result, error = f"failed: {exc}", ""
            row = DemoRow(name, time.perf_counter() - t0, result, error)
        rows.append(row)
        if on_row is not None:
            on_row(row)
    return rows
