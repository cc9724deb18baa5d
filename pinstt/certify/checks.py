"""One line of a certificate: a check with what was required, what was proven and the margin."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Any

#: the certificate's two parts: what the tube satisfies, and what the closed loop does in it
PARTS = ("tube", "tracking")

#: who is told of each check as it is made (a progress bar), set by :func:`watch_checks`
_WATCHER: ContextVar[Callable[["CheckResult"], None] | None] = ContextVar("check_watcher",
                                                                          default=None)


@contextlib.contextmanager
def watch_checks(callback: Callable[["CheckResult"], None]) -> Iterator[None]:
    """Call ``callback`` with every CheckResult made inside the block (each finished check),
    so a caller can show progress without the verifier knowing about it."""
    token = _WATCHER.set(callback)
    try:
        yield
    finally:
        _WATCHER.reset(token)


@dataclass
class CheckResult:
    """One line of the certificate."""

    name: str
    description: str
    passed: bool
    required: float
    proven: float
    margin: float
    worst: dict[str, Any] = field(default_factory=dict)
    detail: dict[str, Any] = field(default_factory=dict)
    part: str = "tube"

    def __post_init__(self) -> None:
        watcher = _WATCHER.get()
        if watcher is not None:
            watcher(self)

    def as_json(self) -> dict[str, Any]:
        """JSON form (non-finite numbers as strings; NaN never counts as passed)."""
        passed = bool(self.passed) and not any(
            isinstance(x, float) and math.isnan(x) for x in (self.required, self.proven, self.margin))
        return {"name": self.name, "part": self.part, "description": self.description,
                "passed": passed,
                "required": _finite(self.required), "proven": _finite(self.proven),
                "margin": _finite(self.margin), "worst": self.worst, "detail": self.detail}


def _finite(x: float) -> float | str:
    """A JSON-able number: inf and nan as strings."""
    if math.isnan(x):
        return "nan"
    return float(x) if math.isfinite(x) else ("inf" if x > 0 else "-inf")
