"""The console script's contract: one-line errors with exit 2, help for every command."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rtiacq.cli import COMMANDS, _available_commands, main


def test_every_built_command_has_help(capsys):
    built = [name for name, _ in _available_commands()]
    assert {"demo", "simulate", "calibrate", "fit", "relight", "evaluate", "export",
            "build", "devices"} <= set(built)
    for name in built:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0
        out = capsys.readouterr().out
        assert out.startswith("usage: rtiacq " + name), name


def test_unknown_names_are_not_offered():
    names = {n for n, _ in COMMANDS}
    assert {n for n, _ in _available_commands()} <= names


@pytest.mark.parametrize("argv, needle", [
    (["fit", "/no/such/folder", "--model", "hsh3"], "/no/such/folder"),
    (["calibrate", "/no/such/folder"], "/no/such/folder"),
    (["relight", "/no/such/model", "--light", "0,0,1"], "/no/such/model"),
    (["export", "/no/such/model", "--format", "web"], "/no/such/model"),
])
def test_user_error_is_one_line_exit_2(argv, needle, capsys, tmp_path):
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1, err
    assert err[0].startswith("rtiacq: error: ") and needle in err[0]


def test_no_traceback_from_the_console_script(tmp_path):
    bad = tmp_path / "frames"
    bad.mkdir()
    (bad / "image01.jpg").write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    (bad / "image02.jpg").write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    proc = subprocess.run([sys.executable, "-m", "rtiacq.cli", "calibrate", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rtiacq: error: ")
    assert not (tmp_path / "calibrated").exists()
