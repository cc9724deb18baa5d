"""Array backends for the semantics: the same formulas run on numpy (trajectories,
certificates) and torch (differentiable training). Time is always the last axis.

Windowed min/max cost O(N) per operator: blocked prefix/suffix running extrema (van
Herk/Gil-Werman) in numpy, and the same blocked cummax (differentiable) in torch. The numpy one
is written here rather than taken from ``scipy.ndimage`` so that the stages reading
trajectories and certificates do not pay scipy's import (about 0.4 s each).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

INF = math.inf


class NumpyOps:
    """numpy implementation of the backend operations."""

    name = "numpy"

    @staticmethod
    def asarray(value: Any, like: Any = None) -> np.ndarray:
        return np.asarray(value, dtype=np.float64 if like is None else like.dtype)

    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)
    abs = staticmethod(np.abs)
    sqrt = staticmethod(np.sqrt)
    arctan2 = staticmethod(np.arctan2)

    @staticmethod
    def norm(x: np.ndarray) -> np.ndarray:
        """2-norm over the last axis."""
        return np.sqrt(np.sum(x * x, axis=-1))

    @staticmethod
    def relu(x: np.ndarray) -> np.ndarray:
        return np.maximum(x, 0.0)

    @staticmethod
    def full_like(x: np.ndarray, value: float) -> np.ndarray:
        return np.full_like(x, value)

    @staticmethod
    def reduce_min(xs: list[np.ndarray]) -> np.ndarray:
        return np.minimum.reduce(np.broadcast_arrays(*xs))

    @staticmethod
    def reduce_max(xs: list[np.ndarray]) -> np.ndarray:
        return np.maximum.reduce(np.broadcast_arrays(*xs))

    @staticmethod
    def shift(x: np.ndarray, s: int, fill: float) -> np.ndarray:
        """``out[..., k] = x[..., k + s]``, ``fill`` past the end."""
        if s == 0:
            return x
        out = np.full_like(x, fill)
        if s < x.shape[-1]:
            out[..., : x.shape[-1] - s] = x[..., s:]
        return out

    @staticmethod
    def window_max(x: np.ndarray, a: int, b: int) -> np.ndarray:
        """``out[..., k] = max x[..., k+a .. k+b]`` (samples past the end ignored)."""
        return NumpyOps._window(x, a, b, np.maximum, -INF)

    @staticmethod
    def window_min(x: np.ndarray, a: int, b: int) -> np.ndarray:
        """``out[..., k] = min x[..., k+a .. k+b]``."""
        return NumpyOps._window(x, a, b, np.minimum, INF)

    @staticmethod
    def _window(x: np.ndarray, a: int, b: int, op: Any, fill: float) -> np.ndarray:
        width = b - a + 1
        if width == 1:
            return NumpyOps.shift(x, a, fill)
        return NumpyOps.shift(forward_window(np.asarray(x), width, op, fill), a, fill)


def forward_window(x: np.ndarray, width: int, op: Any, fill: float) -> np.ndarray:
    """``out[..., k] = op-reduce of x[..., k : k + width]`` (``fill`` past the end), in O(N):
    the signal, padded with ``fill`` to whole blocks of ``width``, gets a running ``op`` from
    each block's start (g) and from its end (h); the window from k then spans at most two
    blocks, so it is ``op(h[k], g[k + width - 1])`` (van Herk / Gil-Werman). NaN propagates."""
    n = x.shape[-1]
    blocks = -(-(n + width - 1) // width)
    pad = blocks * width - n
    xp = np.concatenate([x, np.full(x.shape[:-1] + (pad,), fill, dtype=x.dtype)], axis=-1)
    tiles = xp.reshape(x.shape[:-1] + (blocks, width))
    g = op.accumulate(tiles, axis=-1).reshape(xp.shape)
    h = op.accumulate(tiles[..., ::-1], axis=-1)[..., ::-1].reshape(xp.shape)
    return op(h[..., :n], g[..., width - 1: width - 1 + n])


class TorchOps:
    """torch implementation (differentiable, any dtype/device)."""

    name = "torch"
    #: tube bounds of ball predicates keep a gradient when balls overlap (training only; the
    #: certificate evaluates with numpy, which clamps): see pinstt.stl.tube_bounds._gap
    unclamped_gap = True

    def __init__(self) -> None:
        import torch
        from torch.nn import functional

        self.torch, self.F = torch, functional

    def asarray(self, value: Any, like: Any = None) -> Any:
        t = self.torch
        if like is None:
            return t.as_tensor(value, dtype=t.float64)
        return t.as_tensor(value, dtype=like.dtype, device=like.device)

    def maximum(self, a: Any, b: Any) -> Any:
        return self.torch.maximum(*self._tensors(a, b))

    def minimum(self, a: Any, b: Any) -> Any:
        return self.torch.minimum(*self._tensors(a, b))

    def _tensors(self, a: Any, b: Any) -> tuple[Any, Any]:
        t = self.torch
        if not isinstance(a, t.Tensor):
            a = t.as_tensor(a, dtype=b.dtype, device=b.device)
        if not isinstance(b, t.Tensor):
            b = t.as_tensor(b, dtype=a.dtype, device=a.device)
        return a, b

    def abs(self, x: Any) -> Any:
        return self.torch.abs(x)

    def sqrt(self, x: Any) -> Any:
        return self.torch.sqrt(x)

    def arctan2(self, y: Any, x: Any) -> Any:
        return self.torch.atan2(y, x)

    def norm(self, x: Any) -> Any:
        # sqrt(sum + tiny) keeps the gradient finite at 0 for training; the bias (1e-12 m) is
        # far below every tolerance.
        return self.torch.sqrt(self.torch.sum(x * x, dim=-1) + 1e-24)

    def relu(self, x: Any) -> Any:
        return self.torch.clamp(x, min=0.0)

    def full_like(self, x: Any, value: float) -> Any:
        return self.torch.full_like(x, value)

    def reduce_min(self, xs: list[Any]) -> Any:
        xs = self.torch.broadcast_tensors(*xs)
        return self.torch.stack(xs).amin(dim=0)

    def reduce_max(self, xs: list[Any]) -> Any:
        xs = self.torch.broadcast_tensors(*xs)
        return self.torch.stack(xs).amax(dim=0)

    def shift(self, x: Any, s: int, fill: float) -> Any:
        if s == 0:
            return x
        n = x.shape[-1]
        pad = self.torch.full((*x.shape[:-1], min(s, n)), fill, dtype=x.dtype, device=x.device)
        return self.torch.cat([x[..., s:], pad], dim=-1) if s < n else pad.expand_as(x).clone()

    def blocked_scans(self, x: Any, width: int, fill: float, scan: Any) -> tuple[Any, Any]:
        """Prefix and suffix ``scan`` (e.g. cummax) within blocks of ``width`` samples, both
        (..., N): a window [k, k+width-1] is suffix[k] combined with prefix[k+width-1]
        (van Herk/Gil-Werman), so every window costs O(1) and its gradient O(1) too."""
        n = x.shape[-1]
        blocks = -(-n // width) + 1
        padded = self.F.pad(x, (0, blocks * width - n), value=fill)
        shaped = padded.reshape(*x.shape[:-1], blocks, width)
        prefix = scan(shaped).reshape(*x.shape[:-1], blocks * width)
        suffix = scan(shaped.flip(-1)).flip(-1).reshape(prefix.shape)
        k = self.torch.arange(n, device=x.device)
        return suffix[..., :n], prefix[..., k + width - 1]

    def window_max(self, x: Any, a: int, b: int) -> Any:
        width = b - a + 1
        if width == 1:
            return self.shift(x, a, -INF)
        suffix, prefix = self.blocked_scans(x, width, -INF,
                                            lambda v: self.torch.cummax(v, dim=-1).values)
        return self.shift(self.torch.maximum(suffix, prefix), a, -INF)

    def window_min(self, x: Any, a: int, b: int) -> Any:
        return -self.window_max(-x, a, b)


NUMPY = NumpyOps()
