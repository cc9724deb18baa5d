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
from pinstt.files.inputs import TEXT_LIMIT, read_input, strip_bom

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


#: most nodes a settings document may expand to, aliases counted at every use (a task needs
#: a few hundred; an alias bomb of a few hundred bytes expands to billions)
MAX_NODES = 100_000


def expanded_size(root: yaml.Node, limit: int = MAX_NODES) -> int:
    """Nodes of the document under ``root`` with every alias expanded, counted without
    expanding anything (each node once, memoised); stops past ``limit``. ValueError on a
    node that contains itself (a recursive alias)."""
    sizes: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if key in sizes:
            continue
        children: list[yaml.Node] = []
        if isinstance(node, yaml.SequenceNode):
            children = list(node.value)
        elif isinstance(node, yaml.MappingNode):
            children = [n for pair in node.value for n in pair]
        if done:
            on_path.discard(key)
            sizes[key] = min(limit + 1, 1 + sum(sizes[id(c)] for c in children))
            continue
        if key in on_path:
            raise ValueError("an alias refers to a node that contains it (a recursive document)")
        on_path.add(key)
        stack.append((node, True))
        for child in children:
            if id(child) in on_path:
                raise ValueError("an alias refers to a node that contains it (a recursive "
                                 "document)")
            if id(child) not in sizes:
                stack.append((child, False))
    return sizes[id(root)]


def parse_yaml(text: str, where: str) -> Any:
    """The YAML document ``text`` (from ``where``: a file or an argument), duplicate keys,
    recursive aliases and alias expansion beyond ``MAX_NODES`` refused; every failure is a
    ConfigError naming ``where``."""
    loader = None
    try:
        loader = _UniqueKeyLoader(strip_bom(text))  # its reader refuses control characters
        node = loader.get_single_node()
        if node is None:
            return None
        size = expanded_size(node)
        if size > MAX_NODES:
            raise ConfigError(f"{where}: expands to more than {MAX_NODES} values (anchors and "
                              "aliases '*name' counted at every use); a settings file needs a "
                              "few hundred")
        return loader.construct_document(node)
    except ConfigError:
        raise
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f"{where}:{mark.line + 1}:{mark.column + 1}" if mark else where
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{at}: not valid YAML ({problem})") from None
    except RecursionError:
        raise ConfigError(f"{where}: not valid YAML (nested too deeply)") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits, a recursive alias
        raise ConfigError(f"{where}: not valid YAML ({str(exc).splitlines()[0][:200]})") from None
    finally:
        if loader is not None:
            loader.dispose()


def read_yaml(path: Path) -> Any:
    """The parsed YAML document of ``path``; every failure is a ConfigError naming the file."""
    data = read_input(path, "case settings file", limit=TEXT_LIMIT, error=ConfigError)
    text = _decode(path, data)
    if "\0" in text:
        raise ConfigError(f"{path}: contains NUL bytes; a settings file is YAML text")
    return parse_yaml(text, str(path))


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
