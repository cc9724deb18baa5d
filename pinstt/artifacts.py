"""Versioned, atomically written artifacts: provenance metadata, hashes, format checks.

Every artifact embeds a ``meta`` dict (kind, format version, pinstt version, sha256 of every
input, seed, creation time). A stage refuses an input whose kind or format version it does not
know. Writes go to a temporary file in the destination folder and are renamed into place, so
an interrupted stage never leaves a half artifact.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from pinstt import __version__
from pinstt.errors import ArtifactError, OutputError

#: Format version of each artifact kind. Bump one when its layout changes; stages refuse others.
FORMAT_VERSIONS: dict[str, int] = {
    "collocation": 1,
    "plan": 1,
    "tube": 2,  # 1 was a torch file (tube.pt); 2 is tube.npz, read without torch
    # 2: the tracking proof runs on coarse cells first (its margins and cells differ from 1's,
    # so export's re-derivation would refuse a version-1 certificate as made by another pinstt)
    # 3: the tracking part states its start set, the agent radius and radius_positive; the
    # float32 check records the measured kernel accuracy; every number carries a label
    "certificate": 3,
    "onnx": 1,
    "controller": 1,  # the generated C controller (controller.c, controller.h)
    "simulation": 1,
    "log": 1,
}


def sha256_bytes(data: bytes) -> str:
    """Hex sha256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex sha256 of a file's bytes: of those a stage already read, if it read them
    (:func:`pinstt.inputs.digest`)."""
    from pinstt.inputs import digest

    return digest(path, "input")


def make_meta(kind: str, inputs: Mapping[str, str | os.PathLike[str]], *, seed: int | None = None,
              **extra: Any) -> dict[str, Any]:
    """Provenance record for a new artifact of ``kind`` made from the files ``inputs``."""
    if kind not in FORMAT_VERSIONS:
        raise ValueError(f"unknown artifact kind {kind!r}")
    return {
        "kind": kind,
        "format_version": FORMAT_VERSIONS[kind],
        "pinstt_version": __version__,
        "inputs": {name: {"path": str(path), "sha256": sha256_file(path)}
                   for name, path in inputs.items()},
        "seed": seed,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        **extra,
    }


def check_meta(meta: Any, kind: str, path: str | os.PathLike[str]) -> dict[str, Any]:
    """Return ``meta`` if it describes an artifact of ``kind`` in a known format, else refuse."""
    if not isinstance(meta, dict) or "format_version" not in meta:
        raise ArtifactError(f"{path}: not a pinstt artifact (no provenance metadata); "
                            f"rebuild it with the pinstt stage that makes {kind} artifacts")
    if meta.get("kind") != kind:
        raise ArtifactError(f"{path}: is a {_shown(meta.get('kind'))} artifact, expected {kind!r}")
    expected = FORMAT_VERSIONS[kind]
    version = meta["format_version"]
    if isinstance(version, bool) or not isinstance(version, int):
        raise ArtifactError(f"{path}: {kind} format version is {_shown(version)}, a "
                            f"{type(version).__name__}, not a whole number (this pinstt reads "
                            f"version {expected}); the file was edited or not made by pinstt")
    if meta["format_version"] != expected:
        raise ArtifactError(
            f"{path}: {kind} format version {meta['format_version']} is not supported "
            f"(this pinstt {__version__} reads version {expected}); rebuild it with this pinstt")
    inputs = meta.get("inputs", {})
    if not isinstance(inputs, dict) or not all(
            isinstance(v, dict) and isinstance(v.get("path"), str)
            and isinstance(v.get("sha256"), str) for v in inputs.values()):
        raise ArtifactError(f"{path}: malformed provenance (meta.inputs must map each input to "
                            "its path and sha256); rebuild it with pinstt")
    return meta


def _shown(value: Any) -> str:
    """A metadata value for a message: its repr, at most 40 characters."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def input_hash(meta: Mapping[str, Any], name: str) -> str | None:
    """The recorded sha256 of input ``name`` in ``meta`` (None if absent)."""
    entry = meta.get("inputs", {}).get(name)
    return entry["sha256"] if entry else None


def current_umask() -> int:
    """The process's file-creation mask (read without changing it for longer than a call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a plain ``open(path, "w")`` would give a new file: ``0o666`` less the umask.

    ``tempfile.mkstemp`` creates files readable by their owner only (0600); an artifact renamed
    from such a file must get this mode instead, so it is as readable as any other output.
    """
    return 0o666 & ~current_umask()


#: errno values that mean "this output cannot be written here", reported without a traceback
WRITE_ERRNOS = {errno.ENOSPC: "no space left on the device (disk full)",
                errno.EDQUOT: "disk quota exceeded",
                errno.EROFS: "the file system is read-only",
                errno.EACCES: "permission denied",
                errno.EPERM: "operation not permitted",
                errno.EFBIG: "file too large for this file system",
                errno.ENOTDIR: "a part of the path is a file, not a folder",
                errno.EISDIR: "is a folder"}


def output_error(path: str | os.PathLike[str], exc: OSError) -> OutputError:
    """A plain message for an OSError met while writing the output ``path``."""
    reason = WRITE_ERRNOS.get(exc.errno or 0, exc.strerror or str(exc))
    return OutputError(f"{path}: cannot write the output ({reason}); nothing was written")


def check_writable(path: str | os.PathLike[str]) -> None:
    """Refuse, before any work, an output that cannot be created: try a file in the nearest
    existing folder on its path (creating nothing that stays)."""
    target = Path(path)
    if target.is_dir():
        raise OutputError(f"{target}: is a folder; give the file to write (e.g. "
                          f"{target / 'out'}{target.suffix})")
    folder = target.parent
    while not folder.exists() and folder != folder.parent:  # the folders made later, on writing
        folder = folder.parent
    try:
        if not folder.is_dir():
            raise OSError(errno.ENOTDIR, os.strerror(errno.ENOTDIR), str(folder))
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".probe", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise output_error(target, exc) from None


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    On any exception (KeyboardInterrupt included) the temporary file is removed and
    ``path`` is left untouched; a write that fails for want of space or permission is an
    :class:`OutputError`. The final file has the mode of a normally created file
    (``0o666`` less the umask), not mkstemp's 0600.
    """
    target = Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                                        dir=target.parent)
    except OSError as exc:
        raise output_error(target, exc) from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, file_mode())
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError) and exc.errno in WRITE_ERRNOS:
            raise output_error(target, exc) from None
        raise


def write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=False) + "\n")


def read_json(path: str | os.PathLike[str], kind: str) -> dict[str, Any]:
    """Read a JSON artifact of ``kind`` and check its embedded ``meta``."""
    from pinstt.inputs import JSON_LIMIT, read_input, strip_bom

    raw = read_input(path, f"{kind} artifact", limit=JSON_LIMIT)
    try:
        data = json.loads(strip_bom(raw.decode("utf-8")))
    except UnicodeDecodeError as exc:
        raise ArtifactError(f"{path}: not a {kind} file (byte {exc.start} is not UTF-8 text)") \
            from None
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    except (OSError, RecursionError, ValueError) as exc:
        raise ArtifactError(f"{path}: cannot read the {kind} file ({type(exc).__name__})") from None
    check_meta(data.get("meta") if isinstance(data, dict) else None, kind, path)
    return data
