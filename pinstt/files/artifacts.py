"""Versioned, atomically written artifacts: provenance metadata, hashes, format checks.

Every artifact embeds a ``meta`` dict (kind, format version, pinstt version, sha256 of every
input, seed, creation time). A stage refuses an input whose kind or format version it does not
know. Writes go through :mod:`pinstt.files.outputs`: to a temporary file in the destination folder,
renamed into place with the stage's other outputs, so an interrupted stage never leaves a half
artifact or a mix of two runs.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pinstt import __version__
from pinstt.errors import ArtifactError
# the writing side lives in pinstt.files.outputs; these names stay here for the writers that
# import them
from pinstt.files.outputs import atomic_path, current_umask, file_mode  # noqa: F401
from pinstt.files.outputs import active_outputs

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
    # onnx 2: every metadata value is re-derived on load and compared, unknown keys refused (a
    # version-1 model may lack keys that this check requires)
    "onnx": 2,
    "controller": 1,  # the generated C controller (controller.c, controller.h)
    "simulation": 1,
    "log": 1,
}


def sha256_bytes(data: bytes) -> str:
    """Hex sha256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex sha256 of a file's bytes: of those a stage already read, if it read them
    (:func:`pinstt.files.inputs.digest`); of the written, not yet landed file when ``path`` is an
    output of the running stage (a log records its artifact's hash)."""
    from pinstt.files.inputs import digest

    outputs = active_outputs()
    staged = outputs.staged(Path(path)) if outputs is not None else None
    return digest(staged or path, "input")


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
    recorded_inputs(meta, path)
    return meta


def recorded_inputs(meta: dict[str, Any], path: Any) -> dict[str, dict[str, str]]:
    """``meta.inputs`` (input name -> its recorded path and sha256); ArtifactError when malformed."""
    inputs = meta.get("inputs", {})
    if not isinstance(inputs, dict) or not all(
            isinstance(v, dict) and isinstance(v.get("path"), str)
            and isinstance(v.get("sha256"), str) for v in inputs.values()):
        raise ArtifactError(f"{path}: malformed provenance (meta.inputs must map each input to "
                            "its path and sha256); rebuild it with pinstt")
    return inputs


def _shown(value: Any) -> str:
    """A metadata value for a message: its repr, at most 40 characters."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def input_hash(meta: Mapping[str, Any], name: str) -> str | None:
    """The recorded sha256 of input ``name`` in ``meta`` (None if absent)."""
    entry = meta.get("inputs", {}).get(name)
    return entry["sha256"] if entry else None


def write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=False) + "\n")


def read_json(path: str | os.PathLike[str], kind: str) -> dict[str, Any]:
    """Read a JSON artifact of ``kind`` and check its embedded ``meta``."""
    from pinstt.files.inputs import JSON_LIMIT, read_input, strip_bom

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


def check_upstream(meta: dict[str, Any], path: Path, inputs: dict[str, Path]) -> None:
    """Refuse an upstream artifact made from different spec/case files than the current ones."""
    recorded_case = (meta.get("inputs", {}).get("case") or {}).get("path")
    current_case = inputs.get("case")
    if recorded_case and current_case is not None and Path(recorded_case).stem != \
            Path(current_case).stem and input_hash(meta, "case") != sha256_file(current_case):
        raise ArtifactError(f"{path}: was made for another case, '{Path(recorded_case).stem}' "
                            f"(from {recorded_case}), not '{Path(current_case).stem}' "
                            f"({current_case}); use this case's own artifacts")
    for name, current in inputs.items():
        recorded = input_hash(meta, name)
        if recorded is not None and recorded != sha256_file(current):
            raise ArtifactError(f"{path}: was made from a different {name} ({current} changed "
                                f"since); rebuild it (e.g. rerun snakemake)")
