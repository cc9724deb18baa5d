"""The tube network: an MLP ``t -> (c(t), r(t))`` with analytic time derivatives.

The derivative is computed by an explicit forward-mode pass (not autograd), so the same graph
serves the Lipschitz losses, interval bound propagation in the verifier, and the ONNX export
(whose forward-AD exports are unreliable).

Layout, for input ``t`` of shape (N,)::

    s   = 2 t / t_final - 1                        (ds/dt = 2 / t_final)
    h_0 = s ;  h_{l+1} = act(W_l h_l + b_l)        l = 0 .. depth-1
    o   = W_head h_depth + b_head                  (dim + 1 outputs)
    c   = c_offset + c_scale * o[:dim]
    r   = r_floor + r_scale * softplus(o[dim])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from pinstt.certify.params import ACTIVATIONS, NetParams, params_from_state


def activation_curvature(name: str, z: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
    """``act''(z)`` given ``a = act(z)``."""
    if name == "tanh":
        return -2.0 * a * (1.0 - a * a)
    sig = torch.sigmoid(z)
    s1 = sig * (1.0 - sig)
    return 2.0 * s1 + z * s1 * (1.0 - 2.0 * sig)


def activation_and_slope(name: str, z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(act(z), act'(z))`` for a supported activation."""
    if name == "tanh":
        a = torch.tanh(z)
        return a, 1.0 - a * a
    if name == "silu":
        sig = torch.sigmoid(z)
        return z * sig, sig * (1.0 + z * (1.0 - sig))
    raise ValueError(f"unknown activation {name!r}; expected one of {ACTIVATIONS}")


class TubeNet(nn.Module):
    """MLP tube ``t -> (c, r, dc/dt, dr/dt)`` for a ``dim``-dimensional signal.

    Parameters
    ----------
    dim: number of signal components (n).
    t_final: horizon t_f in seconds; the input is normalised to [-1, 1] over [0, t_f].
    width, depth: hidden layer width and count.
    activation: ``"tanh"`` or ``"silu"``.
    r_floor: radius offset; ``r >= r_floor`` by construction.
    c_offset, c_scale: (dim,) affine map of the centre head (the workspace centre and half-size).
    r_scale: scale of the softplus radius head.
    """

    def __init__(self, dim: int, t_final: float, width: int = 64, depth: int = 3,
                 activation: str = "tanh", r_floor: float = 0.0,
                 c_offset: Sequence[float] | None = None, c_scale: Sequence[float] | None = None,
                 r_scale: float = 1.0) -> None:
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {activation!r}; expected one of {ACTIVATIONS}")
        self.dim, self.t_final, self.width, self.depth = int(dim), float(t_final), int(width), int(depth)
        self.activation = activation
        self.r_floor, self.r_scale = float(r_floor), float(r_scale)
        sizes = [1] + [self.width] * self.depth
        self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        self.head = nn.Linear(self.width, self.dim + 1)
        offset = torch.zeros(dim) if c_offset is None else torch.as_tensor(c_offset, dtype=torch.float32)
        scale = torch.ones(dim) if c_scale is None else torch.as_tensor(c_scale, dtype=torch.float32)
        self.register_buffer("c_offset", offset.clone())
        self.register_buffer("c_scale", scale.clone())

    def architecture(self) -> dict[str, Any]:
        """Constructor arguments, as plain data (stored in ``tube.npz``)."""
        return {"dim": self.dim, "t_final": self.t_final, "width": self.width, "depth": self.depth,
                "activation": self.activation, "r_floor": self.r_floor, "r_scale": self.r_scale,
                "c_offset": self.c_offset.tolist(), "c_scale": self.c_scale.tolist()}

    @classmethod
    def from_architecture(cls, arch: dict[str, Any]) -> "TubeNet":
        """Rebuild an (untrained) network from :meth:`architecture` output."""
        return cls(**arch)

    def params(self) -> NetParams:
        """The weights as float64 numpy arrays (what tube.npz stores and the proofs read)."""
        state = {k: v.detach().cpu().to(torch.float64).numpy().copy()
                 for k, v in self.state_dict().items()}
        return params_from_state(self.architecture(), state)

    @classmethod
    def from_params(cls, p: NetParams) -> "TubeNet":
        """A float64 network holding exactly the weights ``p`` (e.g. to train on from them)."""
        from pinstt.certify.params import architecture, state_arrays

        net = cls.from_architecture(architecture(p)).double()
        net.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in state_arrays(p).items()})
        return net.eval()

    def forward(self, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Evaluate the tube at times ``t``: (N,) -> c (N, dim), r (N,), dc (N, dim), dr (N,)."""
        h, dh = self.features(t)
        o = self.head(h)
        do = dh @ self.head.weight.T
        c = self.c_offset + self.c_scale * o[:, : self.dim]
        dc = self.c_scale * do[:, : self.dim]
        zr = o[:, self.dim]
        r = self.r_floor + self.r_scale * F.softplus(zr)
        dr = self.r_scale * torch.sigmoid(zr) * do[:, self.dim]
        return c, r, dc, dr

    def features(self, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The last hidden layer's output and its time derivative at ``t`` (N,): (N, width)
        each; the head maps them linearly to the tube (the warm start's least squares uses it)."""
        s = (2.0 / self.t_final) * t.reshape(-1, 1) - 1.0
        h, dh = s, torch.full_like(s, 2.0 / self.t_final)
        for layer in self.hidden:
            z = layer(h)
            dz = dh @ layer.weight.T
            h, slope = activation_and_slope(self.activation, z)
            dh = slope * dz
        return h, dh

    def second(self, t: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """Tube, rates and second rates at ``t`` (N,): c, r, dc, dr, d2c (N, dim), d2r (N,)
        (second-order forward mode; the tracking term of training needs c'' and r'')."""
        s = (2.0 / self.t_final) * t.reshape(-1, 1) - 1.0
        h, dh, d2h = s, torch.full_like(s, 2.0 / self.t_final), torch.zeros_like(s)
        for layer in self.hidden:
            z = layer(h)
            dz, d2z = dh @ layer.weight.T, d2h @ layer.weight.T
            h, slope = activation_and_slope(self.activation, z)
            dh, d2h = slope * dz, activation_curvature(self.activation, z, h) * dz * dz + slope * d2z
        o, do, d2o = self.head(h), dh @ self.head.weight.T, d2h @ self.head.weight.T
        d = self.dim
        zr, sig = o[:, d], torch.sigmoid(o[:, d])
        c = self.c_offset + self.c_scale * o[:, :d]
        r = self.r_floor + self.r_scale * F.softplus(zr)
        dr = self.r_scale * sig * do[:, d]
        d2r = self.r_scale * (sig * (1.0 - sig) * do[:, d] ** 2 + sig * d2o[:, d])
        return (c, r, self.c_scale * do[:, :d], dr, self.c_scale * d2o[:, :d], d2r)
