"""`pinstt inspect ARTIFACT`: an artifact's metadata and its provenance chain back to the spec."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

from pinstt.errors import ArtifactError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `pinstt inspect`."""
    parser.add_argument("artifact", type=Path,
                        help="an artifact: collocation.npz, plan.npz, tube.npz, "
                             "certificate.json, verified.onnx, a simulation .json or an .mcap log")
    parser.add_argument("--inputs", type=Path, nargs="+", default=[], metavar="PATH",
                        help="files or folders whose recorded inputs may be opened, hashed and "
                             "followed (e.g. --inputs artifacts/quadrotor specs); paths an "
                             "artifact records are never opened otherwise")
    parser.add_argument("--json", action="store_true", help="print the chain as JSON")
    parser.add_argument("--case", type=Path, metavar="YAML",
                        help="for a verified.onnx: the case settings to re-derive its "
                             "certification for (without it only what needs no case is checked)")


def check_known_format(meta: Any, path: Path) -> dict[str, Any]:
    """``meta`` if it is provenance of a known artifact kind in this pinstt's format, else refuse.

    The kind is read from the record itself (a ``.json`` file may be a certificate or a
    simulation summary), so any artifact pinstt writes can be inspected.
    """
    from pinstt.files.artifacts import FORMAT_VERSIONS, check_meta

    if not isinstance(meta, dict) or "format_version" not in meta:
        raise ArtifactError(f"{path}: not a pinstt artifact (no provenance metadata)")
    kind = meta.get("kind")
    if not isinstance(kind, str) or kind not in FORMAT_VERSIONS:
        shown = repr(kind) if len(repr(kind)) <= 40 else repr(kind)[:37] + "..."
        raise ArtifactError(f"{path}: unknown artifact kind {shown} (known: "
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
    """The provenance record stored in ``path``, unchecked (read once, within the caps)."""
    from pinstt.files.inputs import ARTIFACT_LIMIT, LOG_LIMIT, load_npz, read_input, text_of

    suffix = path.suffix
    if suffix not in (".npz", ".pt", ".json", ".onnx", ".mcap"):
        raise ArtifactError(f"{path}: unknown artifact type '{suffix[:20]}' (expected .npz, "
                            ".pt, .json, .onnx or .mcap)")
    data = read_input(path, "artifact", limit=LOG_LIMIT if suffix == ".mcap" else ARTIFACT_LIMIT)
    try:
        if suffix == ".npz":
            return json.loads(text_of(load_npz(data, path, "pinstt artifact"), "meta"))
        if suffix == ".pt":
            import io

            import torch

            return json.loads(torch.load(io.BytesIO(data), map_location="cpu",
                                         weights_only=True)["meta_json"])
        if suffix == ".json":
            from pinstt.files.inputs import strip_bom

            return json.loads(strip_bom(data.decode("utf-8")))["meta"]
        if suffix == ".onnx":
            return json.loads(_onnx_props(data)["pinstt_meta"])
        from pinstt.sim.mcap_log import read_metadata

        return read_metadata(path, data=data)
    except ArtifactError:
        raise
    except Exception as exc:  # noqa: BLE001 - a corrupt file fails in library-specific ways
        raise ArtifactError(f"{path}: no readable pinstt metadata ({type(exc).__name__})") \
            from None


def _onnx_props(data: bytes) -> dict[str, str]:
    """The metadata_props of the ONNX model ``data``."""
    import onnx

    return {p.key: p.value for p in onnx.load_model_from_string(data).metadata_props}


def _recorded(meta: dict[str, Any], path: Path) -> list[tuple[str, str, str]]:
    """(name, path, sha256) of every input ``meta`` records; a malformed record is refused."""
    from pinstt.files.artifacts import recorded_inputs

    return [(str(name), v["path"], v["sha256"]) for name, v in recorded_inputs(meta, path).items()]


def allowed(src: Path, named: list[Path]) -> bool:
    """Whether the recorded input ``src`` is a file the user named, or inside a folder named
    (symbolic links resolved: a link out of a named folder is not inside it)."""
    try:
        real = src.resolve()
    except (OSError, RuntimeError):
        return False
    for entry in named:
        try:
            root = entry.resolve()
        except (OSError, RuntimeError):
            continue
        if real == root or (root.is_dir() and real.is_relative_to(root)):
            return True
    return False


def chain(path: Path, depth: int = 0, seen: set[str] | None = None,
          named: list[Path] | None = None) -> list[dict[str, Any]]:
    """This artifact's metadata, then each input's, recursively (spec and settings are leaves);
    an input is opened only when it lies in ``named`` (files or folders the user named)."""
    from pinstt.files.artifacts import sha256_file

    seen = set() if seen is None else seen
    named = [] if named is None else named
    meta = read_any_meta(path)
    rows = [{"depth": depth, "path": str(path), "meta": meta}]
    for name, recorded, sha in _recorded(meta, path):
        src = Path(recorded)
        key = f"{src}:{sha}"
        if not allowed(src, named):
            status = "not opened (name it or its folder with --inputs to check it)"
        elif not src.exists():
            status = "missing"
        else:
            try:
                status = "matches" if sha256_file(src) == sha else "CHANGED since"
            except ArtifactError as exc:
                status = f"unreadable: {exc}"
        row = {"depth": depth + 1, "path": str(src), "input": name, "status": status,
               "sha256": sha}
        rows.append(row)
        if status == "matches" and key not in seen and src.suffix in (".npz", ".pt", ".json", ".onnx"):
            seen.add(key)
            try:
                rows.extend(chain(src, depth + 1, seen, named))
            except ArtifactError as exc:  # an upstream file pinstt cannot read: say so, go on
                row["status"] = f"matches, but unreadable: {exc}"
    return rows


def _failed_text(failed: Any) -> str:
    """The failed tracking conditions of a certificate, however malformed the list."""
    if not isinstance(failed, list):
        return ""
    return ", ".join(f"{str(f.get('name'))[:40]} short by {-float(f['margin']):.4g}"
                     for f in failed if isinstance(f, dict)
                     and isinstance(f.get("margin"), (int, float))
                     and not isinstance(f.get("margin"), bool))


def verdicts(rows: list[dict[str, Any]]) -> list[str]:
    """The certificate's verdicts met along the chain: tube certified?, tracking proven?"""
    from pinstt.files.inputs import JSON_LIMIT, read_input

    out = []
    for row in rows:
        path = Path(row["path"])
        if "meta" not in row:
            continue
        try:
            if path.suffix == ".onnx":
                props = _onnx_props(read_input(path, "artifact"))
                verdict, _, start = props.get("tracking", "not stated (older export)").partition(
                    "; start set")
                out.append(f"{path}: tracking {verdict[:300]} (as recorded in the model; the "
                           "custody line says whether it was re-derived)")
                if start:
                    out.append(f"{path}: start set{start[:400]}")
            elif row["meta"].get("kind") == "certificate":
                cert = json.loads(read_input(path, "certificate", limit=JSON_LIMIT))
                tr = cert.get("tracking") if isinstance(cert, dict) else None
                tr = tr if isinstance(tr, dict) else {}
                reason = tr.get("reason") if isinstance(tr.get("reason"), str) else ""
                why = (reason[:200] or _failed_text(tr.get("failed")))
                out.append(f"{path}: tube {'CERTIFIED' if cert.get('passed') is True else 'NOT certified'}"
                           f"; tracking {'PROVEN' if tr.get('proven') is True else 'NOT proven'}"
                           f"{' (' + why + ')' if tr.get('proven') is not True and why else ''}"
                           " (as recorded in the file, not re-derived; 'pinstt export' "
                           "re-derives it)")
                if tr.get("proven") is True and isinstance(tr.get("start_set"), dict):
                    from pinstt.certify.tracking import start_set_line

                    out.append(f"{path}: {start_set_line(tr['start_set'])[:400]}")
        except (ArtifactError, ValueError, KeyError, TypeError, RecursionError):
            continue  # the chain above already said what it could
        except Exception:  # noqa: BLE001 - protobuf's DecodeError and others
            continue
    return out


#: a float written with more digits than a person reads (0.07500000000000001)
_LONG_FLOAT = re.compile(r"-?\d+\.\d{6,}(?:e[+-]?\d+)?")


def short(value: Any, width: int = 90) -> str:
    """A metadata value on one line: floats to 4 significant digits, long lists and mappings
    summarised whole (never cut inside a number or a key)."""
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)):
        parts = [short(v, width) for v in value]
        text = "[" + ", ".join(parts) + "]"
        return text if len(text) <= width else f"[{len(parts)} items: {parts[0]}, ...]"
    if isinstance(value, dict):
        text = "{" + ", ".join(f"{k}: {short(v, width)}" for k, v in value.items()) + "}"
        return text if len(text) <= width else "{" + ", ".join(map(str, value)) + "}"
    return str(value)


