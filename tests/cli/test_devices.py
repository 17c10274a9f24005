"""``rtiacq devices list | probe | fire`` (CLI.md), against simulators in this process and
in separate processes reached over ``socket://127.0.0.1:PORT`` or a pty."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from rtiacq.cli import main

MODELS = ("rtiacq", "elexol", "gwu", "nab", "rtipy", "minirti")
CLI = [sys.executable, "-c", "import sys; from rtiacq.cli import main; sys.exit(main())"]


def run_cli(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("model", MODELS)
def test_probe_names_every_in_process_simulator(model, capsys):
    code, out, err = run_cli(["devices", "probe", f"rtisim://{model}?time_scale=0", "--json"],
                             capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["model"] == model
    assert doc["evidence"]
    assert doc["led_count"] > 0


@pytest.mark.slow  # real-time listening (≈ 5 s); the separate-process test covers it too
def test_probe_silent_port_is_one_line_exit_2(capsys):
    code, out, err = run_cli(["devices", "probe", "loop://"], capsys)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("rtiacq: error:")
    assert "no supported dome answered" in err and "minirti" in err


def test_probe_refused_port_exit_2(capsys):
    code, _, err = run_cli(["devices", "probe", "socket://127.0.0.1:9"], capsys)
    assert code == 2 and err.count("\n") == 1 and "socket://127.0.0.1:9" in err


def test_fire_in_process_lights_then_all_off(capsys):
    from simulators.devices.lightbus import BUS
    seen = []
    orig = BUS.publish
    BUS.publish = lambda src, lit: (seen.append(frozenset(lit)), orig(src, lit))
    try:
        code, out, err = run_cli(["devices", "fire", "rtisim://rtiacq?time_scale=0",
                                  "--led", "70", "--level", "128"], capsys)
    finally:
        BUS.publish = orig
    assert code == 0, err
    assert frozenset({70}) in seen and seen[-1] == frozenset()
    assert "LED 70" in out


def test_list_shows_the_simulated_devices(capsys):
    code, out, _ = run_cli(["devices", "list", "--json"], capsys)
    doc = json.loads(out)
    assert code == 0 and "rtisim://nab" in doc["simulated"]
    assert isinstance(doc["serial_ports"], list)


# ------------------------------------------------------------ separate processes
@pytest.fixture
def servers():
    """Start simulator processes; every one is killed at the end, whatever happens."""
    procs = []

    def start(model: str, *, pty: bool = False, knobs: str = "") -> tuple[str, subprocess.Popen]:
        cmd = [sys.executable, "-u", "-m", "simulators.dome", model]
        cmd += ["--pty"] if pty else ["--tcp", "0"]
        if knobs:
            cmd += ["--knobs", knobs]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(proc)
        url = proc.stdout.readline().strip()
        assert url, proc.stderr.read()
        return url, proc

    yield start
    for proc in procs:
        proc.kill()
    for proc in procs:
        proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()


def _probe_all(jobs):
    """Run CLI probes concurrently; returns [(returncode, stdout, stderr)]."""
    procs = [subprocess.Popen(CLI + ["devices", "probe", url, "--json", *extra],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for url, extra in jobs]
    out = []
    for p in procs:
        try:
            o, e = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            o, e = p.communicate()
        out.append((p.returncode, o, e))
    return out


def test_probe_separate_processes_over_tcp_and_pty(servers):
    jobs, expect = [], []
    for model in MODELS:
        url, _ = servers(model)
        assert url.startswith("socket://127.0.0.1:")
        jobs.append((url, ["--model", "minirti"] if model == "minirti" else []))
        expect.append(model)
        if model == "minirti":  # without --model it cannot be found: silent, exit 2
            url2, _ = servers(model)  # its own process: one connection per simulator
            jobs.append((url2, []))
            expect.append(None)
    for model in ("nab", "rtipy"):
        path, _ = servers(model, pty=True)
        assert path.startswith("/dev/")
        jobs.append((path, []))
        expect.append(model)
    results = _probe_all(jobs)
    for (url, _), model, (code, out, err) in zip(jobs, expect, results, strict=True):
        if model is None:
            assert code == 2 and err.count("\n") == 1, err
            assert "no supported dome answered" in err and "--model minirti" in err
            continue
        assert code == 0, f"{model} on {url}: {err}"
        doc = json.loads(out)
        assert doc["model"] == model, (url, doc)
        assert "rtisim" not in doc["evidence"]  # named from the wire, not the URL


def test_fire_separate_process_leaves_all_off(servers):
    url, proc = servers("nab")
    r = subprocess.run(CLI + ["devices", "fire", url, "--led", "12", "--ms", "100",
                              "--model", "nab"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    time.sleep(0.3)
    proc.kill()
    lines = [ln.split() for ln in proc.stdout.read().splitlines() if ln.startswith("lit ")]
    states = [ln[2] for ln in lines]
    assert "12" in states  # the LED asked for, alone
    assert states[-1] == "-"  # and all off at the end


@pytest.mark.parametrize("url,led,needle", [
    ("rtisim://rtiacq?time_scale=0&dead_led=3", 3, "ERR 9"),
    ("rtisim://nab?time_scale=0", 99, "out of range"),
    ("rtisim://nab?time_scale=0&vanish_after=3", 9, "not back within"),
])
def test_fire_failures_are_one_line_exit_2(capsys, url, led, needle):
    code, _, err = run_cli(["devices", "fire", url, "--led", str(led)], capsys)
    assert code == 2 and err.count("\n") == 1 and needle in err
