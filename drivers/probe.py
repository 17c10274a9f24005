"""Which dome answers on a port — the safe probe order of DEVICES.md §1.6a.

Listen first, then send only bytes that are a command on no documented device: ``?``,
then LF ``ID?`` LF, then ``<99>``; minirti answers only to a command and is probed only
when asked for (``model="minirti"``). After naming a Nab (whose reset lit every white LED)
the probe sends ``<0>`` — the only command it ever sends after an identification.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from drivers.domes import driver_class
from drivers.errors import DeviceTimeout
from drivers.transport import Transport
from rtiacq.core.errors import DeviceError

SILENT_CANDIDATES = ("minirti (answers only to a command: use --model minirti)",
                     "hadrian2/RTI_Dome (no replies)", "cceh/rti (no host protocol)",
                     "an Elexol that needs 38400 baud (use --model elexol)", "no device")


@dataclass(frozen=True)
class ProbeResult:
    """Outcome of a probe. ``model`` is None when nothing was recognised."""

    url: str
    model: str | None
    firmware: str | None = None
    led_count: int | None = None
    bands: tuple[str, ...] = ()
    evidence: str = ""
    confidence: str = "none"  # certain | likely | assumed | none
    steps: tuple[str, ...] = field(default_factory=tuple)
    candidates: tuple[str, ...] = ()
    has_identity: bool = True

    def to_doc(self) -> dict:
        return {"url": self.url, "model": self.model, "firmware": self.firmware,
                "led_count": self.led_count, "bands": list(self.bands),
                "evidence": self.evidence, "confidence": self.confidence,
                "has_identity": self.has_identity, "steps": list(self.steps),
                "candidates": list(self.candidates)}


def _known(model: str, url: str, evidence: str, confidence: str, steps: list[str], *,
           firmware: str | None = None, leds: int | None = None,
           bands: tuple[str, ...] | None = None) -> ProbeResult:
    cls = driver_class(model)
    return ProbeResult(url=url, model=model, firmware=firmware,
                       led_count=leds if leds is not None else cls.LED_COUNT,
                       bands=bands if bands is not None else cls.BANDS, evidence=evidence,
                       confidence=confidence, steps=tuple(steps),
                       has_identity=model not in ("rtipy", "minirti"))


def _text(data: bytes) -> str:
    return data.decode("latin-1", errors="replace")


def probe(url: str, *, model: str | None = None, listen_s: float = 2.5,
          quiet_s: float = 0.5, max_listen_s: float = 5.0) -> ProbeResult:
    """Probe ``url``; with ``model`` run only that model's own handshake.

    Raises
    ------
    DeviceError
        The port cannot be opened, or (with ``model``) the device does not answer.
    """
    if model is not None:
        return _probe_model(url, model)
    t = Transport(url, baudrate=115200, device="probe")
    t.open()
    steps: list[str] = []
    try:
        # step 1: listen at 115200
        heard = t.listen(min_s=listen_s, quiet_s=quiet_s, max_s=max_listen_s)
        steps.append(f"listen 115200: {len(heard)} bytes")
        if b"Reflectance Transformation Imager Serial Interface" in heard:
            return _known("gwu", url, "boot banner: Reflectance Transformation Imager Serial "
                          "Interface v1.0", "certain", steps, firmware="1.0")
        if b"# RTIACQ-REF boot" in heard:
            return _rtiacq_identify(t, url, steps)
        if b"RTI-Dome intialized" in heard:
            t.set_baudrate(9600)
            _nab_off(t)
            steps.append("sent <0> (the Nab lights every white LED at reset)")
            fw = "1.0" if b"Software Version: 1.0" in heard else None
            return _known("nab", url, "boot banner: RTI-Dome intialized", "certain", steps,
                          firmware=fw)
        if b"*** RESET ***" in heard:
            return ProbeResult(url=url, model=None, evidence="banner '*** RESET ***': "
                               "paulodowd/RTI_Dome_v3 (button-started, no host control; "
                               "not supported)", confidence="likely", steps=tuple(steps))
        if heard and all(b == 0 or b >= 0x80 for b in heard):
            steps.append("0x00/high bytes: a device talking at another rate")
        # steps 2-4 at 9600; every reply so far is checked at every step, so a late
        # answer (RTIPy acts after 1 s of silence) is still recognised
        t.set_baudrate(9600)
        t.flush_input()
        seen = b""
        for sent, label, min_s in ((b"?", "'?'", 1.5), (b"\nID?\n", "LF ID? LF", 0.6),
                                   (b"<99>", "<99>", 0.6)):
            t.write(sent)
            reply = t.listen(min_s=min_s, quiet_s=0.3, max_s=3.0)
            seen += reply
            steps.append(f"sent {label}: {len(reply)} bytes")
            found = _classify(t, url, seen, steps)
            if found is not None:
                return found
    finally:
        t.close()
    hinted = _model_in_sim_url(url)
    if hinted is not None:  # rtisim://NAME: the URL itself names the simulated model
        res = _probe_model(url, hinted)
        return replace(res, steps=tuple(steps) + res.steps,
                       evidence=f"{res.evidence}; the simulator URL names {hinted}")
    return ProbeResult(url=url, model=None, evidence="silent: nothing answered the listen, "
                       "'?', 'ID?' or '<99>'", confidence="none", steps=tuple(steps),
                       candidates=SILENT_CANDIDATES, has_identity=False)


def _classify(t: Transport, url: str, seen: bytes, steps: list[str]) -> ProbeResult | None:
    """Name the device from the replies to the safe probe bytes (§1.6a steps 2-4)."""
    if b"USB I/O 24" in seen:
        ident = next(ln.strip() for ln in _text(seen).splitlines() if "USB I/O 24" in ln)
        return _known("elexol", url, f"? → {ident}", "certain", steps, firmware=ident)
    if b"Did nothing; that key is not assigned" in seen:
        return _known("gwu", url, "echo of '?' + 'Did nothing; that key is not assigned "
                      "to a command.'", "likely", steps, firmware="1.0")
    if b"I received: ?" in seen:
        text = _text(seen)
        first = text[text.index("I received: ?"):][:40]
        return _known("rtipy", url, f"'?' → {first!r} (RTIPy has no identify: recognised "
                      "by its echo text)", "likely", steps)
    if b"OK model=" in seen:
        return _rtiacq_parse(seen, url, steps)
    if b"<INCORRECT FUNCTION CALL: 99>" in seen:
        _nab_off(t)
        steps.append("sent <0>")
        return _known("nab", url, "<99> → <INCORRECT FUNCTION CALL: 99>", "likely", steps)
    return None


def _model_in_sim_url(url: str) -> str | None:
    if not url.lower().startswith("rtisim://"):
        return None
    name = url[len("rtisim://"):].split("?", 1)[0].strip("/").lower()
    return name or None


def _nab_off(t: Transport) -> None:
    t.flush_input()
    t.write(b"<0>")
    t.listen(min_s=0.2, quiet_s=0.2, max_s=1.0)


def _rtiacq_identify(t: Transport, url: str, steps: list[str]) -> ProbeResult:
    t.write(b"\nID?\n")
    reply = t.listen(min_s=0.1, quiet_s=0.2, max_s=1.0)
    steps.append("boot line '# RTIACQ-REF boot'; sent LF ID? LF")
    if b"OK model=" not in reply:
        return _known("rtiacq", url, "boot line '# RTIACQ-REF boot' (no answer to ID?)",
                      "likely", steps)
    return _rtiacq_parse(reply, url, steps)


def _rtiacq_parse(reply: bytes, url: str, steps: list[str]) -> ProbeResult:
    line = next(ln for ln in _text(reply).splitlines() if "OK model=" in ln)
    body = line[line.index("OK model="):].split("*", 1)[0]
    fields = dict(kv.split("=", 1) for kv in body.split()[1:] if "=" in kv)
    bands = tuple(fields.get("bands", "WHITE").split(","))
    leds = int(fields.get("leds", "0")) * len(bands)
    return _known("rtiacq", url, f"ID? → {body}", "certain", steps, firmware=fields.get("fw"),
                  leds=leds, bands=bands)


def _probe_model(url: str, model: str) -> ProbeResult:
    """``--model``: that model's own handshake (§1.1–§1.5a, §2 ``ID?``)."""
    drv = driver_class(model)(url, retries=1)
    drv.transport.open()
    try:
        ident = drv._identify()
        steps = [f"{model} handshake"]
        if model == "nab":
            drv._all_off()
            steps.append("sent <0> (the Nab lights every white LED at reset)")
    except DeviceTimeout as exc:
        raise DeviceError(f"no {model} dome answers: {exc.detail}", device=model, port=url,
                          hint="check the port, the cable and --model") from None
    finally:
        drv.transport.close()
    return ProbeResult(url=url, model=model, firmware=ident.firmware, led_count=ident.led_count,
                       bands=ident.bands, evidence=ident.evidence, confidence=ident.confidence,
                       steps=tuple(steps), has_identity=ident.confidence != "assumed")