def _certificate_lines(path: Path) -> list[str]:
    """The certificate's table of checks (as verify printed it), read within the caps."""
    from pinstt.commands.tables import check_table
    from pinstt.files.inputs import JSON_LIMIT, read_input

    try:
        cert = json.loads(read_input(path, "certificate", limit=JSON_LIMIT))
        return check_table(cert.get("checks", []))
    except Exception:  # noqa: BLE001 - a malformed certificate: the chain says what it could
        return []


def _onnx_lines(path: Path) -> list[str]:
    """The model's inputs and outputs with their shapes."""
    from pinstt.files.inputs import read_input

    try:
        import onnx

        graph = onnx.load_model_from_string(read_input(path, "artifact")).graph

        def sig(values: Any) -> str:
            out = []
            for v in values:
                dims = [d.dim_param or str(d.dim_value) for d in v.type.tensor_type.shape.dim]
                out.append(f"{v.name} [{', '.join(dims)}]")
            return ", ".join(out)

        return [f"inputs: {sig(graph.input)}; outputs: {sig(graph.output)} (float32)"]
    except Exception:  # noqa: BLE001 - protobuf's DecodeError and others: reported above
        return []


def custody_verdict(path: Path, case: Path | None) -> tuple[str, Exception | None]:
    """The custody verdict of a verified.onnx, in one line, and the refusal if it failed:
    re-derived for ``case`` (:func:`check_onnx`), else only what needs no case."""
    from pinstt.certify.custody import check_onnx, check_onnx_alone
    from pinstt.pipeline.preflight import load_case_and_spec
    from pinstt.errors import PinsttError
    from pinstt.files.inputs import read_input

    try:
        data = read_input(path, "artifact")
        metadata = _onnx_props(data)
    except ArtifactError as exc:
        return f"{path}: custody: REFUSED: {exc}", exc
    except Exception as exc:  # noqa: BLE001 - protobuf fails in its own ways
        error = ArtifactError(f"{path}: not a readable ONNX model ({type(exc).__name__})")
        return f"{path}: custody: REFUSED: {error}", error
    try:
        if case is None:
            check_onnx_alone(path, data, metadata)
            return (f"{path}: custody: consistent (its graph is the export of the weights it "
                    "carries), NOT re-derived: the certificate and the tracking verdict above "
                    "are as recorded; pass --case specs/<case>.yaml to re-derive them", None)
        custody = check_onnx(path, data, metadata, case, load_case_and_spec)
    except PinsttError as exc:
        return f"{path}: custody: REFUSED (tampered, or not certified for this case): {exc}", exc
    return (f"{path}: custody: CERTIFIED for {custody.case_path} (re-derived: tube certified, "
            f"tracking {'PROVEN' if custody.tracking_proven else 'NOT proven'}, float32 error "
            f"<= {custody.float32_bound:.3g}; every metadata value matches)", None)


