"""Camera triggers and ingest: :mod:`~drivers.cameras.serial_shutter` (RTS/DTR),
:mod:`~drivers.cameras.dome_shutter` (the dome's own output), :mod:`~drivers.cameras.ptp`
(PTP over pyusb) and :mod:`~drivers.cameras.folder` (tethered-folder watcher)."""
