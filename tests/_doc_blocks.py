"""Shell sessions quoted in the documentation: find them, run them, compare their output.

A session is a fenced code block whose first line starts with ``$ ``: each ``$ command`` line
is run by bash, and the lines up to the next command are its expected output. An expected line
``...`` stands for any number of lines. Before comparing, numbers with a fraction or an
exponent (times, margins, bounds) and epoch counts become ``N`` and runs of blanks one blank,
so a table with another column, row, name or integer count fails, a re-measured number does
not."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

_FENCE = re.compile(r"^```([\w-]*)\s*$")
_NUMBER = re.compile(r"(?<![\w.])[+-]?(?:\d+\.\d*|\.\d+|\d+(?=e[+-]?\d))(?:e[+-]?\d+)?(?![\w.])")
_COUNTED = re.compile(r"\b\d+(/\d+)?(?= epochs\b)")
ELLIPSIS = "..."


@dataclass
class Command:
    """One ``$ command`` of a session and the output the documentation shows for it."""

    text: str
    expected: list[str] = field(default_factory=list)


@dataclass
class Session:
    """A quoted shell session: where it is and its commands in order."""

    path: Path
    line: int
    commands: list[Command]

    @property
    def where(self) -> str:
        """``file:line`` of the block's first command."""
        return f"{self.path.name}:{self.line}"


def sessions(path: Path) -> list[Session]:
    """Every shell session quoted in the markdown file ``path``, in order."""
    found: list[Session] = []
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        fence = _FENCE.match(lines[i])
        if not fence:
            i += 1
            continue
        start = i + 1
        end = start
        while end < len(lines) and not lines[end].startswith("```"):
            end += 1
        body = lines[start:end]
        if fence.group(1) in ("", "console") and body and body[0].startswith("$ "):
            commands: list[Command] = []
            for text in body:
                if text.startswith("$ "):
                    commands.append(Command(text[2:]))
                else:
                    commands[-1].expected.append(text)
            found.append(Session(path, start + 1, commands))
        i = end + 1
    return found


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """``(line, code)`` of every fenced ``python`` block in the markdown file ``path``."""
    found: list[tuple[int, str]] = []
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() == "```python":
            end = i + 1
            while end < len(lines) and not lines[end].startswith("```"):
                end += 1
            found.append((i + 2, "\n".join(lines[i + 1:end])))
            i = end
        i += 1
    return found


def normalise(line: str) -> str:
    """A line with its measured numbers as ``N`` and its blank runs as one blank."""
    line = _COUNTED.sub("N", _NUMBER.sub("N", line))
    return " ".join(line.split())


def matches(expected: list[str], actual: list[str]) -> bool:
    """Whether ``actual`` fits ``expected``, where an ``...`` line stands for any lines."""
    want = [ELLIPSIS if w.strip() == ELLIPSIS else normalise(w) for w in expected]
    got = [normalise(a) for a in actual]
    while want and want[-1] == "" and want[-1] != ELLIPSIS:
        want.pop()
    while got and got[-1] == "":
        got.pop()
    return _fit(want, got)


def _fit(want: list[str], got: list[str]) -> bool:
    """Glob-style matching of line lists, ``...`` being the wildcard (dynamic programming)."""
    # ok[j]: want[:i] can produce got[:j]
    ok = [True] + [False] * len(got)
    for w in want:
        if w == ELLIPSIS:
            for j in range(1, len(got) + 1):
                ok[j] = ok[j] or ok[j - 1]
        else:
            ok = [False] + [ok[j] and got[j] == w for j in range(len(got))]
    return ok[-1]
