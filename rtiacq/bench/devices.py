"""Command round-trip overhead of every dome driver against its in-process simulator.

``python -m rtiacq.bench devices [--commands N] [--latency-ms L] [--json]``

The simulator runs in real time (``time_scale=1``) and models the configured latency, each
byte's time on the wire at the device's baud rate and the protocol's own framing time
(RTIPy's 1 s idle terminator, DEVICES.md §1.4). For every exchange the benchmark records
when the request was written and when the simulator made the last reply byte available;
the sum of those spans is the *modelled* time of a command, and

    overhead = wall time of the driver call − modelled time

is what the driver and transport add (target: ≤ 2 ms per command). The modelled time is
the baseline measured in the same run; ``ratio`` = wall / modelled.
"""

from __future__ import annotations

import argparse
import json
import time
from itertools import islice

from drivers.domes import DRIVERS, driver_class
from rtiacq.bench._timing import print_table

MODELS = tuple(DRIVERS)
TARGET_MS = 2.0


class _Meter:
    """Wraps a simulated port: modelled span of each exchange (write → last reply byte)."""

    def __init__(self, port) -> None:
        self.port = port
        self.spans: list[float] = []
        self._t_write: float | None = None
        self._last_avail: float | None = None
        eng = port._sim
        orig_take = eng.host_take
        orig_write = port.write

        def host_take(size: int) -> bytes:
            if eng.outbound and eng.outbound[0][0] <= eng.now:
                avail = [t for t, _ in islice(eng.outbound, size) if t <= eng.now]
                if avail:
                    self._last_avail = avail[-1]
            return orig_take(size)

        def write(data) -> int:
            self.close_span()
            self._t_write = port.clock.now()
            return orig_write(data)

        eng.host_take = host_take
        port.write = write

    def close_span(self) -> None:
        if self._t_write is not None and self._last_avail is not None and \
                self._last_avail >= self._t_write:
            self.spans.append(self._last_avail - self._t_write)
        self._t_write = self._last_avail = None

    def take(self) -> float:
        self.close_span()
        total, self.spans = sum(self.spans), []
        return total


def measure(model: str, *, commands: int, latency_ms: float) -> dict:
    import simulators  # noqa: F401  (registers rtisim://)
    url = f"rtisim://{model}?time_scale=1&latency_ms={latency_ms:g}"
    drv = driver_class(model)(url)
    drv.connect()
    meter = _Meter(drv.transport.port)
    meter.take()
    walls, modelled = [], []
    n = min(commands, 3) if model == "rtipy" else commands  # ≈ 1.06 s each
    try:
        for k in range(n):
            if model == "rtipy":
                drv._wait_out()  # the previous LED's timer: device time, not a command
            meter.take()
            t0 = time.perf_counter()
            drv.led_on(k % drv.led_count, on_time_s=1.0)
            walls.append(time.perf_counter() - t0)
            modelled.append(meter.take())
    finally:
        drv.close()
    over = [w - m for w, m in zip(walls, modelled, strict=True)]
    mean = sum(over) / len(over)
    return {"driver": model, "commands": n, "latency_ms": latency_ms,
            "modelled_ms": 1000 * sum(modelled) / n, "wall_ms": 1000 * sum(walls) / n,
            "overhead_ms": 1000 * mean, "overhead_max_ms": 1000 * max(over),
            "ratio": sum(walls) / max(sum(modelled), 1e-12),
            "ok": 1000 * mean <= TARGET_MS}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m rtiacq.bench devices")
    p.add_argument("--commands", type=int, default=20, help="LED commands per driver")
    p.add_argument("--latency-ms", type=float, default=5.0, help="simulated reply latency")
    p.add_argument("--only", choices=MODELS, action="append", help="one driver (repeatable)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    rows = [measure(m, commands=args.commands, latency_ms=args.latency_ms)
            for m in (args.only or MODELS)]
    if args.json:
        print(json.dumps({"target_overhead_ms": TARGET_MS, "drivers": rows}, indent=2))
    else:
        print(f"command round trip over the in-process simulators (target: overhead ≤ "
              f"{TARGET_MS:g} ms per command; modelled = latency + wire time + framing)")
        print_table(rows, ["driver", "commands", "modelled_ms", "wall_ms", "overhead_ms",
                           "overhead_max_ms", "ratio", "ok"])
    return 0 if all(r["ok"] for r in rows) else 1
