"""The tube network's weights as float64 numpy arrays, with no torch: what every proof,
the ONNX export and the stored ``tube.npz`` work on (only training needs :class:`TubeNet`).

A weight set is stored as an *architecture* (the constructor arguments of ``TubeNet``) and a
*state* named as ``TubeNet.state_dict()`` names it (``hidden.<i>.weight``, ``hidden.<i>.bias``,
``head.weight``, ``head.bias``, ``c_offset``, ``c_scale``), so a torch network and its stored
copy map one to one.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, Union

import numpy as np

ACTIVATIONS = ("tanh", "silu")
#: Architecture keys, the constructor arguments of ``TubeNet``.
ARCH_KEYS = ("dim", "t_final", "width", "depth", "activation", "r_floor", "r_scale",
             "c_offset", "c_scale")


@dataclass(frozen=True)
class NetParams:
    """Float64 copy of a :class:`TubeNet`'s weights, so bounds never touch torch state."""

    dim: int
    t_final: float
    activation: str
    hidden: tuple[tuple[np.ndarray, np.ndarray], ...]  # (W (out, in), b (out,)) per layer
    head_w: np.ndarray  # (dim + 1, width)
    head_b: np.ndarray  # (dim + 1,)
    c_offset: np.ndarray  # (dim,)
    c_scale: np.ndarray  # (dim,)
    r_floor: float
    r_scale: float


class Weighted(Protocol):
    """A network that hands over its float64 weights: the torch ``TubeNet`` of training."""

    activation: str

    def params(self) -> NetParams:
        """Its weights as :class:`NetParams`."""


#: what every proof accepts: the weights themselves, or a network they are read from once
Network = Union[NetParams, Weighted]


def net_params(net: Any) -> NetParams:
    """The float64 weights of ``net`` (a :class:`NetParams` is returned as it is)."""
    if isinstance(net, NetParams):
        return net
    # a TubeNet can only exist once its module (and torch) is loaded: never import it here
    network = sys.modules.get("pinstt.tube.network")
    if network is None or not isinstance(net, network.TubeNet):
        raise TypeError(f"expected a TubeNet or NetParams, got {type(net).__name__}")
    if net.activation not in ACTIVATIONS:
        raise ValueError(f"unknown activation {net.activation!r}")
    return net.params()


def architecture(p: NetParams) -> dict[str, Any]:
    """The constructor arguments of the ``TubeNet`` these weights belong to, as plain data."""
    width = p.head_w.shape[1]
    return {"dim": p.dim, "t_final": p.t_final, "width": int(width), "depth": len(p.hidden),
            "activation": p.activation, "r_floor": p.r_floor, "r_scale": p.r_scale,
            "c_offset": p.c_offset.tolist(), "c_scale": p.c_scale.tolist()}


def state_arrays(p: NetParams) -> dict[str, np.ndarray]:
    """The weights as float64 arrays named like ``TubeNet.state_dict()``."""
    state: dict[str, np.ndarray] = {}
    for i, (w, b) in enumerate(p.hidden):
        state[f"hidden.{i}.weight"], state[f"hidden.{i}.bias"] = w, b
    state.update({"head.weight": p.head_w, "head.bias": p.head_b, "c_offset": p.c_offset,
                  "c_scale": p.c_scale})
    return state


def _shapes(arch: Mapping[str, Any]) -> dict[str, tuple[int, ...]]:
    """The shape of every state entry for an architecture."""
    dim, width, depth = int(arch["dim"]), int(arch["width"]), int(arch["depth"])
    shapes: dict[str, tuple[int, ...]] = {}
    fan_in = 1
    for i in range(depth):
        shapes[f"hidden.{i}.weight"], shapes[f"hidden.{i}.bias"] = (width, fan_in), (width,)
        fan_in = width
    shapes.update({"head.weight": (dim + 1, width), "head.bias": (dim + 1,),
                   "c_offset": (dim,), "c_scale": (dim,)})
    return shapes


def params_from_state(arch: Mapping[str, Any], state: Mapping[str, Any]) -> NetParams:
    """Rebuild :class:`NetParams` from an architecture and a state; ValueError on any mismatch
    (unknown or missing keys, wrong shapes, non-numeric arrays)."""
    if not isinstance(arch, Mapping) or sorted(arch) != sorted(ARCH_KEYS):
        got = sorted(arch) if isinstance(arch, Mapping) else type(arch).__name__
        raise ValueError(f"architecture keys {got}, expected {sorted(ARCH_KEYS)}")
    if arch["activation"] not in ACTIVATIONS:
        raise ValueError(f"unknown activation {arch['activation']!r}")
    for key, least in (("dim", 1), ("width", 1), ("depth", 0)):  # depth 0: an affine tube
        if isinstance(arch[key], bool) or not isinstance(arch[key], int) or arch[key] < least:
            raise ValueError(f"architecture {key}={arch[key]!r} is not an integer >= {least}")
    shapes = _shapes(arch)
    missing, unexpected = sorted(set(shapes) - set(state)), sorted(set(state) - set(shapes))
    if missing or unexpected:
        raise ValueError(f"missing keys {missing}, unexpected keys {unexpected}")
    arrays: dict[str, np.ndarray] = {}
    for key, shape in shapes.items():
        a = np.asarray(state[key])
        if a.dtype.kind not in "fiu":
            raise ValueError(f"{key} holds {a.dtype} values, expected floats")
        if a.shape != shape:
            raise ValueError(f"size mismatch for {key}: {a.shape} stored, {shape} expected")
        arrays[key] = np.array(a, dtype=np.float64)
    t_final, r_floor, r_scale = (float(arch[k]) for k in ("t_final", "r_floor", "r_scale"))
    depth = int(arch["depth"])
    return NetParams(dim=int(arch["dim"]), t_final=t_final, activation=str(arch["activation"]),
                     hidden=tuple((arrays[f"hidden.{i}.weight"], arrays[f"hidden.{i}.bias"])
                                  for i in range(depth)),
                     head_w=arrays["head.weight"], head_b=arrays["head.bias"],
                     c_offset=arrays["c_offset"], c_scale=arrays["c_scale"],
                     r_floor=r_floor, r_scale=r_scale)
