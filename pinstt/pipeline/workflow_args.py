"""The workflow config's ``train_args``: split as a shell would, and only flags that leave the
workflow's own inputs and outputs alone (the rules pass the result without a shell parse)."""

from __future__ import annotations

import re
import shlex

from pinstt.errors import ConfigError

#: flags of `pinstt train` a workflow config may add, and whether each takes a value
TRAIN_FLAGS = {"--quiet": False, "--seed": True}
_INTEGER = re.compile(r"\d{1,19}")


def train_arguments(text: object, where: str = "config/config.yaml") -> list[str]:
    """``train_args`` as an argument list; refuse anything but :data:`TRAIN_FLAGS`."""
    if text is None:
        return []
    if not isinstance(text, str):
        raise ConfigError(f"{where}: train_args must be a string of flags, e.g. \"--quiet\"")
    try:
        tokens = shlex.split(text)
    except ValueError as exc:
        raise ConfigError(f"{where}: train_args {text!r}: {exc}") from None
    allowed = ", ".join(f"{k}{' N' if v else ''}" for k, v in TRAIN_FLAGS.items())
    out: list[str] = []
    rest = iter(tokens)
    for token in rest:
        name, eq, value = token.partition("=")
        if name not in TRAIN_FLAGS:
            raise ConfigError(f"{where}: train_args: {token!r} is not allowed (allowed: "
                              f"{allowed}); the workflow names the case, inputs and outputs")
        if not TRAIN_FLAGS[name]:
            if eq:
                raise ConfigError(f"{where}: train_args: {name} takes no value")
            out.append(name)
            continue
        if not eq:
            value = next(rest, "")
        if not _INTEGER.fullmatch(value):
            raise ConfigError(f"{where}: train_args: {name} needs a non-negative integer, "
                              f"got {value!r}")
        out += [name, value]
    return out
