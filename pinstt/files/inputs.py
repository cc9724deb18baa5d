"""Every input file is read here: once, as a regular file, within a size cap, into bytes.

A stage hands the same bytes to its custody check and to its consumer (a file swapped between
two reads cannot pass one and feed the other). Devices, FIFOs and folders are refused before
anything is read (opened non-blocking, so a FIFO cannot hang the stage); a file over its cap is
refused from its size, never read. An NPZ archive is read member by member with each member's
decompressed size capped and each ``.npy`` header checked against the bytes that follow it
before any array is allocated (a deflate bomb or a header declaring 10^15 elements costs
nothing). Messages name the file and never quote its contents.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import math
import os
import stat
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.errors import ArtifactError, PinsttError, SpecError

MiB = 1 << 20
#: largest spec (.stl) or settings (.yaml) file: a task fits in a few kilobytes
TEXT_LIMIT = 4 * MiB
#: largest JSON artifact (certificate.json, a simulation summary)
JSON_LIMIT = 64 * MiB
#: largest binary artifact (tube.npz, collocation.npz, plan.npz, verified.onnx)
ARTIFACT_LIMIT = 1024 * MiB
#: largest trajectory file (CSV or NPZ) read by ``pinstt robustness``
TRAJECTORY_LIMIT = 512 * MiB
#: largest MCAP log read by ``pinstt plot`` and ``inspect``
LOG_LIMIT = 2048 * MiB
#: largest decompressed NPZ member, and all members of one archive together
MEMBER_LIMIT = 256 * MiB
#: most members of one NPZ archive
MAX_MEMBERS = 10_000

#: sha256 of every file read in the current :func:`reading` scope, by the path as given
_digests: dict[str, str] | None = None


@contextlib.contextmanager
def reading() -> Iterator[None]:
    """A scope (one stage run, one model load) in which every file is hashed as it is read:
    :func:`digest` then returns the hash of the bytes the stage consumed, never of a second
    read, and a file read twice with different contents is refused. Scopes nest (the outer
    one holds)."""
    global _digests
    if _digests is not None:
        yield
        return
    _digests = {}
    try:
        yield
    finally:
        _digests = None


def _key(path: str | os.PathLike[str]) -> str:
    return os.path.abspath(os.fspath(path))


def _record(path: Path, data: bytes, error: type[PinsttError], what: str) -> None:
    """Remember the hash of ``data`` read from ``path`` (in a :func:`reading` scope); refuse
    a file whose contents changed since an earlier read in the same scope."""
    if _digests is None:
        return
    value = hashlib.sha256(data).hexdigest()
    known = _digests.setdefault(_key(path), value)
    if known != value:
        raise _raise(error, path, f"the {what} changed while pinstt was reading it (another "
                                  "process is writing it?); run again once it is written")


def digest(path: str | os.PathLike[str], what: str = "input",
           error: type[PinsttError] = ArtifactError) -> str:
    """Hex sha256 of the file ``path``: of the bytes already read in this :func:`reading`
    scope when there were any, else of a fresh read (capped, regular files only)."""
    if _digests is not None and _key(path) in _digests:
        return _digests[_key(path)]
    hasher = hashlib.sha256()
    for block in _blocks(Path(path), what, LOG_LIMIT, error, whole=False):  # streamed
        hasher.update(block)
    value = hasher.hexdigest()
    if _digests is not None:
        _digests[_key(path)] = value
    return value


def _size(value: float) -> str:
    """A byte count for a message (``12.0 MiB``)."""
    return f"{value / MiB:.1f} MiB" if value >= MiB else f"{int(value)} bytes"


def _kind_of(mode: int) -> str:
    """What a non-regular file is, for a message."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _raise(kind: type[PinsttError], path: Path, message: str) -> PinsttError:
    """The error ``kind`` for ``path`` with ``message`` (SpecError takes the file apart)."""
    if issubclass(kind, SpecError):
        return kind(message, file=str(path))
    return kind(f"{path}: {message}")


