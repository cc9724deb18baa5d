"""Load a verified tube (``verified.onnx``) and evaluate it with onnxruntime.

This is what the controller and simulator use at run time: it needs neither torch nor the
training code, only the ONNX file and its metadata.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.errors import ArtifactError, CertificateError
from pinstt.files.artifacts import check_meta

OUTPUT_NAMES = ("c", "r", "dc", "dr")
#: Metadata key that holds the JSON provenance record (``make_meta("onnx", ...)``), if any.
META_KEY = "pinstt_meta"


class TubeModel:
    """A tube ``t -> (c, r, dc/dt, dr/dt)`` read from an ONNX file.

    Parameters
    ----------
    path : the ``.onnx`` file (input ``t`` (N,), outputs ``c`` (N, dim), ``r`` (N,),
        ``dc`` (N, dim), ``dr`` (N,)).
    threads : onnxruntime intra-op threads (1 keeps single-call latency low and predictable).
    case : the case settings (``specs/<case>.yaml``) the tube must be certified for (required
        unless ``uncertified``: a path recorded in the model is never opened). The tube is
        refused unless its certification is re-derived for them
        (:func:`pinstt.certify.custody.check_onnx`; docs/custody.md). The file is read once: the
        session runs the very bytes the check accepted.
    uncertified : skip that check (``certified`` is then False; label what you make with it).

    Attributes
    ----------
    metadata : the model's ``metadata_props`` as a dict of strings. When ``certified``, every
        value that follows from the tube and the case (``horizon``, ``tolerance``, ``L_c``,
        ``L_r``, ``signal_names``, ``tracking``, ``float32_error_bound``, the hashes ...) was
        re-derived and found equal, and is the re-derived one; the provenance keys
        (``pinstt_meta``, ``case_path``, ``tube_sha256``, ``certificate_sha256``, versions) are
        as recorded at export: consistent with each other, not proven. Uncertified: nothing is
        checked.
    meta : the parsed provenance record if the model carries one (checked to be an ``onnx``
        artifact of a known format version), else None; recorded, not proven.
    dim, t_final, signal_names : from the metadata keys ``dim``, ``t_final`` and
        ``signal_names`` (comma-separated; re-derived when ``certified``); ``dim`` falls back
        to the output shape, the others to None.
    """

    def __init__(self, path: str | os.PathLike[str], *, threads: int = 1,
                 case: str | os.PathLike[str] | None = None, uncertified: bool = False) -> None:
        from pinstt.files.inputs import reading

        with reading():  # the case and spec hashed as read, once
            self._load(Path(path), threads, case, uncertified)

    def _load(self, path: Path, threads: int, case: str | os.PathLike[str] | None,
              uncertified: bool) -> None:
        """Read the file once; build the session and run the custody check on those bytes."""
        from pinstt.files.inputs import ARTIFACT_LIMIT, read_input
        from pinstt.util.imports import import_held

        ort = import_held("onnxruntime")
        if not uncertified:
            import_held("onnx")  # the custody check's, imported here with the signals held

        self.path = path
        if case is None and not uncertified:  # never open a path the model's metadata names
            raise CertificateError(f"{self.path}: give the case settings it must be certified "
                                   "for (case=... / --case), or load it uncertified")
        data = read_input(self.path, "tube model", limit=ARTIFACT_LIMIT,
                          missing="; export one with 'pinstt export'")
        from pinstt.certify.kernels import session_options

        opts = session_options(threads)
        try:
            self._session = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises several private exception types
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ArtifactError(f"{self.path}: not a loadable ONNX model ({reason[:200]})") from None

        inputs = self._session.get_inputs()
        if len(inputs) != 1 or inputs[0].type != "tensor(float)":
            got = [(i.name, i.type) for i in inputs]
            raise ArtifactError(f"{self.path}: expected one float input t, got {got}; "
                                "not a pinstt tube model")
        self._input = inputs[0].name
        outputs = {o.name: o for o in self._session.get_outputs()}
        missing = [n for n in OUTPUT_NAMES if n not in outputs]
        if missing:
            raise ArtifactError(f"{self.path}: model lacks the outputs {missing} "
                                f"(has {sorted(outputs)}); not a pinstt tube model")

        self.metadata: dict[str, str] = dict(self._session.get_modelmeta().custom_metadata_map)
        self.meta: dict[str, Any] | None = None
        if META_KEY in self.metadata:
            try:
                record = json.loads(self.metadata[META_KEY])
            except json.JSONDecodeError as exc:
                raise ArtifactError(f"{self.path}: metadata {META_KEY} is not valid JSON "
                                    f"({exc.msg})") from None
            self.meta = check_meta(record, "onnx", self.path)

        #: whether the tube was re-derived as certified for the case (False with uncertified)
        self.certified = False
        self.float32_bound: float | None = None
        #: the re-derived tracking verdict (False when unchecked)
        self.tracking_proven = False
        #: the certified float64 network and the re-derived tracking part (None unchecked)
        self.certified_net: Any = None
        self.tracking: dict[str, Any] | None = None
        if not uncertified:
            from pinstt.certify.custody import check_onnx
            from pinstt.pipeline.preflight import load_case_and_spec

            custody = check_onnx(self.path, data, self.metadata, Path(case), load_case_and_spec)
            self.certified, self.float32_bound = True, custody.float32_bound
            self.tracking_proven = custody.tracking_proven
            self.certified_net, self.tracking = custody.net, custody.tracking
            # every value read below is the re-derived one (check_onnx compared them all)
            self.metadata.update(custody.derived or {})

        shape = outputs["c"].shape
        static_dim = shape[1] if len(shape) == 2 and isinstance(shape[1], int) else None
        self.dim: int = self._int_meta("dim", static_dim)
        if static_dim is not None and self.dim != static_dim:
            raise ArtifactError(f"{self.path}: metadata dim={self.dim} but output c has "
                                f"{static_dim} columns")
        self.t_final: float | None = self._float_meta("t_final")
        names = self.metadata.get("signal_names")
        self.signal_names: tuple[str, ...] | None = (
            tuple(n.strip() for n in names.split(",")) if names else None)
        if self.signal_names is not None and len(self.signal_names) != self.dim:
            raise ArtifactError(f"{self.path}: {len(self.signal_names)} signal_names for a "
                                f"{self.dim}-dimensional tube")

    def _int_meta(self, key: str, fallback: int | None) -> int:
        """Integer metadata value, else ``fallback``, else the width of ``c`` at t = 0."""
        if key in self.metadata:
            try:
                value = int(self.metadata[key])
            except ValueError:
                raise ArtifactError(f"{self.path}: metadata {key}={self.metadata[key]!r} "
                                    "is not an integer") from None
            if value < 1:
                raise ArtifactError(f"{self.path}: metadata {key}={value} must be >= 1")
            return value
        if fallback is not None:
            return fallback
        c = self._session.run(["c"], {self._input: np.zeros(1, dtype=np.float32)})[0]
        if c.ndim != 2:
            raise ArtifactError(f"{self.path}: output c has shape {c.shape}, expected (N, dim)")
        return int(c.shape[1])

    def _float_meta(self, key: str) -> float | None:
        """Finite float metadata value, or None when absent."""
        if key not in self.metadata:
            return None
        try:
            value = float(self.metadata[key])
        except ValueError:
            raise ArtifactError(f"{self.path}: metadata {key}={self.metadata[key]!r} "
                                "is not a number") from None
        if not math.isfinite(value):
            raise ArtifactError(f"{self.path}: metadata {key}={value} is not finite")
        return value

    def evaluate(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                       np.ndarray, np.ndarray]:
        """Evaluate the tube at ``t`` (scalar or array of any shape S).

        Returns
        -------
        c : S + (dim,); r : S; dc : S + (dim,); dr : S — all float64 (computed in float32).
        """
        times = np.asarray(t, dtype=np.float64)
        shape = times.shape
        flat = times.reshape(-1)
        if not np.all(np.isfinite(flat)):
            raise ValueError("tube times must be finite")
        if flat.size == 0:
            empty = np.zeros(shape + (self.dim,))
            return empty, np.zeros(shape), empty.copy(), np.zeros(shape)
        c, r, dc, dr = self._session.run(list(OUTPUT_NAMES), {self._input: flat.astype(np.float32)})
        n = flat.size
        if c.shape != (n, self.dim) or dc.shape != (n, self.dim) or r.shape != (n,) \
                or dr.shape != (n,):
            raise ArtifactError(f"{self.path}: outputs have shapes {c.shape}, {r.shape}, "
                                f"{dc.shape}, {dr.shape} for {n} times; expected (N, {self.dim}) "
                                "and (N,)")
        return (c.astype(np.float64).reshape(shape + (self.dim,)),
                r.astype(np.float64).reshape(shape),
                dc.astype(np.float64).reshape(shape + (self.dim,)),
                dr.astype(np.float64).reshape(shape))

    __call__ = evaluate

    def evaluate_float64(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """The certified float64 network at t (N,): (c, r, dc, dr), what the proofs are about."""
        if self.certified_net is None:
            raise ArtifactError(f"{self.path}: no certified network (loaded --uncertified)")
        from pinstt.certify.bounds import evaluate

        return evaluate(self.certified_net, np.asarray(t, dtype=np.float64))

    def __repr__(self) -> str:
        """Short description: file, dimension, horizon."""
        return f"TubeModel({str(self.path)!r}, dim={self.dim}, t_final={self.t_final})"
