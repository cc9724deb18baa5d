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
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.case.config import CaseConfig
from pinstt.certify.params import (NetParams, Network, architecture, net_params,
                                   params_from_state, state_arrays)
from pinstt.errors import ArtifactError, CertificateError
from pinstt.files.artifacts import check_upstream, input_hash, sha256_file
from pinstt.stl import ir


#: ONNX metadata keys written by export and checked on load.
WEIGHTS_KEY = "pinstt_tube_float64"
KEYS = ("spec_sha256", "case_sha256", "certificate_sha256", "weights_sha256", "certified")
#: metadata a loader re-derives for the case (each must equal its re-derived value)
DERIVED_KEYS = ("certified", "spec_sha256", "case_sha256", "weights_sha256", WEIGHTS_KEY,
                "dim", "t_final", "horizon", "tolerance", "L_c", "L_r", "signal_names",
                "tracking", "tube_passed", "tracking_passed", "float32_error_bound")
#: metadata no re-derivation can check (where, when and from which files it was made): only
#: checked to agree with each other and with the re-derived hashes; reported as recorded
PROVENANCE_KEYS = ("pinstt_meta", "case_path", "certificate_sha256", "tube_sha256",
                   "format_version", "pinstt_version")
#: numbers in metadata strings (compared within 1e-9 relative, as export compares certificates)
_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?inf|nan")


def tracking_metadata(cert: dict[str, Any]) -> str:
    """The certificate's tracking verdict in one plain line for the ONNX metadata."""
    from pinstt.certify.tracking import start_set_line

    tr = cert.get("tracking") or {}
    if tr.get("proven"):
        return (f"proven ({tr.get('law')} law, dt {tr.get('dt')} s, wbar {tr.get('w_bar')}, "
                f"mass ratio {tr.get('mass_ratio')}, |dv_r/dt| <= {tr.get('a_r_bar_proven')}); "
                f"{start_set_line(tr.get('start_set'))}")
    short = "; ".join(f"{f['name']} short by {-float(f['margin']):.4g}"
                      for f in tr.get("failed", []) if isinstance(f.get("margin"), (int, float)))
    return f"NOT proven ({tr.get('reason') or short or 'no tracking part'})"


def derived_metadata(net: Network, spec: ir.Spec, case: CaseConfig,
                     cert: dict[str, Any]) -> dict[str, str]:
    """Every ONNX metadata value that follows from the network, the case and a certificate
    re-derived for them: what export writes and what a loader re-derives and compares
    (``float32_error_bound`` is added by export once it is proven)."""
    p = net_params(net)
    out = {
        "certified": "true",
        "spec_sha256": sha256_file(case.spec_path),
        "case_sha256": sha256_file(case.path),
        "weights_sha256": str(cert["weights_sha256"]),
        WEIGHTS_KEY: embed_weights(p),
        "dim": str(p.dim), "t_final": repr(float(p.t_final)),
        "L_c": repr(cert["L_c"]), "L_r": repr(cert["L_r"]),
        "horizon": repr(cert["horizon"]),
        "tolerance": repr(cert["tolerance"]),
        "signal_names": ",".join(spec.layout.names()),
        "tracking": tracking_metadata(cert),
    }
    for part in ("tube", "tracking"):  # the certificate's verdict per part, when it has parts
        if isinstance(cert.get(part), dict) and "passed" in cert[part]:
            out[f"{part}_passed"] = json.dumps(cert[part]["passed"])
    return out


def _same_text(recorded: str, derived: str) -> bool:
    """Whether two metadata strings agree: equal text outside numbers, numbers within 1e-9."""
    a, b = _NUMBER.split(recorded), _NUMBER.split(derived)
    if a != b:
        return False
    x, y = _NUMBER.findall(recorded), _NUMBER.findall(derived)
    return len(x) == len(y) and all(
        u == v or math.isclose(float(u), float(v), rel_tol=1e-9, abs_tol=0.0)
        for u, v in zip(x, y))


