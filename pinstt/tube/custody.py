"""Chain of custody of the guarantee: re-derive a certificate, and re-check a deployed ONNX tube.

Every file (certificate.json, the ONNX metadata) is editable and a hash proves nothing when
the tamperer can recompute it, so pinstt never *trusts* a recorded verdict; it re-derives it
(design: docs/custody.md):

* export re-runs the verification of the tube against the current spec and settings and
  compares every field with the certificate file (:func:`rederive`);
* the ONNX file carries the certified float64 weights (metadata ``pinstt_tube_float64``);
  whoever loads it for a case rebuilds the graph from those weights (it must equal the file's
  graph byte for byte, so the float32 weights the robot runs are the rounding of them), and
  re-runs the verification and the float32 error bound for the case (:func:`check_onnx`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pinstt.artifacts import input_hash, sha256_file
from pinstt.commands.common import check_upstream, load_case_and_spec
from pinstt.config import CaseConfig
from pinstt.errors import ArtifactError, CertificateError
from pinstt.stl import ir
from pinstt.tube.params import (NetParams, architecture, net_params, params_from_state,
                                state_arrays)

if TYPE_CHECKING:
    from pinstt.tube.network import TubeNet

#: ONNX metadata keys written by export and checked on load.
WEIGHTS_KEY = "pinstt_tube_float64"
KEYS = ("spec_sha256", "case_sha256", "certificate_sha256", "weights_sha256", "certified")


def embed_weights(net: "TubeNet | NetParams") -> str:
    """The network's architecture and exact weights as JSON (floats round-trip exactly)."""
    p = net_params(net)
    state = {k: {"dtype": "float64", "shape": list(v.shape), "values": v.reshape(-1).tolist()}
             for k, v in state_arrays(p).items()}
    return json.dumps({"architecture": architecture(p), "state_dict": state})


def net_from_embedded(text: str, where: str) -> NetParams:
    """Rebuild the certified weights from :func:`embed_weights` output; refuse anything else."""
    try:
        data = json.loads(text)
        state = {}
        for key, entry in data["state_dict"].items():
            values = np.asarray(entry["values"], dtype=np.float64)
            if {"float32": True, "float64": False}[entry["dtype"]]:  # older exports kept it
                values = values.astype(np.float32).astype(np.float64)
            state[key] = values.reshape(entry["shape"])
        return params_from_state(data["architecture"], state)
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, RuntimeError,
            AttributeError) as exc:
        raise ArtifactError(f"{where}: the embedded certified weights ({WEIGHTS_KEY}) are "
                            f"unreadable ({type(exc).__name__}); re-export it with "
                            "'pinstt export'") from None


@dataclass(frozen=True)
class Rederived:
    """A freshly computed certificate and what it needs downstream."""

    certificate: dict[str, Any]
    passed: bool
    failed: list[str]


def rederive(net: "TubeNet | NetParams", spec: ir.Spec, case: CaseConfig, meta: dict[str, Any],
             tube_sha256: str) -> Rederived:
    """Run the verification again and build its certificate dict (JSON-normalised)."""
    from pinstt.tube.certificate import build_certificate
    from pinstt.tube.verify import verify_tube

    result = verify_tube(net, spec, case)
    cert = build_certificate(result, spec, case, meta, tube_sha256, net)
    cert = json.loads(json.dumps(cert))  # the file went through the same encoding
    failed = [f"{c.name} (margin {c.margin:+.4g})" for c in result.failed()]
    return Rederived(cert, result.passed, failed)


def graph_bytes(model: Any) -> bytes:
    """The serialized ONNX model without its metadata and producer version (what computes the
    tube: a model exported by another pinstt version that reads the same formats still
    compares equal; the onnx format version in the metadata guards the layout)."""
    import onnx

    copy = onnx.ModelProto()
    copy.CopyFrom(model)
    del copy.metadata_props[:]
    copy.producer_version = ""
    return copy.SerializeToString()


