"""The float32 error bound dominates every error onnxruntime shows, and its assumptions hold."""

from __future__ import annotations

import numpy as np
import onnxruntime as ort
import pytest
import torch
from onnx import TensorProto, helper

from pinstt.certify.bounds import evaluate, net_params
from pinstt.certify.export import _graph
from pinstt.certify.float32 import FUNC_ACCURACY, U, float32_error_bound
from pinstt.tube.network import TubeNet


def _session(model) -> ort.InferenceSession:  # noqa: ANN001 - onnx.ModelProto
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    return ort.InferenceSession(model.SerializeToString(), opts,
                                providers=["CPUExecutionProvider"])


def _observed(net: TubeNet, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """onnxruntime's float32 errors against the float64 network at the requested times."""
    got = _session(_graph(net)).run(None, {"t": t.astype(np.float32)})
    ref = evaluate(net_params(net), t)
    cover = np.linalg.norm(got[0] - ref[0], axis=1) + np.abs(got[1] - ref[1])
    rates = np.maximum(np.abs(got[2] - ref[2]).max(axis=1), np.abs(got[3] - ref[3]))
    return cover, rates


@pytest.mark.parametrize("activation, depth, width, dim, logit", [
    ("tanh", 2, 32, 3, 0.0), ("tanh", 3, 64, 2, 0.0), ("silu", 3, 32, 3, 0.0),
    ("silu", 1, 16, 8, -30.0), ("tanh", 0, 1, 2, 0.0), ("tanh", 2, 24, 1, 40.0),
])
def test_bound_dominates_dense_probe(activation, depth, width, dim, logit) -> None:
    torch.manual_seed(depth * 100 + width + dim)
    t_final = 20.0
    net = TubeNet(dim, t_final, width, depth, activation, r_floor=0.05,
                  c_offset=np.linspace(-3, 8, dim), c_scale=np.linspace(4, -2, dim), r_scale=0.4)
    with torch.no_grad():
        for layer in net.hidden:
            layer.weight.mul_(2.0)  # steeper than at initialisation, like a trained tube
        net.head.bias[dim] += logit
    cells = 500
    bound = float32_error_bound(net, cells)
    t = np.concatenate([np.linspace(0.0, t_final, 100_001),
                        np.random.default_rng(1).uniform(0.0, t_final, 50_000)])
    cover, rates = _observed(net, t)
    k = np.clip(np.searchsorted(bound.t_hi, t), 0, cells - 1)
    assert np.all(cover <= bound.cover[k]) and np.all(rates <= bound.rates[k])
    assert cover.max() > 0  # the probe sees real rounding, so the comparison means something
    # and the bound is not vacuous: within four orders of magnitude of what is observed (it is
    # a worst case over every rounding; 50x to 2000x what these probes show)
    assert bound.cover.max() < 1e4 * cover.max() + 1e-6


def test_onnxruntime_kernels_within_assumed_accuracy() -> None:
    """Tanh, Sigmoid, Exp, Log of this onnxruntime meet FUNC_ACCURACY on a dense scan."""
    ops = {"tanh": "Tanh", "sigmoid": "Sigmoid", "exp": "Exp", "log": "Log"}
    nodes = [helper.make_node(op, ["x"], [name]) for name, op in ops.items()]
    graph = helper.make_graph(
        nodes, "kernels", [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N"])],
        [helper.make_tensor_value_info(name, TensorProto.FLOAT, ["N"]) for name in ops])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    rng = np.random.default_rng(0)
    x = np.concatenate([np.linspace(-30, 30, 600_001), rng.normal(size=200_000) * 4,
                        np.linspace(-1e-3, 1e-3, 20_001)]).astype(np.float32)
    outs = dict(zip(ops, _session(model).run(None, {"x": x})))
    x64 = x.astype(np.float64)
    refs = {"tanh": (np.tanh(x64), np.ones_like(x64, bool)),
            "sigmoid": (0.5 * (1 + np.tanh(x64 / 2)), np.ones_like(x64, bool)),
            "exp": (np.exp(np.minimum(x64, 0.0)), x64 <= 0),  # the export's argument is <= 0
            "log": (np.log(np.where(x64 >= 1, x64, 1.0)), (x64 >= 1) & (x64 <= 2))}
    for name, (ref, mask) in refs.items():
        err = np.abs(outs[name].astype(np.float64) - ref)[mask]
        abs_err, rel_err = FUNC_ACCURACY[name]
        allowed = abs_err + rel_err * np.abs(ref[mask])
        assert np.all(err <= allowed), (name, float(np.max(err / np.maximum(allowed, 1e-300))))
    assert U == 2.0 ** -24