def _blocks(path: Path, what: str, limit: int, error: type[PinsttError], missing: str = "",
            whole: bool = True) -> Iterator[bytes]:
    """The bytes of the regular file ``path`` in blocks of 16 MiB (with ``whole``, the first
    one is the whole file, read in one call), refused with ``error`` when it is not a regular
    file or more than ``limit``."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        raise _raise(error, path, f"no such {what}{missing}") from None
    except IsADirectoryError:
        raise _raise(error, path, f"is a folder, expected a {what}") from None
    except OSError as exc:
        raise _raise(error, path, f"cannot read the {what} ({exc.strerror})") from None
    except ValueError:  # a NUL byte in the path
        raise _raise(error, path, f"no such {what} (the path holds a NUL byte)") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _raise(error, path, f"is {_kind_of(info.st_mode)}, expected a {what} "
                                      "(a regular file)")
        if info.st_size > limit:
            raise _raise(error, path, f"the {what} is {_size(info.st_size)}, more than the "
                                      f"{_size(limit)} pinstt reads")
        total, want = 0, info.st_size + 1 if whole else 1 << 24
        while True:  # a file that grows while read is still capped
            block = os.read(fd, max(1, min(want, limit + 1 - total)))
            if not block:
                return
            total += len(block)
            if total > limit:
                raise _raise(error, path, f"the {what} is more than the {_size(limit)} pinstt "
                                          "reads")
            yield block
            want = 1 << 24
    except OSError as exc:
        raise _raise(error, path, f"cannot read the {what} ({exc.strerror})") from None
    finally:
        os.close(fd)


def read_input(path: str | os.PathLike[str], what: str, *, limit: int = ARTIFACT_LIMIT,
               error: type[PinsttError] = ArtifactError, missing: str = "") -> bytes:
    """The bytes of the regular file ``path`` (a ``what``, e.g. "spec file"), at most ``limit``.

    Refused with ``error`` naming the file: missing (``missing`` is appended as the hint), a
    folder, a device, a FIFO or a socket, unreadable, or larger than ``limit`` bytes.
    """
    path = Path(path)
    chunks = list(_blocks(path, what, limit, error, missing))
    data = chunks[0] if len(chunks) == 1 else b"".join(chunks)  # one read: no second copy
    _record(path, data, error, what)
    return data


def read_text(path: str | os.PathLike[str], what: str, *, limit: int = TEXT_LIMIT,
              error: type[PinsttError] = ArtifactError) -> str:
    """``read_input`` as UTF-8 text (a leading byte-order mark dropped); refused if not UTF-8."""
    data = read_input(path, what, limit=limit, error=error)
    try:
        return strip_bom(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise _raise(error, Path(path), f"not a {what} (byte {exc.start} is not UTF-8 "
                                        "text)") from None


def strip_bom(text: str) -> str:
    """``text`` without a leading UTF-8 byte-order mark (editors on Windows write one)."""
    return text[1:] if text.startswith("\ufeff") else text


def is_zip(data: bytes) -> bool:
    """Whether ``data`` looks like a zip archive (an NPZ file)."""
    return zipfile.is_zipfile(io.BytesIO(data))


def _header(member: bytes) -> tuple[tuple[int, ...], np.dtype, bool, int]:
    """(shape, dtype, fortran order, header length) of one ``.npy`` member; ValueError if
    it is not one."""
    stream = io.BytesIO(member)
    version = np.lib.format.read_magic(stream)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
    elif version in ((2, 0), (3, 0)):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
    else:  # pragma: no cover - read_magic accepts only these today
        raise ValueError(f"unknown .npy version {version}")
    return shape, dtype, fortran, stream.tell()


def load_npz(data: bytes, path: str | os.PathLike[str], what: str, *,
             error: type[PinsttError] = ArtifactError, member_limit: int = MEMBER_LIMIT,
             hint: str = "") -> dict[str, np.ndarray]:
    """The arrays of the NPZ archive ``data`` (read from ``path``), as data: no pickles, every
    member's decompressed size and declared array size capped, refused with ``error``."""
    path = Path(path)

    def fail(message: str) -> PinsttError:
        return _raise(error, path, f"{message}{hint}")

    if not data:
        raise fail(f"not a {what} (an empty file)")
    if data[:6] == b"\x93NUMPY":
        raise fail(f"not a {what} (a single .npy array, not an NPZ archive)")
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, OSError, EOFError,
            NotImplementedError):
        raise fail(f"not a {what} (not an NPZ archive, or truncated)") from None
    arrays: dict[str, np.ndarray] = {}
    budget = member_limit
    with archive:
        infos = archive.infolist()
        if len(infos) > MAX_MEMBERS:
            raise fail(f"not a {what} ({len(infos)} members, more than {MAX_MEMBERS})")
        declared = sum(info.file_size for info in infos)  # refused before any is read
        if declared > member_limit:
            raise fail(f"the {what}'s members decompress to {_size(declared)}, more than the "
                       f"{_size(member_limit)} pinstt reads")
        for info in infos:
            name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
            shown = name[:60].encode("ascii", "backslashreplace").decode()
            if info.file_size > budget:
                raise fail(f"member '{shown}' of the {what} decompresses to "
                           f"{_size(info.file_size)}, more than the {_size(member_limit)} "
                           "pinstt reads")
            try:
                with archive.open(info) as handle:
                    member = handle.read(budget + 1)
            except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, OSError, EOFError,
                    NotImplementedError, RuntimeError) as exc:
                raise fail(f"not a {what} (member '{shown}' is damaged: "
                           f"{type(exc).__name__})") from None
            if len(member) > budget:
                raise fail(f"the {what}'s members decompress to more than "
                           f"{_size(member_limit)}, which pinstt does not read")
            budget -= len(member)
            arrays[name] = _array(member, shown, what, fail)
    return arrays


