"""Exact C literals for float64 and float32 values (hexadecimal, so no decimal rounding)."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np


def c_double(value: float) -> str:
    """A C double literal equal to ``value`` bit for bit."""
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite constant {value!r} into C")
    return value.hex()


def c_float(value: float) -> str:
    """A C float literal equal to ``fl32(value)`` bit for bit (the rounding ONNX export uses)."""
    single = float(np.float32(value))
    if not math.isfinite(single):
        raise ValueError(f"{value!r} does not fit a float32 constant")
    return single.hex() + "f"


def c_array(values: Iterable[float], kind: str = "float", per_line: int = 4) -> str:
    """The body ``{...}`` of a C array initialiser, ``per_line`` literals per line."""
    fmt = c_float if kind == "float" else c_double
    items = [fmt(v) for v in values]
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return "{\n    " + ",\n    ".join(lines) + "\n}"
