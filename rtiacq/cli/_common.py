"""Options and output helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Iterable, Iterator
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
        with self.progress(label) as tick:
            for i, item in enumerate(items, 1):
                yield item
                tick(i, total)

    @contextmanager
    def progress(self, label: str) -> Iterator[Callable[..., None]]:
        """A callback ``(done, total, what=label)`` for work that counts itself: a bar per
        ``what`` on a terminal, a log line every tenth otherwise, nothing when quiet."""
        state: dict = {"t0": time.perf_counter()}

        def tick(done: int, total: int, what: str | None = None) -> None:
            if self.quiet or self.json:
                return
            what = what or label
            if self.tty:
                if "prog" not in state:
                    from rich.progress import (
                        BarColumn,
                        MofNCompleteColumn,
                        Progress,
                        TextColumn,
                        TimeRemainingColumn,
                    )
                    state["prog"] = Progress(TextColumn("{task.description}"), BarColumn(),
                                             MofNCompleteColumn(), TimeRemainingColumn(),
                                             transient=True)
                    state["prog"].start()
                tasks = state.setdefault("tasks", {})
                if what not in tasks:
                    tasks[what] = state["prog"].add_task(what, total=total)
                state["prog"].update(tasks[what], completed=done, total=total)
                return
            # a log line at each tenth that comes a second or more after the last, and at
            # the end: long work shows it is alive, quick work says one line
            now = time.perf_counter()
            step = max(1, total // 10)
            last = state.setdefault(("last", what), state["t0"])
            if done == total or (done % step == 0 and now - last >= 1.0):
                state[("last", what)] = now
                print(f"{what}: {done}/{total} ({now - state['t0']:.1f} s)", flush=True)

        try:
            yield tick
        finally:
            if "prog" in state:
                state["prog"].stop()

    @contextmanager
    def step(self, label: str) -> Iterator[None]:
        t0 = time.perf_counter()
        yield
        self.detail(f"{label}: {time.perf_counter() - t0:.2f} s")

