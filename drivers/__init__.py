"""drivers — dome controllers, camera triggers and the serial transport.

Imports ``rtiacq.core`` only; never ``simulators`` (a caller that wants simulated devices
imports ``simulators`` first, which registers the ``rtisim://`` scheme).

- :mod:`drivers.transport` — one serial line by URL: lock, flush, write, read with timeouts
  on the port's clock, reopen; typed errors (:mod:`drivers.errors`).
- :mod:`drivers.safety` — every connected dome switched off at exit, on SIGINT/SIGTERM and
  on any error.
- :mod:`drivers.domes` — one interface (:class:`drivers.domes.DomeDriver`), one module per
  controller: ``rtiacq``, ``elexol``, ``gwu``, ``nab``, ``rtipy``, ``minirti``.
- :mod:`drivers.probe` — which dome answers on a port (DEVICES.md §1.6a).
- :mod:`drivers.cameras` — serial-line shutter, dome shutter, PTP over pyusb, tethered folder.
"""