def run(args: argparse.Namespace) -> int:
    """Print a summary (one line per artifact of the chain, the certificate's checks, the ONNX
    signature), or the full record as JSON with ``--json``, and for a verified.onnx its custody
    verdict; exit 2 on an unreadable file, 4 (or 2) for a model that fails custody."""
    rows = chain(args.artifact, named=list(args.inputs))
    verdict, failure = (custody_verdict(args.artifact, args.case)
                        if args.artifact.suffix == ".onnx" else (None, None))
    if args.json:
        if verdict is not None:
            rows[0]["custody"] = {"verdict": verdict, "passed": failure is None}
        print(json.dumps(rows, indent=2, default=str))
        if failure is not None:
            raise failure
        return 0
    listed: set[tuple[str, str]] = set()
    for row in rows:
        pad = "  " * row["depth"]
        if "meta" not in row:  # an input: listed once (the spec and settings feed every stage)
            key = (row["path"], f"{row['sha256']} {row['status']}")
            if key in listed:
                continue
            listed.add(key)
        if "meta" in row:
            m = row["meta"]
            print(f"{pad}{row['path']}: {m.get('kind')} v{m.get('format_version')} "
                  f"(pinstt {m.get('pinstt_version')}, {m.get('created')}, seed {m.get('seed')})")
            if row["depth"] == 0:  # the artifact asked about: its own record, in short
                extra = {k: v for k, v in m.items() if k not in (
                    "inputs", "kind", "format_version", "pinstt_version", "created", "seed")}
                for k, v in extra.items():
                    print(f"{pad}  {k}: {short(v)}")
        else:
            print(f"{pad}<- {row['input']}: {row['path']} sha256 {row['sha256'][:12]}… "
                  f"({row['status']})")
    shown = set()
    for row in rows:
        path = Path(row["path"])
        if "meta" not in row or str(path) in shown:
            continue
        shown.add(str(path))
        if row["meta"].get("kind") == "certificate":
            print(f"{path}:")
            for line in _certificate_lines(path):
                print(f"  {line}")
        elif path.suffix == ".onnx":
            for line in _onnx_lines(path):
                print(f"{path}: {line}")
    for line in verdicts(rows):
        print(_LONG_FLOAT.sub(lambda m: f"{float(m.group()):.4g}", line))
    print("(pinstt inspect --json prints the full record)")
    if verdict is not None:
        print(verdict)
    if failure is not None:
        raise failure
    return 0
