"""Importing a native extension with SIGINT and SIGTERM held until it is done.

A Ctrl-C that lands inside onnxruntime's module initialisation surfaces as "ImportError:
initialization failed" rather than as an interrupt; holding the signals for the import (a
fraction of a second) lets them arrive right after it, where they unwind as usual (exit 130 or
143, nothing written).
"""

from __future__ import annotations

import importlib
import signal
import sys
from types import ModuleType

_HELD = {signal.SIGINT, signal.SIGTERM}


def import_held(name: str) -> ModuleType:
    """``importlib.import_module(name)`` with SIGINT and SIGTERM blocked meanwhile (where the
    platform can block signals; elsewhere a plain import)."""
    if name in sys.modules:
        return sys.modules[name]
    block = getattr(signal, "pthread_sigmask", None)
    if block is None:
        return importlib.import_module(name)
    previous = block(signal.SIG_BLOCK, _HELD)
    try:
        return importlib.import_module(name)
    finally:
        block(signal.SIG_SETMASK, previous)  # a signal that came meanwhile is delivered now
