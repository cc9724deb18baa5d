"""Fuzzing every input reader: byte-level mutations of valid files, random bytes, and random
archives and JSON documents. The only exception a reader may raise is a PinsttError (a clean
message); anything else is a finding. Bounded: a few hundred examples per reader."""

from __future__ import annotations

import io
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from pinstt.errors import PinsttError
from pinstt.files.artifacts import make_meta
from pinstt.files.inputs import reading

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "quadrotor.stl"
CASE = ROOT / "specs" / "quadrotor.yaml"
#: examples per reader: bounded for CI (about a minute in all); PINSTT_FUZZ_EXAMPLES runs longer
EXAMPLES = int(os.environ.get("PINSTT_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

pytestmark = pytest.mark.slow


def _arch(dim: int = 3, width: int = 4, depth: int = 1) -> dict:
    return {"dim": dim, "t_final": 2.0, "width": width, "depth": depth, "activation": "tanh",
            "r_floor": 0.05, "r_scale": 1.0, "c_offset": [0.0] * dim, "c_scale": [1.0] * dim}


def _net():  # noqa: ANN202 - NetParams
    from pinstt.certify.params import _shapes, params_from_state

    arch = _arch()
    rng = np.random.default_rng(0)
    return params_from_state(arch, {k: rng.normal(size=s) * 0.1
                                    for k, s in _shapes(arch).items()})


def _seeds() -> dict[str, bytes]:
    """One valid file of every kind a stage reads, made in memory (no training)."""
    from pinstt.certify.export import _graph
    from pinstt.sim.mcap_log import McapLog
    from pinstt.tube.store import save_tube

    out: dict[str, bytes] = {"spec": SPEC.read_bytes(), "case": CASE.read_bytes()}
    with tempfile.TemporaryDirectory() as folder:
        d = Path(folder)
        meta = make_meta("tube", {"spec": SPEC, "case": CASE}, seed=1)
        save_tube(d / "tube.npz", _net(), meta)
        out["tube"] = (d / "tube.npz").read_bytes()
        buffer = io.BytesIO()
        np.savez(buffer, t=np.linspace(0, 2, 41), theta=np.zeros((4, 2)), lam=np.ones(4),
                 scalars=np.array([0.05, 0.1, 0.025]),
                 meta=np.array(json.dumps(make_meta("collocation", {"spec": SPEC}))))
        out["collocation"] = buffer.getvalue()
        buffer = io.BytesIO()
        np.savez(buffer, knot_times=np.zeros(2), knots=np.zeros((2, 3)), t=np.linspace(0, 1, 5),
                 x=np.zeros((5, 3)), v=np.zeros((5, 3)), robustness=np.array(0.1),
                 meta=np.array(json.dumps(make_meta("plan", {"spec": SPEC}))))
        out["plan"] = buffer.getvalue()
        out["certificate"] = json.dumps({"meta": make_meta("certificate", {"spec": SPEC}),
                                         "passed": True, "tracking": {"proven": False,
                                                                      "failed": []}}).encode()
        out["onnx"] = _graph(_net()).SerializeToString()
        with McapLog(d / "log.mcap", metadata={**make_meta("log", {}), "signal_dim": 3,
                                               "agents": 1, "regions": []}) as log:
            for k in range(3):
                log.write("/state", k * 0.1, {"t": k * 0.1, "x": [[0.0] * 3], "v": [[0.0] * 3]})
                log.write("/control", k * 0.1, {"t": k * 0.1, "u": [[0.0] * 3]})
                log.write("/funnel", k * 0.1, {"t": k * 0.1, "e_v": [[0.0] * 3],
                                               "gamma": [1.0] * 3})
                log.write("/tube", k * 0.1, {"t": k * 0.1, "c": [0.0] * 3, "agent_r": [0.1]})
                log.write("/margin", k * 0.1, {"t": k * 0.1, "min": 0.1})
        out["log"] = (d / "log.mcap").read_bytes()
    out["csv"] = b"t,x,y,z\n" + b"".join(b"%g,1,2,3\n" % (k * 0.5) for k in range(41))
    buffer = io.BytesIO()
    np.savez(buffer, t=np.arange(41) * 0.5, x=np.ones((41, 3)))
    out["trajectory"] = buffer.getvalue()
    return out


SEEDS = _seeds()


@st.composite
def mutated(draw: st.DrawFn, seed: bytes) -> bytes:
    """``seed`` with a few byte-level edits: overwrite, insert, delete, truncate."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["set", "insert", "delete", "truncate"]))
        at = draw(st.integers(0, max(0, len(data) - 1)))
        chunk = draw(st.binary(min_size=1, max_size=8))
        if op == "set":
            data[at:at + len(chunk)] = chunk
        elif op == "insert":
            data[at:at] = chunk
        elif op == "delete":
            del data[at:at + len(chunk)]
        else:
            del data[at:]
    return bytes(data)


def inputs_for(kind: str) -> st.SearchStrategy[bytes]:
    """Mutations of the valid seed, and plain random bytes."""
    return st.one_of(mutated(SEEDS[kind]), st.binary(max_size=512))


def _clean(read: Callable[[Path], object], data: bytes, name: str) -> None:
    """Write ``data`` to ``name`` in a fresh folder and read it: only a PinsttError may come."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        path.write_bytes(data)
        try:
            with reading():
                read(path)
        except PinsttError as exc:
            assert str(exc).strip(), "an empty message"
            assert "Traceback" not in str(exc)


def _spec(path: Path) -> None:
    from pinstt.stl import parse_file

    parse_file(path)


def _case(path: Path) -> None:
    from pinstt.pipeline.preflight import load_case_and_spec

    text = path.read_bytes().replace(b"spec: quadrotor.stl", f"spec: {SPEC}".encode())
    path.write_bytes(text)
    load_case_and_spec(path)


def _tube(path: Path) -> None:
    from pinstt.tube.store import load_tube

    load_tube(path)


def _collocation(path: Path) -> None:
    from pinstt.certify.collocation import read_collocation

    read_collocation(path)


def _plan(path: Path) -> None:
    from pinstt.plan.store import plan_found, read_plan

    plan_found(path)
    read_plan(path)


def _certificate(path: Path) -> None:
    from pinstt.certify.certificate import load_certificate

    load_certificate(path)


def _onnx(path: Path) -> None:
    from pinstt.deploy.model import TubeModel

    model = TubeModel(path, uncertified=True)
    model.evaluate(np.array([0.0, 0.5]))


def _log(path: Path) -> None:
    from pinstt.sim.plot import RunLog

    RunLog(path)


def _inspect(path: Path) -> None:
    from pinstt.commands.inspect import chain, verdicts

    verdicts(chain(path, named=[path.parent]))


def _trajectory(path: Path) -> None:
    from pinstt.commands.robustness import load_trajectory
    from pinstt.stl import parse_file

    load_trajectory(path, parse_file(SPEC).layout)


READERS: dict[str, tuple[Callable[[Path], None], str]] = {
    "spec": (_spec, "task.stl"), "case": (_case, "case.yaml"), "tube": (_tube, "tube.npz"),
    "collocation": (_collocation, "collocation.npz"), "plan": (_plan, "plan.npz"),
    "certificate": (_certificate, "certificate.json"), "onnx": (_onnx, "verified.onnx"),
    "log": (_log, "run.mcap"), "csv": (_trajectory, "run.csv"),
    "trajectory": (_trajectory, "run.npz"),
}


@pytest.mark.parametrize("kind", sorted(READERS))
def test_seeds_are_read(kind: str) -> None:
    """The unmutated seed of each reader is valid (so mutations start from a real file)."""
    read, name = READERS[kind]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        path.write_bytes(SEEDS[kind])
        with reading():
            read(path)


@pytest.mark.parametrize("kind", sorted(READERS))
def test_byte_mutations_give_clean_errors(kind: str) -> None:
    read, name = READERS[kind]

    @FUZZ
    @given(inputs_for(kind))
    def check(data: bytes) -> None:
        _clean(read, data, name)

    check()


@pytest.mark.parametrize("suffix", [".npz", ".json", ".onnx", ".mcap"])
def test_inspect_gives_clean_errors(suffix: str) -> None:
    seed = {".npz": "tube", ".json": "certificate", ".onnx": "onnx", ".mcap": "log"}[suffix]

    @FUZZ
    @given(st.one_of(mutated(SEEDS[seed]), st.binary(max_size=256)))
    def check(data: bytes) -> None:
        _clean(_inspect, data, f"artifact{suffix}")

    check()


JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=4)
                    | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)
