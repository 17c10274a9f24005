"""Options and output helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

from rtiacq.core.jsonio import json_default

T = TypeVar("T")


def add_output_options(p: argparse.ArgumentParser) -> None:
    """``--json``, ``-q`` and ``-v``, which every command takes."""
    p.add_argument("--json", action="store_true", help="print one JSON document instead of a summary")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.add_argument("-v", "--verbose", action="store_true", help="print more detail")


def add_input_options(p: argparse.ArgumentParser) -> None:
    """``--input-space`` and ``--band``, which every command that reads frames takes."""
    p.add_argument("--input-space", choices=["auto", "srgb", "linear"], default="auto",
                   help="pixel encoding of the frames (default: auto, INTERFACES.md §1)")
    p.add_argument("--band", default=None, help="band of a multi-band session (default: each)")


class Reporter:
    """Human lines on stdout (unless quiet or JSON), progress bars on a terminal."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.quiet = bool(getattr(args, "quiet", False))
        self.json = bool(getattr(args, "json", False))
        self.verbose = bool(getattr(args, "verbose", False))
        self.tty = sys.stdout.isatty()

    def say(self, text: str) -> None:
        if not (self.quiet or self.json):
            print(text, flush=True)

    def detail(self, text: str) -> None:
        if self.verbose and not (self.quiet or self.json):
            print(text, flush=True)

    def emit_json(self, doc: Any) -> None:
        if self.json:
            print(json.dumps(doc, indent=2, default=json_default))

    def track(self, items: Iterable[T], total: int, label: str) -> Iterator[T]:
        """Iterate with a progress bar on a terminal, plain log lines otherwise."""
        if self.quiet or self.json:
            yield from items
            return
        if self.tty:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )
            with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                          TimeRemainingColumn(), transient=True) as prog:
                task = prog.add_task(label, total=total)
                for item in items:
                    yield item
                    prog.advance(task)
            return
        step = max(1, total // 10)
        t0 = time.perf_counter()
        for i, item in enumerate(items, 1):
            yield item
            if i % step == 0 or i == total:
                print(f"{label}: {i}/{total} ({time.perf_counter() - t0:.1f} s)", flush=True)

    @contextmanager
    def step(self, label: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        self.detail(f"{label}: {time.perf_counter() - t0:.2f} s")

