"""Importing a native extension with SIGINT and SIGTERM held until it is done.

A Ctrl-C that lands inside onnxruntime's module initialisation surfaces as "ImportError:
initialization failed" rather than as an interrupt. While such an import runs, the two signals
are only recorded (a Python handler, run in the main thread whichever thread the system gave
the signal to); once the import is done the previous handlers are back and the first signal
recorded is handed to its own handler, so it unwinds as usual (exit 130 or 143, nothing
written), a fraction of a second late.
"""

from __future__ import annotations

import importlib
import signal
import sys
import threading
from types import FrameType, ModuleType

_HELD = (signal.SIGINT, signal.SIGTERM)


def import_held(name: str) -> ModuleType:
    """``importlib.import_module(name)`` with SIGINT and SIGTERM held meanwhile (a plain import
    outside the main thread, where handlers cannot be set)."""
    if name in sys.modules:
        return sys.modules[name]
    if threading.current_thread() is not threading.main_thread():
        return importlib.import_module(name)
    caught: list[int] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        caught.append(signum)

    previous = {}
    for number in _HELD:
        handler = signal.getsignal(number)
        if handler is not None:  # None: a handler set outside Python, left alone
            previous[number] = signal.signal(number, hold)
    try:
        return importlib.import_module(name)
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        if caught:
            _deliver(caught[0], previous[caught[0]])


def _deliver(number: int, handler: object) -> None:
    """Hand the held signal ``number`` to the handler it would have met."""
    if callable(handler):
        handler(number, None)  # e.g. KeyboardInterrupt, or the CLI's Terminated
    elif handler == signal.SIG_DFL:
        signal.raise_signal(number)
