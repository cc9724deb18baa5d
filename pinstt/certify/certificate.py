"""The certificate as data: built from a verification, read back safely, re-derived and compared.

``certificate.json`` is an editable file, so nothing downstream may trust it: export re-runs
the verification and compares every field of the freshly computed certificate with the file
(:func:`differences`, generic over whatever :func:`build_certificate` produces, so a new check
or section is compared without touching this module), and refuses on any difference.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.case.config import CaseConfig
from pinstt.certify.bounds import net_params
from pinstt.certify.checks import _finite
from pinstt.certify.labels import table as label_table
from pinstt.certify.params import Network
from pinstt.certify.verify import Verification
from pinstt.errors import ArtifactError
from pinstt.files.artifacts import check_meta
from pinstt.files.inputs import read_input, strip_bom
from pinstt.stl import ir


#: Relative / absolute tolerance for numbers of a re-derived certificate (the verification is
#: deterministic; this only absorbs last-bit differences of a BLAS on another machine).
REL_TOL = 1e-9
ABS_TOL = 1e-12
#: Largest certificate file read (a real one is a few kB).
MAX_BYTES = 16 << 20


def weights_sha256(net: Network) -> str:
    """sha256 of the network's weights as float64 (architecture included): what was certified."""
    p = net_params(net)
    digest = hashlib.sha256()
    head = {"dim": p.dim, "t_final": repr(p.t_final), "activation": p.activation,
            "r_floor": repr(p.r_floor), "r_scale": repr(p.r_scale),
            "shapes": [list(w.shape) for w, _ in p.hidden]}
    digest.update(json.dumps(head, sort_keys=True).encode())
    for a in [x for w, b in p.hidden for x in (w, b)] + [p.head_w, p.head_b, p.c_offset,
                                                         p.c_scale]:
        digest.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    return digest.hexdigest()


def tracking_verdict(v: Verification) -> dict:
    """The tracking part in a few fields: proven or not, by how much, the proven abar_r."""
    failed = v.failed("tracking")
    return {"proven": v.tracking_proven, **v.tracking,
            "failed": [{"name": c.name, "margin": _finite(c.margin)} for c in failed]}


def build_certificate(result: Verification, spec: ir.Spec, case: CaseConfig, meta: dict[str, Any],
                      tube_sha256: str, net: Network) -> dict[str, Any]:
    """The certificate JSON of a verification (what ``pinstt verify`` writes)."""
    return {
        "meta": meta,
        "passed": result.passed,
        "tube_sha256": tube_sha256,
        "weights_sha256": weights_sha256(net),
        "tolerance": result.tolerance,
        "grid_spacing": result.grid_spacing,
        "inflation": result.inflation,
        "horizon": spec.horizon,
        "L_c": float(case.tube["L_c"]),
        "L_r": float(case.tube["L_r"]),
        "checks": [c.as_json() for c in result.checks],
        "tube": {"passed": result.passed,
                 "checks": [c.name for c in result.checks if c.part == "tube"]},
        "tracking": tracking_verdict(result),
        "paper_condition": result.paper_condition,
        "labels": label_table(),
    }


def load_certificate(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a certificate file; any unreadable, non-JSON or non-certificate file is refused."""
    path = Path(path)
    data = read_input(path, "certificate", limit=MAX_BYTES,
                      missing="; run 'pinstt verify' first")
    try:
        data = json.loads(strip_bom(data.decode("utf-8")))
    except UnicodeDecodeError:
        raise ArtifactError(f"{path}: not a certificate (binary data, not UTF-8 JSON); pass the "
                            "certificate.json written by 'pinstt verify'") from None
    except (json.JSONDecodeError, RecursionError, ValueError) as exc:
        where = f":{exc.lineno}" if isinstance(exc, json.JSONDecodeError) else ""
        raise ArtifactError(f"{path}{where}: not a certificate (not valid JSON); pass the "
                            "certificate.json written by 'pinstt verify'") from None
    if not isinstance(data, dict):
        raise ArtifactError(f"{path}: not a certificate (a JSON {type(data).__name__}, expected "
                            "an object)")
    check_meta(data.get("meta"), "certificate", path)
    meta_inputs = data["meta"].get("inputs")
    if not isinstance(meta_inputs, dict) or not all(
            isinstance(v, dict) and isinstance(v.get("sha256"), str) and isinstance(v.get("path"), str)
            for v in meta_inputs.values()):
        raise ArtifactError(f"{path}: malformed provenance (meta.inputs); rerun 'pinstt verify'")
    return data


def _show(x: Any) -> str:
    """A short rendering of a value for a message."""
    text = json.dumps(x, default=str) if not isinstance(x, float) else repr(x)
    return text if len(text) <= 80 else text[:77] + "..."


def _same_number(a: Any, b: Any) -> bool:
    """Whether two JSON numbers agree (NaN never does)."""
    a, b = float(a), float(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return math.isclose(a, b, rel_tol=REL_TOL, abs_tol=ABS_TOL)


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def differences(fresh: Any, stored: Any, where: str = "") -> list[str]:
    """Every field where ``stored`` differs from ``fresh``: 'field: file has X, re-derived Y'."""
    name = where or "(top level)"
    if isinstance(fresh, dict):
        if not isinstance(stored, dict):
            return [f"{name}: the file has {_show(stored)}, re-derived an object"]
        out: list[str] = []
        for key, value in fresh.items():
            sub = f"{where}.{key}" if where else str(key)
            if key not in stored:
                out.append(f"{sub}: missing in the file, re-derived {_show(value)}")
            else:
                out.extend(differences(value, stored[key], sub))
        for key in stored:
            if key not in fresh:
                sub = f"{where}.{key}" if where else str(key)
                out.append(f"{sub}: the file has {_show(stored[key])}, which the re-derivation "
                           "does not produce")
        return out
    if isinstance(fresh, list):
        if not isinstance(stored, list):
            return [f"{name}: the file has {_show(stored)}, re-derived a list"]
        if len(stored) != len(fresh):
            return [f"{name}: the file lists {len(stored)} entries, re-derived {len(fresh)}"]
        out = []
        for i, (f, s) in enumerate(zip(fresh, stored)):
            label = f.get("name") if isinstance(f, dict) and isinstance(f.get("name"), str) else i
            out.extend(differences(f, s, f"{where}[{label}]"))
        return out
    if _is_number(fresh) and _is_number(stored):
        ok = _same_number(fresh, stored)
    else:
        ok = type(fresh) is type(stored) and fresh == stored
    return [] if ok else [f"{name}: the file has {_show(stored)}, re-derived {_show(fresh)}"]