@dataclass(frozen=True)
class Custody:
    """Outcome of :func:`check_onnx`: the case the ONNX tube is certified for, and the bound."""

    case_path: Path
    float32_bound: float
    #: the re-derived certificate's tracking verdict (never read from the metadata)
    tracking_proven: bool = False
    #: the certified float64 network (what the guarantees are about)
    net: NetParams | None = None
    #: the re-derived certificate's tracking part
    tracking: dict[str, Any] | None = None


def check_onnx(path: Path, data: bytes, metadata: dict[str, str], case_path: Path) -> Custody:
    """Refuse the ONNX tube ``data`` (read from ``path``) unless it is certified for the case
    settings ``case_path``: re-derived, not read. The caller runs these same bytes."""
    import onnx

    from pinstt.tube.certificate import weights_sha256
    from pinstt.tube.export import _graph
    from pinstt.tube.kernels import measured_bound

    hint = "pass the case (--case / case=) it was exported for, or run it --uncertified"
    missing = [k for k in (WEIGHTS_KEY,) + KEYS if k not in metadata]
    if missing:
        raise CertificateError(f"{path}: not a certified pinstt tube (metadata lacks "
                               f"{', '.join(missing)}); export it with 'pinstt export', or {hint}")
    if metadata["certified"] != "true":
        raise CertificateError(f"{path}: its metadata says certified={metadata['certified']!r}; "
                               f"{hint}")
    case, spec = load_case_and_spec(case_path)
    for key, file in (("spec_sha256", case.spec_path), ("case_sha256", case.path)):
        if metadata[key] != sha256_file(file):
            raise CertificateError(f"{path}: was certified for a different {key[:4]} file than "
                                   f"{file} (sha256 differs: edited since export, or another "
                                   "case); re-run verify and export for it")
    net = net_from_embedded(metadata[WEIGHTS_KEY], str(path))
    if weights_sha256(net) != metadata["weights_sha256"]:
        raise CertificateError(f"{path}: the embedded weights do not match weights_sha256 in its "
                               "metadata; the file was edited")
    try:
        model = onnx.load_model_from_string(data)
    except Exception as exc:  # protobuf raises DecodeError and others
        raise ArtifactError(f"{path}: not a readable ONNX model ({type(exc).__name__})") from None
    from pinstt.tube.sanity import check_network

    check_network(net, spec, str(path))
    if graph_bytes(model) != graph_bytes(_graph(net)):
        raise CertificateError(f"{path}: its graph (float32 weights) is not the export of the "
                               "certified weights it carries; the file was edited")
    fresh = rederive(net, spec, case, {}, "")
    if not fresh.passed:
        raise CertificateError(f"{path}: the tube it carries is NOT certified for {case_path} "
                               f"(re-derived: failed {', '.join(fresh.failed)})")
    tol = float(fresh.certificate["tolerance"])
    cells = float32_cells(spec.horizon, float(fresh.certificate["grid_spacing"]))
    bound, _ = measured_bound(net, cells)
    if not bound.worst <= tol:
        raise CertificateError(f"{path}: the float32 error bound {bound.worst:.3g} exceeds the "
                               f"tolerance {tol:.3g} of {case_path} by {bound.worst - tol:.3g}")
    tracking = fresh.certificate.get("tracking") or {}
    return Custody(case_path, bound.worst, bool(tracking.get("proven")), net, tracking)


def float32_cells(horizon: float, grid_spacing: float) -> int:
    """Cells for the float32 bound: two per verification grid cell, at least 256."""
    return int(max(256, min(2_000_000, 2 * np.ceil(horizon / grid_spacing))))


def check_certificate_inputs(cert: dict[str, Any], cert_path: Path, tube_meta: dict[str, Any],
                             tube_path: Path, inputs: dict[str, Path]) -> None:
    """Refuse when the spec or settings changed since verification (naming the file)."""
    check_upstream(cert["meta"], cert_path, inputs)
    check_upstream(tube_meta, tube_path, inputs)
    for name in inputs:
        if input_hash(cert["meta"], name) is None:
            raise ArtifactError(f"{cert_path}: records no {name} input; rerun 'pinstt verify'")
