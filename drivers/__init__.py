"""drivers — dome controllers, camera triggers and the serial transport.

Imports ``rtiacq.core`` only; never ``simulators`` (a caller that wants simulated devices
imports ``simulators`` first, which registers the ``rtisim://`` scheme).
"""
