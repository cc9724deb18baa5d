"""The ``plan:`` section of the case settings, validated here (config.py only admits it)."""

from __future__ import annotations

from typing import Any

import jsonschema

from pinstt.case.config import CaseConfig
from pinstt.errors import ConfigError

_POS = {"type": "number", "exclusiveMinimum": 0}
_INT = {"type": "integer", "minimum": 1}

SCHEMA: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "properties": {
        "segments": {"oneOf": [_INT, {"type": "array", "items": _INT, "minItems": 1}]},
        "pieces": {"oneOf": [{"type": "null"}, {"type": "integer", "minimum": 0},
                             {"type": "array", "items": _INT, "minItems": 1}]},
        "time_limit": _POS,
        "robustness_floor": _POS,
        "speed_limit": _POS,
        "threads": _INT,
        "seed": {"type": "integer", "minimum": 0},
    },
}

#: rest-to-rest segment counts tried in turn until one gives a plan (extended with the task,
#: pinstt.plan.search.segment_counts, when the case states none)
DEFAULT_SEGMENTS = [2, 3, 4, 6, 8, 11, 15]
#: smooth-encoding grid sizes: None derives them from the task (pinstt.plan.spline.piece_counts),
#: 0 turns the smooth encoding off
DEFAULTS: dict[str, Any] = {"segments": DEFAULT_SEGMENTS, "pieces": None, "time_limit": 20.0,
                            "robustness_floor": None, "speed_limit": None, "threads": 1,
                            "seed": 0}


def plan_settings(case: CaseConfig, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The case's ``plan:`` settings, checked, with defaults filled in (and ``overrides``)."""
    raw = dict(case.data.get("plan") or {})
    raw.update({k: v for k, v in (overrides or {}).items() if v is not None})
    errors = list(jsonschema.Draft202012Validator(SCHEMA).iter_errors(raw))
    if errors:
        lines = [f"{case.path}: key 'plan.{'.'.join(map(str, e.absolute_path)) or ''}': "
                 f"{e.message}" for e in errors[:10]]
        raise ConfigError("invalid plan settings\n" + "\n".join(lines))
    out = {**DEFAULTS, **raw}
    if isinstance(out["segments"], int):
        out["segments"] = [out["segments"]]
    if isinstance(out["pieces"], int):
        out["pieces"] = [out["pieces"]]
    return out
