"""simulators — the scene renderer that knows the truth, and the device simulators.

Written from the documentation (INTERFACES.md, DEVICES.md), never from ``drivers``.
Importing this package registers the ``rtisim://`` pyserial scheme (light: nothing else is
imported here).
"""

import serial as _serial

if "simulators.urlhandler" not in _serial.protocol_handler_packages:
    _serial.protocol_handler_packages.append("simulators.urlhandler")
