"""`pinstt inspect ARTIFACT`: an artifact's metadata and its provenance chain back to the spec."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from pinstt.errors import ArtifactError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `pinstt inspect`."""
    parser.add_argument("artifact", type=Path)
    parser.add_argument("--json", action="store_true", help="print the chain as JSON")


def check_known_format(meta: Any, path: Path) -> dict[str, Any]:
    """``meta`` if it is provenance of a known artifact kind in this pinstt's format, else refuse.

    The kind is read from the record itself (a ``.json`` file may be a certificate or a
    simulation summary), so any artifact pinstt writes can be inspected.
    """
    from pinstt.artifacts import FORMAT_VERSIONS, check_meta

    if not isinstance(meta, dict) or "format_version" not in meta:
        raise ArtifactError(f"{path}: not a pinstt artifact (no provenance metadata)")
    kind = meta.get("kind")
    if kind not in FORMAT_VERSIONS:
        raise ArtifactError(f"{path}: unknown artifact kind {kind!r} (known: "
                            f"{', '.join(FORMAT_VERSIONS)}); made by a newer pinstt?")
    return check_meta(meta, kind, path)


def read_any_meta(path: Path, *, check: bool = True) -> dict[str, Any]:
    """The embedded provenance of any pinstt artifact, by file type.

    With ``check`` (the default) an unknown kind or format version is refused with an
    ArtifactError, as every stage refuses it.
    """
    meta = _read_raw_meta(path)
    return check_known_format(meta, path) if check else meta


def _read_raw_meta(path: Path) -> Any:
    """The provenance record stored in ``path``, unchecked."""
    if not path.exists():
        raise ArtifactError(f"{path}: no such artifact")
    suffix = path.suffix
    try:
        if suffix == ".npz":
            import numpy as np

            with np.load(path, allow_pickle=False) as data:
                return json.loads(str(data["meta"]))
        if suffix == ".pt":
            import torch

            return json.loads(torch.load(path, map_location="cpu", weights_only=True)["meta_json"])
        if suffix == ".json":
            return json.loads(path.read_text())["meta"]
        if suffix == ".onnx":
            import onnx

            props = {p.key: p.value for p in onnx.load(str(path), load_external_data=False).metadata_props}
            return json.loads(props["pinstt_meta"])
        if suffix == ".mcap":
            from pinstt.sim.mcap_log import read_metadata

            return read_metadata(path)
    except Exception as exc:  # noqa: BLE001 - a corrupt file fails in library-specific ways
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise ArtifactError(f"{path}: no readable pinstt metadata ({type(exc).__name__}"
                            f"{': ' + reason[:200] if reason else ''})") from None
    raise ArtifactError(f"{path}: unknown artifact type '{suffix}' (expected .npz, .pt, .json, "
                        ".onnx or .mcap)")


def chain(path: Path, depth: int = 0, seen: set[str] | None = None) -> list[dict[str, Any]]:
    """This artifact's metadata, then each input's, recursively (spec and settings are leaves)."""
    from pinstt.artifacts import sha256_file

    seen = set() if seen is None else seen
    meta = read_any_meta(path)
    rows = [{"depth": depth, "path": str(path), "meta": meta}]
    for name, entry in meta.get("inputs", {}).items():
        src = Path(entry["path"])
        key = f"{src}:{entry['sha256']}"
        status = "missing" if not src.exists() else (
            "matches" if sha256_file(src) == entry["sha256"] else "CHANGED since")
        row = {"depth": depth + 1, "path": str(src), "input": name, "status": status,
               "sha256": entry["sha256"]}
        rows.append(row)
        if status == "matches" and key not in seen and src.suffix in (".npz", ".pt", ".json", ".onnx"):
            seen.add(key)
            try:
                rows.extend(chain(src, depth + 1, seen))
            except ArtifactError as exc:  # an upstream file pinstt cannot read: say so, go on
                row["status"] = f"matches, but unreadable: {exc}"
    return rows


def verdicts(rows: list[dict[str, Any]]) -> list[str]:
    """The certificate's verdicts met along the chain: tube certified?, tracking proven?"""
    out = []
    for row in rows:
        path = Path(row["path"])
        if "meta" not in row:
            continue
        try:
            if path.suffix == ".onnx":
                import onnx

                props = {p.key: p.value for p in onnx.load(str(path),
                                                           load_external_data=False).metadata_props}
                out.append(f"{path}: tracking {props.get('tracking', 'not stated (older export)')}")
            elif row["meta"].get("kind") == "certificate":
                cert = json.loads(path.read_text())
                tr = cert.get("tracking") or {}
                fails = ", ".join(f"{f['name']} short by {-float(f['margin']):.4g}"
                                  for f in tr.get("failed", [])
                                  if isinstance(f.get("margin"), (int, float)))
                out.append(f"{path}: tube {'CERTIFIED' if cert.get('passed') else 'NOT certified'}"
                           f"; tracking {'PROVEN' if tr.get('proven') else 'NOT proven'}"
                           f"{' (' + (tr.get('reason') or fails) + ')' if not tr.get('proven') else ''}")
        except (OSError, ValueError, KeyError):  # the chain above already said what it could
            continue
    return out


def run(args: argparse.Namespace) -> int:
    """Print the chain (indented text, or JSON with ``--json``); exit 2 on an unreadable file."""
    rows = chain(args.artifact)
    if args.json:
        print(json.dumps(rows, indent=2, default=str))
        return 0
    for row in rows:
        pad = "  " * row["depth"]
        if "meta" in row:
            m = row["meta"]
            extra = {k: v for k, v in m.items() if k not in ("inputs", "kind", "format_version",
                                                            "pinstt_version", "created", "seed")}
            print(f"{pad}{row['path']}: {m.get('kind')} v{m.get('format_version')} "
                  f"(pinstt {m.get('pinstt_version')}, {m.get('created')}, seed {m.get('seed')})")
            for k, v in extra.items():
                text = json.dumps(v, default=str)
                print(f"{pad}  {k}: {text[:100]}")
        else:
            print(f"{pad}<- {row['input']}: {row['path']} sha256 {row['sha256'][:12]}… "
                  f"({row['status']})")
    for line in verdicts(rows):
        print(line)
    return 0
