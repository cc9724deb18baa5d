"""ONNX export of the tube network and the onnxruntime loader."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
import pytest
import torch

import pinstt
from pinstt.certify.export import export_onnx
from pinstt.deploy.model import TubeModel
from pinstt.errors import ArtifactError, CertificateError
from pinstt.files.artifacts import make_meta
from pinstt.tube.network import TubeNet

torch.set_num_threads(1)

T_FINAL = 12.0


def _net(activation: str = "tanh", depth: int = 2, dim: int = 3) -> TubeNet:
    """A random tube network with non-trivial offsets and scales."""
    torch.manual_seed(42)
    return TubeNet(dim, T_FINAL, 32, depth, activation, r_floor=0.05,
                   c_offset=np.arange(dim) - 1.0, c_scale=np.linspace(3.0, -2.0, dim),
                   r_scale=0.4)


def _reference(net: TubeNet, t: np.ndarray) -> list[np.ndarray]:
    """The float64 torch network at float32-rounded times."""
    ref = TubeNet.from_architecture(net.architecture()).double()
    ref.load_state_dict(net.state_dict())
    with torch.no_grad():
        out = ref(torch.from_numpy(t.astype(np.float32).astype(np.float64)))
    return [x.numpy() for x in out]


@pytest.mark.parametrize("activation", ["tanh", "silu"])
def test_round_trip_matches_torch(tmp_path: Path, activation: str) -> None:
    """onnxruntime reproduces the network within the proven bound for batches of 1, 7 and 1000."""
    net = _net(activation, depth=3)
    path = tmp_path / "verified.onnx"
    check = export_onnx(net, path, {"signal_names": "x,y,z"}, np.linspace(0, T_FINAL, 50), 1e-3)
    assert 0.0 < check.observed <= check.bound <= 1e-3
    model = TubeModel(path, uncertified=True)
    rng = np.random.default_rng(0)
    for n in (1, 7, 1000):
        t = np.sort(rng.uniform(0.0, T_FINAL, n))
        got = model.evaluate(t)
        for g, r in zip(got, _reference(net, t)):
            assert g.dtype == np.float64 and g.shape == r.shape
            np.testing.assert_allclose(g, r, rtol=0, atol=1e-3)


def test_metadata_and_single_file(tmp_path: Path) -> None:
    """Metadata props are stored; dim and t_final are added; the file has no external data."""
    net = _net()
    path = tmp_path / "verified.onnx"
    spec = tmp_path / "task.stl"
    spec.write_text("G[0,1] x > 0\n")
    record = json.dumps(make_meta("onnx", {"spec": spec}))
    export_onnx(net, path, {"signal_names": "px, py, pz", "pinstt_meta": record},
                np.array([0.0, 6.0, T_FINAL]), 1e-3)
    assert {p.name for p in tmp_path.iterdir()} == {"task.stl", "verified.onnx"}
    proto = onnx.load(str(path), load_external_data=False)
    assert all(t.data_location != onnx.TensorProto.EXTERNAL for t in proto.graph.initializer)
    assert [o.name for o in proto.graph.output] == ["c", "r", "dc", "dr"]
    props = {p.key: p.value for p in proto.metadata_props}
    assert props["dim"] == "3" and float(props["t_final"]) == T_FINAL
    model = pinstt.TubeModel(path, uncertified=True)
    assert model.metadata["signal_names"] == "px, py, pz"
    assert model.signal_names == ("px", "py", "pz")
    assert model.dim == 3 and model.t_final == T_FINAL
    assert model.meta is not None and model.meta["kind"] == "onnx"


def test_evaluate_shapes(tmp_path: Path) -> None:
    """Scalars give (dim,) and () arrays; any array shape S gives S + (dim,) and S."""
    net = _net(dim=2)
    path = tmp_path / "v.onnx"
    export_onnx(net, path, {}, np.linspace(0, T_FINAL, 5), 1e-3)
    model = TubeModel(path, uncertified=True)
    c, r, dc, dr = model.evaluate(3.0)
    assert c.shape == (2,) and r.shape == () and dc.shape == (2,) and dr.shape == ()
    c, r, dc, dr = model(np.zeros((4, 5)))
    assert c.shape == (4, 5, 2) and r.shape == (4, 5)
    c, r, _, _ = model.evaluate(np.array([]))
    assert c.shape == (0, 2) and r.shape == (0,)
    assert model.signal_names is None
    with pytest.raises(ValueError):
        model.evaluate(np.nan)


def test_tolerance_violation_leaves_no_file(tmp_path: Path) -> None:
    """An impossible tolerance raises CertificateError and writes nothing (no temp file either)."""
    net = _net()
    path = tmp_path / "verified.onnx"
    with pytest.raises(CertificateError, match="tolerance"):
        export_onnx(net, path, {}, np.linspace(0, T_FINAL, 20), 1e-12)
    assert list(tmp_path.iterdir()) == []


def test_existing_file_kept_on_failure(tmp_path: Path) -> None:
    """A failed export does not touch an existing model."""
    path = tmp_path / "verified.onnx"
    path.write_bytes(b"old")
    with pytest.raises(CertificateError):
        export_onnx(_net(), path, {}, np.array([1.0]), 0.0)
    assert path.read_bytes() == b"old"


def test_export_argument_checks(tmp_path: Path) -> None:
    """Bad metadata, times and tolerances are refused before anything is written."""
    net = _net()
    path = tmp_path / "v.onnx"
    with pytest.raises(ValueError):
        export_onnx(net, path, {"dim": "2"}, np.array([0.0]), 1e-3)
    with pytest.raises(ValueError):
        export_onnx(net, path, {"t_final": "13.0"}, np.array([0.0]), 1e-3)
    with pytest.raises(ValueError):
        export_onnx(net, path, {"n": 3}, np.array([0.0]), 1e-5)  # type: ignore[dict-item]
    with pytest.raises(ValueError):
        export_onnx(net, path, {}, np.array([]), 1e-3)
    with pytest.raises(ValueError):
        export_onnx(net, path, {}, np.array([0.0]), -1.0)
    assert not path.exists()


def test_large_radius_logit_no_overflow(tmp_path: Path) -> None:
    """The exported softplus stays finite and accurate for large radius logits."""
    net = _net()
    with torch.no_grad():
        net.head.bias[net.dim] = 120.0  # exp(120) overflows float32
    path = tmp_path / "v.onnx"
    export_onnx(net, path, {}, np.linspace(0, T_FINAL, 9), 1e-3)
    _, r, _, dr = TubeModel(path, uncertified=True).evaluate(np.linspace(0, T_FINAL, 9))
    assert np.all(np.isfinite(r)) and np.all(np.isfinite(dr))


def test_model_errors(tmp_path: Path) -> None:
    """Missing, corrupt and foreign files give clear ArtifactErrors."""
    with pytest.raises(ArtifactError, match="no such"):
        TubeModel(tmp_path / "missing.onnx", uncertified=True)
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"this is not a protobuf")
    with pytest.raises(ArtifactError, match="not a loadable ONNX model"):
        TubeModel(bad, uncertified=True)
    # a valid model with the wrong outputs
    from onnx import TensorProto, helper

    graph = helper.make_graph([helper.make_node("Identity", ["t"], ["y"])], "g",
                              [helper.make_tensor_value_info("t", TensorProto.FLOAT, ["N"])],
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N"])])
    foreign = tmp_path / "foreign.onnx"
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.save(model, str(foreign))
    with pytest.raises(ArtifactError, match="lacks the outputs"):
        TubeModel(foreign, uncertified=True)


def test_model_metadata_errors(tmp_path: Path) -> None:
    """Inconsistent metadata and unknown provenance formats are refused."""
    net = _net()
    path = tmp_path / "v.onnx"
    export_onnx(net, path, {"signal_names": "a,b"}, np.array([0.0]), 1e-3)
    with pytest.raises(ArtifactError, match="signal_names"):
        TubeModel(path, uncertified=True)
    export_onnx(net, path, {"pinstt_meta": json.dumps({"kind": "onnx", "format_version": 99})},
                np.array([0.0]), 1e-3)
    with pytest.raises(ArtifactError, match="format version"):
        TubeModel(path, uncertified=True)
    export_onnx(net, path, {"pinstt_meta": "{not json"}, np.array([0.0]), 1e-3)
    with pytest.raises(ArtifactError, match="not valid JSON"):
        TubeModel(path, uncertified=True)
    export_onnx(net, path, {}, np.array([0.0]), 1e-3)
    proto = onnx.load(str(path))
    for prop in proto.metadata_props:
        if prop.key == "t_final":
            prop.value = "soon"
    onnx.save(proto, str(path))
    with pytest.raises(ArtifactError, match="t_final"):
        TubeModel(path, uncertified=True)
