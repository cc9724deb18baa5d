"""Export a tube network to a single-file ONNX model ``t -> (c, r, dc/dt, dr/dt)``.

The graph is written directly with ``onnx.helper`` from the float64 weights, not with
``torch.onnx.export``: in torch 2.13 the default (dynamo) exporter needs the ``onnxscript``
package, which is not a dependency, and the TorchScript exporter still works but is
deprecated and warns. The network is a fixed MLP with an explicit forward-mode derivative, so
building the graph by hand is short, exact (same formula as ``TubeNet.forward``), depends on no
exporter's tracing behaviour, and lets us pick a numerically safe softplus and an old opset /
IR version that any onnxruntime on a robot can run. Before anything is written, the float32
model's error against the float64 network is bounded soundly over every time cell
(:mod:`pinstt.certify.float32`); onnxruntime is then run at probe times, whose errors must lie
within that bound, before the file is renamed into place.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from pinstt import __version__
from pinstt.certify.bounds import evaluate
from pinstt.certify.params import NetParams, Network, net_params
from pinstt.errors import CertificateError
from pinstt.files.artifacts import atomic_path

if TYPE_CHECKING:
    from pinstt.certify.float32 import Float32Bound

#: ONNX opset and IR version of the exported graph (onnxruntime >= 1.13 runs them).
OPSET = 17
IR_VERSION = 8
OUTPUT_NAMES = ("c", "r", "dc", "dr")


def _graph(net: Network) -> onnx.ModelProto:
    """Build the ONNX model of ``net`` (weights rounded once from float64 to float32)."""
    p = net_params(net)
    inits: list[onnx.TensorProto] = []
    nodes: list[onnx.NodeProto] = []

    def const(name: str, value: np.ndarray | float) -> str:
        """Add a float32 initializer; return its name."""
        inits.append(numpy_helper.from_array(np.asarray(value, dtype=np.float32), name))
        return name

    def node(op: str, inputs: list[str], output: str, **attrs: object) -> str:
        """Add a one-output node; return the output name."""
        nodes.append(helper.make_node(op, inputs, [output], name=f"{op}_{output}", **attrs))
        return output

    gain = 2.0 / p.t_final
    axes = "axes_1"
    inits.append(numpy_helper.from_array(np.array([1], dtype=np.int64), axes))
    t2 = node("Unsqueeze", ["t", axes], "t_col")
    s = node("Sub", [node("Mul", [t2, const("gain", gain)], "t_scaled"), const("one", 1.0)], "s")
    h, dh = s, None
    for i, (w, b) in enumerate(p.hidden):
        z = node("Add", [node("MatMul", [h, const(f"W{i}", w.T)], f"hw{i}"),
                         const(f"b{i}", b)], f"z{i}")
        if dh is None:  # first layer: dh/dt of the input is the constant gain
            dz = const(f"dz{i}", gain * w.T)
        else:
            dz = node("MatMul", [dh, f"W{i}"], f"dz{i}")
        if p.activation == "tanh":
            a = node("Tanh", [z], f"h{i}")
            slope = node("Sub", ["one", node("Mul", [a, a], f"hh{i}")], f"slope{i}")
        else:
            sig = node("Sigmoid", [z], f"sig{i}")
            a = node("Mul", [z, sig], f"h{i}")
            one_minus = node("Sub", ["one", sig], f"oms{i}")
            inner = node("Add", ["one", node("Mul", [z, one_minus], f"zoms{i}")], f"inner{i}")
            slope = node("Mul", [sig, inner], f"slope{i}")
        h, dh = a, node("Mul", [slope, dz], f"dh{i}")
    if dh is None:  # depth 0 (affine tube): dh/dt = gain for every time, shape (N, 1)
        dh = node("Expand", [const("dh_in", np.array([[gain]])), node("Shape", [t2], "t_shape")],
                  "dh_in_n")

    d = p.dim
    head_w, head_b, c_scale, c_offset = p.head_w, p.head_b, p.c_scale, p.c_offset
    wc = (c_scale[:, None] * head_w[:d]).T  # (width, dim), c_scale folded in
    bc = c_offset + c_scale * head_b[:d]
    node("Add", [node("MatMul", [h, const("Wc", wc)], "hwc"), const("bc", bc)], "c")
    node("MatMul", [dh, "Wc"], "dc")
    zr = node("Add", [node("MatMul", [h, const("wr", head_w[d])], "hwr"),
                      const("br", head_b[d])], "zr")
    dzr = node("MatMul", [dh, "wr"], "dzr")
    # softplus(z) = relu(z) + log(1 + exp(-|z|)): no overflow for any z
    neg_abs = node("Neg", [node("Abs", [zr], "abs_zr")], "neg_abs_zr")
    tail = node("Log", [node("Add", ["one", node("Exp", [neg_abs], "exp_zr")], "one_exp_zr")],
                "log_zr")
    sp = node("Add", [node("Relu", [zr], "relu_zr"), tail], "softplus_zr")
    node("Add", [const("r_floor", p.r_floor),
                 node("Mul", [const("r_scale", p.r_scale), sp], "r_scaled")], "r")
    sg = node("Sigmoid", [zr], "sig_zr")
    node("Mul", [node("Mul", ["r_scale", sg], "r_sig"), dzr], "dr")

    n = "N"
    graph = helper.make_graph(
        nodes, "pinstt_tube",
        [helper.make_tensor_value_info("t", TensorProto.FLOAT, [n])],
        [helper.make_tensor_value_info("c", TensorProto.FLOAT, [n, d]),
         helper.make_tensor_value_info("r", TensorProto.FLOAT, [n]),
         helper.make_tensor_value_info("dc", TensorProto.FLOAT, [n, d]),
         helper.make_tensor_value_info("dr", TensorProto.FLOAT, [n])],
        initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="pinstt", producer_version=__version__,
                              doc_string="pinstt spatiotemporal tube t -> (c, r, dc/dt, dr/dt)")
    model.ir_version = IR_VERSION
    return model


def _same(key: str, given: str, actual: str) -> bool:
    """Whether a caller's ``dim`` / ``t_final`` metadata string means the network's value."""
    try:
        if key == "dim":
            return int(given) == int(actual)
        return float(given) == float(actual)
    except ValueError:
        return False


def _reference(p: NetParams, t: np.ndarray) -> list[np.ndarray]:
    """The float64 network at times ``t`` (N,): [c, r, dc, dr]."""
    return list(evaluate(p, np.asarray(t, dtype=np.float64)))


@dataclass(frozen=True)
class ExportCheck:
    """What export proved and observed about the float32 model against the float64 network."""

    bound: float  # sound bound over every time cell (centre + radius, and rates)
    bound_where: str
    observed: float  # largest difference onnxruntime showed at the probe times
    observed_where: str
    cells: int


def export_onnx(net: Network, path: str | os.PathLike[str], metadata: Mapping[str, str],
                check_times: np.ndarray, tolerance: float, *, cells: int = 1024) -> ExportCheck:
    """Write ``net`` as a single-file ONNX model once its float32 error is proven within tolerance.

    Parameters
    ----------
    net : the certified tube network.
    path : destination ``.onnx`` file (written atomically; untouched on failure).
    metadata : string key/value pairs stored as ONNX ``metadata_props``; ``dim`` and
        ``t_final`` are added from ``net`` when absent (and must agree with it when given).
    check_times : (M,) probe times at which onnxruntime is run: its error there must lie
        within the proven bound (a test of the bound's assumptions, not the proof).
    tolerance : largest accepted error between the float32 model and the float64 network:
        ``||c32 - c|| + |r32 - r|`` and the rates' largest component error, bounded soundly over
        ``cells`` equal cells of ``[0, t_final]`` (:mod:`pinstt.certify.float32`); a larger bound
        raises :class:`CertificateError` before anything is written.

    The model has input ``t`` (N,) float32 and outputs ``c`` (N, dim), ``r`` (N,),
    ``dc`` (N, dim), ``dr`` (N,).
    """
    net = net_params(net)  # TypeError for anything but a tube network
    tolerance = float(tolerance)
    if not (np.isfinite(tolerance) and tolerance >= 0.0):
        raise ValueError(f"tolerance must be finite and >= 0, got {tolerance}")
    times = np.asarray(check_times, dtype=np.float64)
    if times.ndim != 1 or times.size == 0 or not np.all(np.isfinite(times)):
        raise ValueError("check_times must be a non-empty 1-D array of finite times")
    meta: dict[str, str] = {}
    for key, value in metadata.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise ValueError(f"metadata must map str to str, got {key!r}: {value!r}")
        meta[key] = value
    for key, value in (("dim", str(net.dim)), ("t_final", repr(float(net.t_final)))):
        if key not in meta:
            meta[key] = value
        elif not _same(key, meta[key], value):
            raise ValueError(f"metadata {key}={meta[key]!r} disagrees with the network ({value})")

    bound = proven_float32_bound(net, cells, tolerance, "model", kernels="onnxruntime")
    meta.setdefault("float32_error_bound", repr(bound.worst))
    model = _graph(net)
    helper.set_model_props(model, meta)
    onnx.checker.check_model(model, full_check=True)

    with atomic_path(path) as tmp:
        tmp.write_bytes(model.SerializeToString())
        observed, where = _check_file(net, tmp, times, bound)
    return ExportCheck(bound.worst, bound.where(), observed, where, int(cells))


def proven_float32_bound(net: NetParams, cells: int, tolerance: float,
                         what: str, kernels: str = "own") -> "Float32Bound":
    """The proven float32 error bound over ``cells`` cells; CertificateError above tolerance
    (``what`` names the artifact that is then not written). ``kernels="onnxruntime"``: widened
    to the installed onnxruntime's measured kernel accuracy (pinstt.certify.kernels); ``"own"``:
    code whose tanh/sigmoid/exp/log are pinstt's own proven routines (pinstt.ccode.mathlib)."""
    if kernels == "onnxruntime":
        from pinstt.certify.kernels import measured_bound

        bound, _ = measured_bound(net, cells)
    else:
        from pinstt.certify.float32 import float32_error_bound

        bound = float32_error_bound(net, cells)
    if not bound.worst <= tolerance:
        raise CertificateError(
            f"the float32 {what}'s proven error bound {bound.worst:.3g} ({bound.where()}) exceeds "
            f"the tolerance {tolerance:.3g} by {bound.worst - tolerance:.3g}; raise "
            f"tube.float_tolerance to at least that bound and re-verify; the {what} was not "
            "written")
    return bound


def _check_file(net: NetParams, file: os.PathLike[str], times: np.ndarray,
                bound: "Float32Bound") -> tuple[float, str]:
    """Run the written model with onnxruntime; its error at every probe time must lie within
    the proven bound of that time's cell. Returns the largest error seen and where."""
    from pinstt.util.imports import import_held

    from pinstt.certify.kernels import session_options

    ort = import_held("onnxruntime")
    opts = session_options()
    sess = ort.InferenceSession(os.fspath(file), opts, providers=["CPUExecutionProvider"])
    names = [o.name for o in sess.get_outputs()]
    if len(names) != 4 or tuple(names) != OUTPUT_NAMES:
        raise CertificateError(f"exported ONNX model has outputs {names}, expected {list(OUTPUT_NAMES)}")
    # the given times, then one batch of another size (a dynamic-batch check)
    other = 7 if times.size != 7 else 5
    batches = [times, np.linspace(float(times.min()), float(times.max()), other)]
    return check_deployed(net, batches, bound,
                          lambda batch: sess.run(list(OUTPUT_NAMES), {"t": batch.astype(np.float32)}),
                          "onnxruntime's float32",
                          "this onnxruntime breaks the accuracy assumed of its kernels "
                          "(docs/custody.md); the model was not written")


def check_deployed(net: NetParams, batches: list[np.ndarray], bound: "Float32Bound",
                   run: Callable[[np.ndarray], list[np.ndarray]], who: str,
                   consequence: str) -> tuple[float, str]:
    """Check a deployed float32 tube ``run(t) -> [c, r, dc, dr]`` at the probe times of each
    batch: its error against the certified float64 network must lie within the proven bound of
    the time's cell (CertificateError naming ``who`` and the ``consequence`` otherwise).
    Returns the largest error seen and where."""
    worst, where = 0.0, ""
    n_cells = bound.t_lo.size
    for batch in batches:
        got = run(batch)
        # the reference is the certified network at the *requested* time: the float32
        # rounding of t is part of what a deployed model gets wrong
        ref = _reference(net, batch.astype(np.float64))
        for name, g, r in zip(OUTPUT_NAMES, got, ref):
            if g.shape != r.shape:
                raise CertificateError(f"{who} output {name} has shape {g.shape}, "
                                       f"expected {r.shape}")
        # every deployed ball lies in the certified ball inflated by ||c32 - c|| + |r32 - r|
        # (2-norm over the whole centre, which bounds every agent's own); rates per component
        cover = (np.linalg.norm(got[0].astype(np.float64) - ref[0], axis=-1)
                 + np.abs(got[1].astype(np.float64) - ref[1]))
        rates = np.maximum(np.abs(got[2].astype(np.float64) - ref[2]).max(axis=-1),
                           np.abs(got[3].astype(np.float64) - ref[3]))
        inside = (batch >= 0.0) & (batch <= float(bound.t_hi[-1]))
        cell = np.clip(np.searchsorted(bound.t_hi, batch), 0, n_cells - 1)
        for label, diff, limit in (("centre + radius", cover, bound.cover),
                                   ("rates", rates, bound.rates)):
            diff = np.where(np.isnan(diff), np.inf, diff)
            over = inside & ~(diff <= limit[cell])
            if np.any(over):
                k = int(np.argmax(over))
                raise CertificateError(
                    f"{who} {label} error {diff[k]:.3g} at t={batch[k]:.6g} exceeds the proven "
                    f"bound {limit[cell[k]]:.3g}: {consequence}")
            if diff.size and float(diff.max()) > worst:
                k = int(np.argmax(diff))
                worst, where = float(diff.max()), f"{label} at t={float(batch[k]):.6g}"
    return worst, where
