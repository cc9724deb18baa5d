"""Importing a native extension with SIGINT and SIGTERM held until it is done.

A Ctrl-C that lands inside onnxruntime's module initialisation surfaces as "ImportError:
initialization failed" rather than as an interrupt. While such an import runs, the two signals
are only recorded (a Python handler, run in the main thread whichever thread the system gave
the signal to: :func:`pinstt.files.outputs.signals_deferred`, which also holds them while a stage's
outputs are renamed into place); once the import is done the previous handlers are back and
the signals recorded are handed to them, so they unwind as usual (exit 130 or 143, nothing
written), a fraction of a second late.
"""

from __future__ import annotations

import importlib
import sys
from types import ModuleType


def import_held(name: str) -> ModuleType:
    """``importlib.import_module(name)`` with SIGINT and SIGTERM held meanwhile (a plain import
    outside the main thread, where handlers cannot be set)."""
    if name in sys.modules:
        return sys.modules[name]
    from pinstt.files.outputs import signals_deferred

    with signals_deferred():
        return importlib.import_module(name)
