"""The safe probe order (DEVICES.md §1.6a) against the in-process simulators."""

from __future__ import annotations

import pytest

import simulators  # noqa: F401
from drivers import probe as probe_mod
from drivers.transport import Transport

MODELS = ("rtiacq", "elexol", "gwu", "nab", "rtipy", "minirti")
SAFE = set(b"?\nID<9>")  # '?', LF, 'I', 'D', and '<99>'


@pytest.fixture
def sent(monkeypatch):
    out: list[bytes] = []
    orig = Transport.write
    ports = []

    def write(self, data):
        out.append(bytes(data))
        ports.append(self.port)
        return orig(self, data)

    monkeypatch.setattr(Transport, "write", write)
    return out, ports


@pytest.mark.parametrize("model", [m for m in MODELS if m != "minirti"])
def test_names_the_model_with_safe_bytes_only(model, sent):
    out, ports = sent
    res = probe_mod.probe(f"rtisim://{model}?time_scale=0")
    assert res.model == model and res.confidence in ("certain", "likely")
    wire = b"".join(out)
    if model == "nab":
        assert wire.endswith(b"<0>")  # the one command after identifying a Nab
        wire = wire[:-3]
    assert set(wire) <= SAFE, wire
    if ports:
        assert ports[-1].lit == frozenset()  # nothing lit, nothing switched on


def test_reference_protocol_details():
    res = probe_mod.probe("rtisim://rtiacq?time_scale=0")
    assert (res.led_count, res.bands, res.firmware) == (192, ("WHITE", "UV365", "IR940"),
                                                        "1.0.0")


def test_minirti_answers_only_to_a_command(sent):
    out, _ = sent
    res = probe_mod.probe("rtisim://minirti?time_scale=0", model="minirti")
    assert res.model == "minirti" and not res.has_identity
    assert b"\x42" + bytes(8) in b"".join(out)


def test_silent_port_lists_candidates():
    res = probe_mod.probe("loop://", listen_s=0.1, quiet_s=0.05, max_listen_s=0.2)
    assert res.model is None and any("minirti" in c for c in res.candidates)
