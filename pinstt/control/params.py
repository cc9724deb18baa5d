"""Reading numeric settings from config dicts: scalars or per-axis lists, checked, with the key
named in every error."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pinstt.errors import ConfigError
from pinstt.util.suggest import did_you_mean

_MISSING = object()


def number(cfg: Mapping[str, Any], key: str, where: str, *, default: Any = _MISSING,
           positive: bool = False, nonnegative: bool = False) -> float:
    """A finite float ``cfg[key]``; ``where`` prefixes the key in errors (e.g. "controller")."""
    value = cfg.get(key, default)
    name = f"{where}.{key}" if where else key
    if value is _MISSING:
        raise ConfigError(f"{name}: missing")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{name}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise ConfigError(f"{name}: must be > 0, got {value!r}")
    if nonnegative and value < 0:
        raise ConfigError(f"{name}: must be >= 0, got {value!r}")
    return float(value)


def positive_int(cfg: Mapping[str, Any], key: str, where: str, *,
                 default: Any = _MISSING) -> int:
    """A positive integer ``cfg[key]`` (``default`` if absent)."""
    value = cfg.get(key, default)
    name = f"{where}.{key}" if where else key
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{name}: expected a positive integer, got "
                          f"{'nothing' if value is _MISSING else repr(value)}")
    return value


def vector(cfg: Mapping[str, Any], key: str, dim: int, where: str, *, default: Any = _MISSING,
           positive: bool = False, nonnegative: bool = False) -> np.ndarray:
    """``cfg[key]`` as a (dim,) float array: a scalar is broadcast, a list must have dim entries."""
    value = cfg.get(key, default)
    name = f"{where}.{key}" if where else key
    if value is _MISSING:
        raise ConfigError(f"{name}: missing")
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(np.asarray(value).ravel()) if isinstance(value, np.ndarray) else list(value)
        if len(items) != dim:
            raise ConfigError(f"{name}: expected {dim} values (one per axis) or one scalar, "
                              f"got {len(items)}")
    else:
        items = [value] * dim
    out = np.empty(dim)
    for i, item in enumerate(items):
        if isinstance(item, bool) or not isinstance(item, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(item)):
            raise ConfigError(f"{name}: entry {i} is not a finite number ({item!r})")
        out[i] = float(item)
    if positive and np.any(out <= 0):
        raise ConfigError(f"{name}: every entry must be > 0, got {out.tolist()}")
    if nonnegative and np.any(out < 0):
        raise ConfigError(f"{name}: every entry must be >= 0, got {out.tolist()}")
    return out


def check_keys(cfg: Mapping[str, Any], allowed: set[str], where: str) -> None:
    """Refuse keys of ``cfg`` not in ``allowed`` (a typo would otherwise be silently ignored)."""
    if not isinstance(cfg, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(cfg).__name__}")
    unknown = set(cfg) - allowed
    if unknown:
        first = sorted(unknown, key=str)[0]
        raise ConfigError(f"{where}: unknown key(s) {sorted(unknown, key=str)}"
                          f"{did_you_mean(str(first), allowed)} "
                          f"(allowed: {', '.join(sorted(allowed))})")