def _array(member: bytes, name: str, what: str, fail: Callable[[str], PinsttError]) -> np.ndarray:
    """One ``.npy`` member as an array, its declared size checked before allocating it."""
    try:
        shape, dtype, fortran, offset = _header(member)
    except (ValueError, SyntaxError, TypeError, EOFError, OverflowError):
        raise fail(f"not a {what} (member '{name}' is not a .npy array)") from None
    if dtype.hasobject:
        raise fail(f"not a {what} (member '{name}' holds Python objects, which pinstt never "
                   "unpickles)")
    count = math.prod(shape)
    if count * dtype.itemsize != len(member) - offset:
        raise fail(f"not a {what} (member '{name}' declares shape {_shape(shape)} of "
                   f"{dtype.str}, {_size(count * dtype.itemsize)}, but holds "
                   f"{_size(len(member) - offset)}: truncated or forged)")
    try:
        flat = np.frombuffer(member, dtype=dtype, count=count, offset=offset)
        array = flat.reshape(shape[::-1]).T if fortran else flat.reshape(shape)
        return array.copy()
    except (ValueError, TypeError, MemoryError) as exc:
        raise fail(f"not a {what} (member '{name}': {type(exc).__name__})") from None


def _shape(shape: tuple[int, ...]) -> str:
    """A declared shape for a message (long ones shortened)."""
    text = str(tuple(shape))
    return text if len(text) <= 60 else text[:57] + "..."


def read_npz(path: str | os.PathLike[str], what: str, *, limit: int = ARTIFACT_LIMIT,
             error: type[PinsttError] = ArtifactError, missing: str = "",
             hint: str = "") -> tuple[bytes, dict[str, np.ndarray]]:
    """The bytes of the NPZ file ``path`` and its arrays (:func:`read_input`, :func:`load_npz`)."""
    data = read_input(path, what, limit=limit, error=error, missing=missing)
    return data, load_npz(data, path, what, error=error, hint=hint)


def text_of(arrays: dict[str, np.ndarray], key: str) -> str:
    """The string stored as the 0-d array ``arrays[key]``; KeyError or TypeError otherwise."""
    value = arrays[key]
    if value.shape != () or value.dtype.kind != "U":
        raise TypeError(f"{key} is not a string")
    return str(value)


def number_of(value: Any) -> float:
    """A real, finite-or-not scalar from a 0-d or one-element array; TypeError otherwise."""
    array = np.asarray(value)
    if array.size != 1 or array.dtype.kind not in "biuf":
        raise TypeError("not a real scalar")
    return float(array.reshape(()))
