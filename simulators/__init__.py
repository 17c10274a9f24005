"""simulators — the scene renderer that knows the truth, and the device simulators.

Written from the documentation (INTERFACES.md, DEVICES.md), never from ``drivers``.
"""
