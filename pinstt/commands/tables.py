"""The certificate's table of checks, as `pinstt verify` and `pinstt inspect` print it."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any


def check_table(checks: Iterable[Mapping[str, Any]]) -> list[str]:
    """Header and one line per check (``part``, ``name``, ``required``, ``proven``, ``margin``,
    ``passed``): what each check requires, what was proven, the margin and the result."""
    lines = [f"{'part':<9} {'check':<18} {'required':>12} {'proven':>12} {'margin':>12}  result"]
    for c in checks:
        lines.append(f"{c['part']:<9} {c['name']:<18} {float(c['required']):>12.5g} "
                     f"{float(c['proven']):>12.5g} {float(c['margin']):>+12.4g}  "
                     f"{'ok' if c['passed'] else 'FAILED'}")
    return lines