META_KEYS = st.sampled_from(["kind", "format_version", "inputs", "pinstt_version", "seed"])


@st.composite
def meta_documents(draw: st.DrawFn, kind: str) -> dict:
    """A provenance record of ``kind`` with some fields replaced by arbitrary JSON."""
    meta = make_meta(kind, {}) if draw(st.booleans()) else {}
    meta.update(draw(st.dictionaries(META_KEYS, JSON, max_size=3)))
    if draw(st.booleans()):
        meta["inputs"] = draw(st.dictionaries(st.sampled_from(["spec", "case", "tube"]),
                                              st.fixed_dictionaries({"path": JSON,
                                                                     "sha256": JSON}),
                                              max_size=2))
    return meta


ARRAYS = hnp.arrays(dtype=st.one_of(hnp.floating_dtypes(), hnp.integer_dtypes(),
                                    hnp.boolean_dtypes(), hnp.complex_number_dtypes(),
                                    hnp.unicode_string_dtypes(max_len=4)),
                    shape=hnp.array_shapes(min_dims=0, max_dims=3, max_side=5))


@st.composite
def archives(draw: st.DrawFn, kind: str, names: list[str]) -> bytes:
    """An NPZ archive of arbitrary arrays under the names a reader looks for, with a meta
    record that is valid or nearly so."""
    arrays = {name: draw(ARRAYS) for name in draw(st.lists(st.sampled_from(names),
                                                           unique=True, max_size=len(names)))}
    if draw(st.booleans()):
        arrays["meta"] = np.array(json.dumps(draw(meta_documents(kind))))
    if kind == "tube" and draw(st.booleans()):
        arch = {**_arch(), **draw(st.dictionaries(st.sampled_from(sorted(_arch())), JSON,
                                                  max_size=2))}
        arrays["architecture"] = np.array(json.dumps(arch))
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


