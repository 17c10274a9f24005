"""``rtiacq demo``: the whole chain on a simulated scene, with a table of times and errors."""

from __future__ import annotations

import argparse
from pathlib import Path

from rtiacq.cli._common import Reporter, add_output_options
from rtiacq.core.errors import InputError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "demo", help="run the whole chain on a simulated scene (no hardware)",
        description="Simulate a bas-relief with reflective spheres under a dome, then run every "
        "stage on it and print one table: each step, its time and its error against the "
        "simulator's truth.")
    p.add_argument("--out", type=Path, default=Path("rtiacq-demo"),
                   help="folder for everything the demo writes (default ./rtiacq-demo)")
    p.add_argument("--size", type=int, default=512, help="frame size in pixels (default 512)")
    p.add_argument("--quick", action="store_true", help="a 256 px scene and no RBF: about half a minute")
    add_output_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    from rtiacq.demo import run_demo

    rep = Reporter(args)
    if args.size < 256:
        raise InputError(f"--size {args.size} is too small for the demo scene; use 256 or more")
    size = 256 if args.quick else args.size
    rep.say(f"rtiacq demo: writing to {args.out}")
    header = f"{'step':<12} {'time':>8}  {'result':<64} error vs truth"
    rep.say(header)
    rep.say("-" * len(header))

    def show(row):
        rep.say(f"{row.step:<12} {row.seconds:7.2f}s  {row.result:<64} {row.error}")

    rows = run_demo(args.out, size_px=size, quick=args.quick, on_row=show)
    rep.emit_json({"out": str(args.out), "rows": [r.__dict__ for r in rows]})
    failed = [r.step for r in rows if r.result.startswith("failed")]
    if failed:
        rep.say(f"rtiacq demo: {len(failed)} step(s) failed: {', '.join(failed)}")
        return 1
    return 0
