"""The built LALR parser of the STL grammar, cached between processes.

Building the Lark parser from ``stl.lark`` costs more than parsing a spec, in every stage. The
built parser is saved with ``Lark.save`` (a pickle) beside the package's compiled files
(``pinstt/stl/__pycache__``), so it is trusted exactly as those ``.pyc`` files are, and only
when the folder and the file belong to this user and nobody else can write them; otherwise
the parser is built as before. The file name holds a hash of the grammar, the options and the
Lark version, and it is written atomically, so a stale or half-written cache is never read.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

import lark
from lark import Lark


def cache_file(grammar: Path, text: str, options: dict[str, Any]) -> Path:
    """Where the parser built from ``text`` with ``options`` is cached."""
    key = hashlib.sha256(repr((text, sorted(options.items()), lark.__version__)).encode())
    return grammar.parent / "__pycache__" / f"stl-parser.{key.hexdigest()[:20]}.lark"


def private(path: Path) -> bool:
    """Whether ``path`` belongs to this user and no one else may write it."""
    getuid = getattr(os, "getuid", None)
    if getuid is None:  # no owners to check (Windows): never trust a cache
        return False
    try:
        info = path.lstat()
    except OSError:
        return False
    return (not stat.S_ISLNK(info.st_mode) and info.st_uid == getuid()
            and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH))


def load_or_build(grammar: Path, options: dict[str, Any]) -> Lark:
    """The parser for ``grammar``: from the cache when it is there and private, else built
    (and then saved for the next process, if the folder can be written)."""
    text = grammar.read_text()
    path = cache_file(grammar, text, options)
    if private(path.parent) and private(path):
        with contextlib.suppress(Exception):  # unreadable or from another Lark: build it
            with open(path, "rb") as handle:
                return Lark.load(handle)
    parser = Lark(text, **options)
    save(parser, path)
    return parser


def save(parser: Lark, path: Path) -> None:
    """Write the parser to ``path`` atomically; silently skipped where that cannot be done."""
    tmp = None
    try:
        path.parent.mkdir(mode=0o700, exist_ok=True)
        if not private(path.parent):
            return
        fd, tmp = tempfile.mkstemp(prefix=".stl-parser.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as handle:
            parser.save(handle)
        os.replace(tmp, path)
        tmp = None
    except OSError:
        pass
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
