"""``rtiacq devices list | probe URL | fire URL`` (CLI.md): parse and print only."""

from __future__ import annotations

import argparse

from rtiacq.cli._common import Reporter, add_output_options

MODELS = ("rtiacq", "elexol", "gwu", "nab", "rtipy", "minirti")


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("devices", help="list, probe and test domes and cameras",
                              description="Serial ports and USB cameras present; which dome "
                              "answers on a port (safe probe, DEVICES.md §1.6a); light one LED.")
    sub = p.add_subparsers(dest="devices_command", metavar="ACTION", required=True)
    lp = sub.add_parser("list", help="serial ports, USB cameras and the simulated devices")
    add_output_options(lp)
    pp = sub.add_parser("probe", help="which supported dome answers on URL")
    pp.add_argument("url", metavar="URL", help="/dev/ttyACM0, COM3, socket://host:port, "
                    "loop:// or rtisim://<model>")
    pp.add_argument("--model", choices=MODELS, help="skip to this model's own handshake "
                    "(needed for minirti, which answers only to a command)")
    add_output_options(pp)
    fp = sub.add_parser("fire", help="light one LED (wiring check), then all off")
    fp.add_argument("url", metavar="URL")
    fp.add_argument("--led", type=int, required=True, help="0-based LED index, all bands")
    fp.add_argument("--level", type=int, default=255, help="0-255 where the dome has levels")
    fp.add_argument("--ms", type=float, default=500.0, help="how long to keep it lit (ms)")
    fp.add_argument("--model", choices=MODELS, help="dome model (default: probe for it)")
    add_output_options(fp)
    return p


def _simulators_if_needed(url: str) -> None:
    if url.lower().startswith("rtisim://"):
        import simulators  # noqa: F401  (registers rtisim://)


def run(args: argparse.Namespace) -> int:
    rep = Reporter(args)
    if args.devices_command == "list":
        return _list(rep)
    _simulators_if_needed(args.url)
    if args.devices_command == "probe":
        return _probe(rep, args)
    return _fire(rep, args)


def _list(rep: Reporter) -> int:
    from drivers.cameras.listing import list_devices
    found = list_devices()
    rep.emit_json(found)
    rep.say("serial ports:")
    for p in found["serial_ports"] or [{"url": "(none)", "description": ""}]:
        rep.say(f"  {p['url']}  {p['description']}")
    rep.say("USB cameras (PTP):")
    for c in found["usb_cameras"] or [{"id": "(none)", "description": found["usb_note"]}]:
        rep.say(f"  {c['id']}  {c['description']}")
    rep.say("simulated:")
    for s in found["simulated"]:
        rep.say(f"  {s}")
    return 0


def _probe(rep: Reporter, args) -> int:
    from drivers.probe import probe
    from rtiacq.core.errors import DeviceError
    res = probe(args.url, model=args.model)
    if res.model is None:
        raise DeviceError(f"no supported dome answered ({res.evidence}); candidates: "
                          f"{'; '.join(res.candidates) or 'none'}", port=args.url,
                          hint="a minirti answers only to a command: try --model minirti")
    rep.emit_json(res.to_doc())
    rep.say(f"{res.model} on {args.url} ({res.confidence})")
    rep.say(f"  evidence: {res.evidence}")
    if not res.has_identity:
        rep.say("  this device has no identity of its own: the model is inferred, not stated")
    rep.say(f"  LEDs: {res.led_count}, bands: {', '.join(res.bands)}"
            + (f", firmware {res.firmware}" if res.firmware else ""))
    for step in res.steps:
        rep.detail(f"  step: {step}")
    return 0


def _fire(rep: Reporter, args) -> int:
    from drivers.domes import driver_class
    from drivers.probe import probe
    from rtiacq.core.errors import DeviceError
    model = args.model
    if model is None:
        res = probe(args.url)
        if res.model is None:
            raise DeviceError(f"no supported dome answered ({res.evidence})", port=args.url,
                              hint="give --model")
        model = res.model
    drv = driver_class(model)(args.url)
    with drv:
        drv.led_on(args.led, level=args.level, on_time_s=args.ms / 1000.0)
        drv.transport.sleep(args.ms / 1000.0)
        drv.all_off()
    rep.emit_json({"url": args.url, "model": model, "led": args.led, "level": args.level,
                   "ms": args.ms, "all_off": True})
    rep.say(f"{model}: LED {args.led} lit for {args.ms:g} ms at level {args.level}; all off")
    return 0
