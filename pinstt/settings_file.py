"""Reading a settings file safely: UTF-8 with a position, no duplicate keys, finite numbers.

PyYAML accepts duplicate keys (the last wins, silently), ``.nan``/``.inf`` and integers of any
size; a settings file is refused on each, naming the file and the line or key.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml

from pinstt.errors import ConfigError

#: largest magnitude any number in a settings file may have (a larger one is a typo or an attack)
MAX_MAGNITUDE = 1e12


class _UniqueKeyLoader(yaml.SafeLoader):
    """A SafeLoader that refuses a key given twice in one mapping."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode,
                       deep: bool = False) -> dict[Any, Any]:
    """A mapping, refusing duplicate keys with the line of the second one."""
    seen: dict[Any, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=deep)
        try:
            first = seen.get(key)
        except TypeError:  # an unhashable key: let PyYAML report it
            continue
        line = key_node.start_mark.line + 1
        if first is not None:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (first given on line {first}); give each "
                "key once", key_node.start_mark)
        seen[key] = line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_mapping)


def _decode(path: Path, data: bytes) -> str:
    """``data`` as UTF-8 text, or a ConfigError at the line and column of the first bad byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ConfigError(f"{path}:{line}:{column}: not a text file in UTF-8 (byte "
                          f"0x{data[exc.start]:02x}); a settings file is YAML text") from None


def read_yaml(path: Path) -> Any:
    """The parsed YAML document of ``path``; every failure is a ConfigError naming the file."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such case settings file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, expected a case settings file (.yaml)") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the case settings file ({exc.strerror})") from None
    text = _decode(path, data)
    if "\0" in text:
        raise ConfigError(f"{path}: contains NUL bytes; a settings file is YAML text")
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{where}: not valid YAML ({problem})") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid YAML (nested too deeply)") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ConfigError(f"{path}: not valid YAML ({exc})") from None


def _walk(value: Any, key: str) -> Iterator[tuple[str, Any]]:
    """Every (key path, leaf) of a nested dict/list document."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _walk(v, f"{key}.{k}" if key else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _walk(v, f"{key}.{i}")
    else:
        yield key, value


def _describe(value: int | float) -> str:
    """A number for a message, also one too large for ``float`` or ``str``."""
    if isinstance(value, int) and abs(value) > 10**15:
        return f"an integer of about 10^{int(math.log10(abs(value)))}"
    return repr(value)


def check_numbers(raw: Any, path: Path) -> None:
    """Refuse NaN, infinities and numbers beyond ``MAX_MAGNITUDE``, naming each key."""
    bad = []
    for key, value in _walk(raw, ""):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        if isinstance(value, float) and math.isnan(value):
            bad.append(f"{path}: key '{key}': is NaN (.nan); expected a finite number")
        elif isinstance(value, float) and math.isinf(value):
            bad.append(f"{path}: key '{key}': is infinite ({'-' if value < 0 else ''}.inf); "
                       "expected a finite number")
        elif abs(value) > MAX_MAGNITUDE:
            bad.append(f"{path}: key '{key}': {_describe(value)} is out of range (a setting's "
                       f"magnitude is at most {MAX_MAGNITUDE:g})")
    if bad:
        raise ConfigError("invalid case settings\n" + "\n".join(bad[:10]))
