"""Serve one simulated dome controller on a pty or a TCP port (127.0.0.1 only).

Each connection (TCP) or each open of the pty's device path is a port open: the simulated
board resets, as the real ones do (except the Elexol). State changes are printed on stdout
as ``lit <virtual s> <indices>`` lines so a test in another process can watch the LEDs.
"""

from __future__ import annotations

import os
import select
import socket
import sys
import time
import tty

from simulators.devices import make_engine
from simulators.devices.clock import ScaledClock
from simulators.devices.engine import INF, Vanished
from simulators.devices.knobs import Knobs
from simulators.devices.lightbus import LightBus


class PrintingBus(LightBus):
    """A light bus that also reports every change on stdout."""

    def __init__(self, clock) -> None:
        super().__init__()
        self.clock = clock

    def publish(self, source, lit) -> None:
        super().publish(source, lit)
        print(f"lit {self.clock.now():.3f} {','.join(map(str, sorted(lit))) or '-'}", flush=True)


class DomeServer:
    """The engine plus a wall-scaled clock, pumped from a file descriptor."""

    def __init__(self, knobs: Knobs) -> None:
        if knobs.time_scale <= 0:
            raise ValueError("a stand-alone simulator needs time_scale > 0")
        self.clock = ScaledClock(knobs.time_scale)
        self.engine = make_engine(knobs)
        self.engine.bus = PrintingBus(self.clock)
        self.engine.host_baudrate = None  # the line rate is not known over a pty or TCP

    def opened(self) -> bool:
        try:
            self.engine.on_open(self.clock.now())
            return True
        except Vanished:
            return False

    def pump(self, fd_read, *, recv, send) -> bool:
        """Serve one connection until the host goes away; False when the device vanished."""
        eng = self.engine
        while True:
            now = self.clock.now()
            eng.run_until(now)
            out = eng.host_take(1 << 16)
            if out:
                send(out)
            if eng.vanished:
                return False
            t_next = eng.next_event_time()
            wait = 0.2 if t_next == INF else max(0.0, (t_next - self.clock.now())
                                                 / self.clock.scale)
            ready, _, _ = select.select([fd_read], [], [], min(wait, 0.2))
            if ready:
                data = recv()
                if data is None:
                    return True  # host closed
                if data:
                    eng.run_until(self.clock.now())
                    try:
                        eng.host_write(data)
                    except Vanished:
                        return False


def serve_tcp(server: DomeServer, port: int) -> None:
    lsock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    lsock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    lsock.bind(("127.0.0.1", port))
    lsock.listen(1)
    print(f"socket://127.0.0.1:{lsock.getsockname()[1]}", flush=True)
    while True:
        conn, _ = lsock.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        if not server.opened():
            conn.close()  # unplugged: the open fails
            continue

        def recv(c=conn):
            try:
                data = c.recv(4096)
            except OSError:
                return None
            return data if data else None

        server.pump(conn, recv=recv, send=conn.sendall)
        conn.close()


def serve_pty(server: DomeServer) -> None:
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    os.close(slave)
    print(path, flush=True)
    poller = select.poll()
    poller.register(master, select.POLLIN | select.POLLHUP)

    def slave_open() -> bool:
        return not any(ev & select.POLLHUP for _, ev in poller.poll(0))

    while True:
        while not slave_open():
            time.sleep(0.02)
        if not server.opened():
            while slave_open():
                time.sleep(0.02)
            continue

        def recv():
            if not slave_open():
                return None
            try:
                return os.read(master, 4096)
            except OSError:
                return None

        def send(data: bytes) -> None:
            try:
                os.write(master, data)
            except OSError:
                pass

        server.pump(master, recv=recv, send=send)
        while slave_open():  # wait for the host to close before the next open
            time.sleep(0.02)
        try:
            while select.select([master], [], [], 0)[0]:
                os.read(master, 4096)
        except OSError:
            pass


def main(argv: list[str] | None = None) -> int:
    import argparse

    from simulators.devices.knobs import MODELS, parse_url
    p = argparse.ArgumentParser(prog="python -m simulators.dome",
                                description="Run one simulated dome controller in its own "
                                            "process, on a pty or on 127.0.0.1:PORT.")
    p.add_argument("model", choices=MODELS)
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--pty", action="store_true", help="serve on a new pty; prints its path")
    where.add_argument("--tcp", type=int, metavar="PORT",
                       help="serve on 127.0.0.1:PORT (0 picks a free port); prints the URL")
    p.add_argument("--knobs", default="", metavar="K=V&...",
                   help="DEVICES.md §2a knobs, as in an rtisim:// query")
    args = p.parse_args(argv)
    try:
        knobs = parse_url(f"rtisim://{args.model}" + (f"?{args.knobs}" if args.knobs else ""))
        server = DomeServer(knobs)
    except ValueError as exc:
        print(f"simulators.dome: error: {exc}", file=sys.stderr)
        return 2
    try:
        if args.pty:
            serve_pty(server)
        else:
            serve_tcp(server, args.tcp)
    except KeyboardInterrupt:
        return 0
    return 0
