"""The ``rtiacq`` console script: argument parsing and error handling, no maths.

Each sub-command lives in its own module ``rtiacq.cli.<name>`` with two functions:
``add_parser(subparsers)`` that declares its options and ``run(args) -> int``.
A command whose module is not built yet is simply not offered.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
import warnings

from rtiacq import __version__
from rtiacq.core.errors import RtiacqError, RtiacqWarning

# Order is the order of ``rtiacq --help``. The module name is the command name
# (``simulate`` → ``rtiacq.cli.simulate``); "bench_cmd" avoids clashing with rtiacq.bench.
COMMANDS = [
    ("demo", "demo"),
    ("simulate", "simulate"),
    ("calibrate", "calibrate"),
    ("fit", "fit"),
    ("relight", "relight"),
    ("evaluate", "evaluate"),
    ("export", "export"),
    ("build", "build"),
    ("devices", "devices"),
    ("capture", "capture"),
    ("tui", "tui"),
    ("bench", "bench_cmd"),
]


def _available_commands() -> list[tuple[str, str]]:
    found = []
    for name, module in COMMANDS:
        if importlib.util.find_spec(f"rtiacq.cli.{module}") is not None:
            found.append((name, module))
    return found


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, with every sub-command that is built."""
    parser = argparse.ArgumentParser(
        prog="rtiacq",
        description="Reflectance Transformation Imaging: simulate, calibrate, fit, relight, "
        "evaluate and export MLICs; drive domes and cameras.",
    )
    parser.add_argument("--version", action="version", version=f"rtiacq {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for _name, module in _available_commands():
        mod = importlib.import_module(f"rtiacq.cli.{module}")
        p = mod.add_parser(sub)
        p.set_defaults(_run=mod.run)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):  # noqa: ARG001
    print(f"rtiacq: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point: exit 0 on success, 2 on a user error, 130 on Ctrl-C."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    warnings.showwarning = _show_warning
    warnings.simplefilter("default", RtiacqWarning)
    try:
        code = args._run(args)
    except RtiacqError as exc:
        print(f"rtiacq: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rtiacq: interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