def check_metadata(path: Path, metadata: dict[str, str], derived: dict[str, str], *,
                   partial: bool = False) -> None:
    """Refuse metadata that is not what export writes for the re-derived tube: a key pinstt
    does not write, a re-derived value missing or different, or provenance records that
    contradict each other or the re-derived hashes (docs/custody.md). ``partial``: ``derived``
    holds only some of the re-derivable values (the others are not compared)."""
    from pinstt.files.artifacts import FORMAT_VERSIONS

    edited = "the file was edited; re-export it with 'pinstt export'"
    unknown = sorted(k for k in metadata if k not in DERIVED_KEYS + PROVENANCE_KEYS)
    if unknown:
        raise CertificateError(f"{path}: metadata key(s) {', '.join(unknown[:5])} are not "
                               f"written by pinstt export; {edited}")
    for key, value in derived.items():
        if key not in metadata:
            raise CertificateError(f"{path}: metadata lacks {key}; {edited}")
        if key != WEIGHTS_KEY and not _same_text(metadata[key], value):
            raise CertificateError(f"{path}: metadata {key}={metadata[key][:80]!r}, but "
                                   f"re-derived for this case it is {value[:80]!r}; {edited}")
    extra = sorted(k for k in DERIVED_KEYS if k in metadata and k not in derived)
    if extra and not partial:
        raise CertificateError(f"{path}: metadata {', '.join(extra)} not re-derived for this "
                               f"case; {edited}")
    try:
        meta = json.loads(metadata.get("pinstt_meta", ""))
        inputs = meta["inputs"]
        recorded = {"spec_sha256": inputs["spec"]["sha256"],
                    "case_sha256": inputs["case"]["sha256"],
                    "tube_sha256": inputs["tube"]["sha256"],
                    "certificate_sha256": inputs["certificate"]["sha256"],
                    "case_path": inputs["case"]["path"],
                    "format_version": str(meta["format_version"]),
                    "pinstt_version": meta["pinstt_version"]}
    except (ValueError, KeyError, TypeError):
        raise CertificateError(f"{path}: its provenance record (pinstt_meta) is missing or "
                               f"malformed; {edited}") from None
    if recorded["format_version"] != str(FORMAT_VERSIONS["onnx"]):
        raise CertificateError(f"{path}: onnx format version {recorded['format_version'][:20]} "
                               f"is not this pinstt's ({FORMAT_VERSIONS['onnx']}); re-export it")
    for key, value in recorded.items():
        if metadata.get(key) != value:
            raise CertificateError(f"{path}: metadata {key} disagrees with its provenance "
                                   f"record (pinstt_meta); {edited}")


def embed_weights(net: Network) -> str:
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


def rederive(net: Network, spec: ir.Spec, case: CaseConfig, meta: dict[str, Any],
             tube_sha256: str) -> Rederived:
    """Run the verification again and build its certificate dict (JSON-normalised)."""
    from pinstt.certify.certificate import build_certificate
    from pinstt.certify.verify import verify_tube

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
    """Outcome of :func:`check_onnx`: the case the ONNX tube is certified for, the bound, and
    every value a consumer reads, re-derived (never read from the metadata)."""

    case_path: Path
    float32_bound: float
    #: the re-derived certificate's tracking verdict
    tracking_proven: bool = False
    #: the certified float64 network (what the guarantees are about)
    net: NetParams | None = None
    #: the re-derived certificate's tracking part
    tracking: dict[str, Any] | None = None
    #: the metadata values as re-derived for the case (``derived_metadata`` and the bound)
    derived: dict[str, str] | None = None


def claims_certified(path: Path, metadata: dict[str, str], hint: str) -> None:
    """Refuse a model whose metadata does not even claim a certification."""
    missing = [k for k in (WEIGHTS_KEY,) + KEYS if k not in metadata]
    if missing:
        raise CertificateError(f"{path}: not a certified pinstt tube (metadata lacks "
                               f"{', '.join(missing)}); export it with 'pinstt export', or {hint}")
    if metadata["certified"] != "true":
        raise CertificateError(f"{path}: its metadata says certified={metadata['certified']!r}; "
                               f"{hint}")


