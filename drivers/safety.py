"""All-off safety: every open dome is switched off on exit, on a signal and on any error.

Drivers register themselves when they connect. ``atexit`` and the SIGINT/SIGTERM handlers
(installed once, chaining whatever handler was there before) call ``all_off`` on each.
"""

from __future__ import annotations

import atexit
import signal
import threading
import weakref

_LIVE: weakref.WeakSet = weakref.WeakSet()
_LOCK = threading.Lock()
_INSTALLED = False
_PREVIOUS: dict[int, object] = {}


def register(driver) -> None:
    """Switch ``driver`` off at exit and on SIGINT/SIGTERM until :func:`unregister`."""
    global _INSTALLED
    with _LOCK:
        _LIVE.add(driver)
        if not _INSTALLED:
            atexit.register(all_off_everywhere)
            _install_signals()
            _INSTALLED = True


def unregister(driver) -> None:
    with _LOCK:
        _LIVE.discard(driver)


def live_drivers() -> list:
    with _LOCK:
        return list(_LIVE)


def all_off_everywhere() -> None:
    """Best effort: ``safe_off()`` on every registered driver, errors swallowed."""
    for drv in live_drivers():
        try:
            drv.safe_off()
        except Exception:  # noqa: BLE001 - safety path must never raise
            pass


def _install_signals() -> None:
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            _PREVIOUS[sig] = signal.getsignal(sig)
            signal.signal(sig, _on_signal)
        except (ValueError, OSError):  # pragma: no cover - not allowed here
            pass


def _on_signal(signum, frame) -> None:
    all_off_everywhere()
    prev = _PREVIOUS.get(signum)
    if callable(prev):
        prev(signum, frame)
    elif signum == signal.SIGINT:
        raise KeyboardInterrupt
    else:
        raise SystemExit(128 + signum)
