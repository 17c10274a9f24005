"""``python -m simulators.dome NAME --tcp 0 | --pty``: a simulator in its own process."""

from __future__ import annotations

import subprocess
import sys

import pytest
import serial


@pytest.fixture
def start():
    procs = []

    def run(*args: str) -> tuple[str, subprocess.Popen]:
        proc = subprocess.Popen([sys.executable, "-u", "-m", "simulators.dome", *args],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(proc)
        return proc.stdout.readline().strip(), proc

    yield run
    for p in procs:
        p.kill()
        p.wait(timeout=10)
        p.stdout.close()
        p.stderr.close()


def test_tcp_port_0_prints_a_loopback_url_and_each_connection_resets(start):
    url, _ = start("rtiacq", "--tcp", "0", "--knobs", "boot_ms=100")
    assert url.startswith("socket://127.0.0.1:") and int(url.rsplit(":", 1)[1]) > 0
    for _ in range(2):  # every open is a reset: the boot line comes again
        port = serial.serial_for_url(url, timeout=3)
        assert port.readline() == b"# RTIACQ-REF boot fw=1.0.0\n"
        port.write(b"@1 ID?\n")
        assert port.readline().startswith(b"@1 OK model=RTIACQ-REF")
        port.close()


def test_pty_prints_the_device_path(start):
    path, _ = start("elexol", "--pty")
    assert path.startswith("/dev/")
    port = serial.serial_for_url(path, baudrate=38400, timeout=2)
    port.write(b"?")
    assert port.readline() == b"USB I/O 24R1\r\n"
    port.close()


def test_knobs_and_bad_arguments(start):
    url, proc = start("elexol", "--tcp", "0", "--knobs", "ident=USB I/O 24f2")
    port = serial.serial_for_url(url, timeout=2)
    port.write(b"?")
    assert port.readline() == b"USB I/O 24f2\r\n"
    port.close()
    bad = subprocess.run([sys.executable, "-m", "simulators.dome", "nab", "--tcp", "0",
                          "--knobs", "nonsense=1"], capture_output=True, text=True, timeout=30)
    assert bad.returncode == 2 and "unknown rtisim option" in bad.stderr
    assert bad.stderr.count("\n") == 1