def embedded_network(path: Path, data: bytes, metadata: dict[str, str],
                     spec: ir.Spec | None) -> NetParams:
    """The certified weights the model ``data`` carries, once they hash to ``weights_sha256``,
    are a sane network (of ``spec``, when given) and its graph is exactly their export."""
    import onnx

    from pinstt.certify.certificate import weights_sha256
    from pinstt.certify.export import _graph
    from pinstt.certify.sanity import check_network

    net = net_from_embedded(metadata[WEIGHTS_KEY], str(path))
    if weights_sha256(net) != metadata["weights_sha256"]:
        raise CertificateError(f"{path}: the embedded weights do not match weights_sha256 in its "
                               "metadata; the file was edited")
    try:
        model = onnx.load_model_from_string(data)
    except Exception as exc:  # protobuf raises DecodeError and others
        raise ArtifactError(f"{path}: not a readable ONNX model ({type(exc).__name__})") from None
    check_network(net, spec, str(path))
    if graph_bytes(model) != graph_bytes(_graph(net)):
        raise CertificateError(f"{path}: its graph (float32 weights) is not the export of the "
                               "certified weights it carries; the file was edited")
    return net


def check_onnx_alone(path: Path, data: bytes, metadata: dict[str, str]) -> NetParams:
    """What can be checked of an ONNX tube without its case: it claims a certification, its
    graph is the export of the weights it carries, and the metadata that follows from those
    weights (dim, t_final, horizon) and its provenance agree. Passing proves nothing about the
    task: only :func:`check_onnx` re-derives the certificate."""
    claims_certified(path, metadata, "re-export it with 'pinstt export'")
    p = net_params(embedded_network(path, data, metadata, None))
    check_metadata(path, metadata, {"certified": "true", "dim": str(p.dim),
                                    "t_final": repr(float(p.t_final)),
                                    "horizon": repr(float(p.t_final))}, partial=True)
    return p


def check_onnx(path: Path, data: bytes, metadata: dict[str, str], case_path: Path,
               load_case: Callable[[Path], tuple[CaseConfig, ir.Spec]]) -> Custody:
    """Refuse the ONNX tube ``data`` (read from ``path``) unless it is certified for the case
    settings ``case_path``: re-derived, not read, every metadata value included. The caller
    runs these same bytes. ``load_case`` reads and checks the case and its spec (the stages'
    own loader, :func:`pinstt.pipeline.preflight.load_case_and_spec`)."""
    from pinstt.certify.float32 import float32_cells
    from pinstt.certify.kernels import measured_bound

    hint = "pass the case (--case / case=) it was exported for, or run it --uncertified"
    claims_certified(path, metadata, hint)
    case, spec = load_case(case_path)
    for key, file in (("spec_sha256", case.spec_path), ("case_sha256", case.path)):
        if metadata[key] != sha256_file(file):
            raise CertificateError(f"{path}: was certified for a different {key[:4]} file than "
                                   f"{file} (sha256 differs: edited since export, or another "
                                   "case); re-run verify and export for it")
    net = embedded_network(path, data, metadata, spec)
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
    derived = {**derived_metadata(net, spec, case, fresh.certificate),
               "float32_error_bound": repr(bound.worst)}
    check_metadata(path, metadata, derived)
    tracking = fresh.certificate.get("tracking") or {}
    return Custody(case_path, bound.worst, bool(tracking.get("proven")), net, tracking,
                   derived)


def check_certificate_inputs(cert: dict[str, Any], cert_path: Path, tube_meta: dict[str, Any],
                             tube_path: Path, inputs: dict[str, Path]) -> None:
    """Refuse when the spec or settings changed since verification (naming the file)."""
    check_upstream(cert["meta"], cert_path, inputs)
    check_upstream(tube_meta, tube_path, inputs)
    for name in inputs:
        if input_hash(cert["meta"], name) is None:
            raise ArtifactError(f"{cert_path}: records no {name} input; rerun 'pinstt verify'")