STRUCTURED: dict[str, tuple[str, list[str]]] = {
    "tube": ("tube", ["w/head.weight", "w/head.bias", "w/c_offset", "w/c_scale",
                      "w/hidden.0.weight", "w/hidden.0.bias"]),
    "collocation": ("collocation", ["t", "theta", "lam", "scalars"]),
    "plan": ("plan", ["knot_times", "knots", "t", "x", "v", "robustness", "found", "reason"]),
    "trajectory": ("collocation", ["t", "x"]),
}


@pytest.mark.parametrize("kind", sorted(STRUCTURED))
def test_random_archives_give_clean_errors(kind: str) -> None:
    meta_kind, names = STRUCTURED[kind]
    read, name = READERS[kind]

    @FUZZ
    @given(archives(meta_kind, names))
    def check(data: bytes) -> None:
        _clean(read, data, name)

    check()


def test_random_certificates_give_clean_errors() -> None:
    @FUZZ
    @given(st.fixed_dictionaries({"meta": meta_documents("certificate")},
                                 optional={"passed": JSON, "tracking": JSON, "checks": JSON}))
    def check(document: dict) -> None:
        data = json.dumps(document).encode()
        _clean(_certificate, data, "certificate.json")
        _clean(_inspect, data, "certificate.json")

    check()
