"""Smooth (log-sum-exp) min/max for the early training epochs.

Exact min/max pass gradient to one time and one sub-formula only; the soft versions spread it
over every part of the task, so the tube moves toward all targets at once. The temperature is
in the robustness's own units (metres) and decays to zero, after which training uses the exact
semantics that the verifier checks.
"""

from __future__ import annotations

from typing import Any

from pinstt.stl.backend import TorchOps

BIG = 1e4  # stands in for +-inf inside the soft operators


class SoftTorchOps(TorchOps):
    """TorchOps with min/max replaced by temperature-``tau`` log-sum-exp."""

    def __init__(self, tau: float) -> None:
        super().__init__()
        self.tau = float(tau)
        self.leaf_ops = TorchOps()  # predicate functions stay exact

    def _clip(self, x: Any) -> Any:
        return self.torch.clamp(x, -BIG, BIG)

    def maximum(self, a: Any, b: Any) -> Any:
        a, b = self._tensors(a, b)
        return self.tau * self.torch.logaddexp(self._clip(a) / self.tau, self._clip(b) / self.tau)

    def minimum(self, a: Any, b: Any) -> Any:
        return -self.maximum(-a if not isinstance(a, float) else -a, -b if not isinstance(b, float) else -b)

    def reduce_max(self, xs: list[Any]) -> Any:
        stacked = self._clip(self.torch.stack(self.torch.broadcast_tensors(*xs)))
        return self.tau * self.torch.logsumexp(stacked / self.tau, dim=0)

    def reduce_min(self, xs: list[Any]) -> Any:
        return -self.reduce_max([-x for x in xs])

    def window_max(self, x: Any, a: int, b: int) -> Any:
        """Windowed log-sum-exp in O(N) and numerically stable: blocks of the window's width
        with prefix and suffix ``logcumsumexp`` (van Herk/Gil-Werman for sums of exponentials;
        a window is the suffix of one block plus the prefix of the next)."""
        torch = self.torch
        width = b - a + 1
        if width == 1:
            return self.shift(x, a, -BIG)
        fill = -BIG / self.tau
        suffix, prefix = self.blocked_scans(self._clip(x) / self.tau, width, fill,
                                            lambda v: torch.logcumsumexp(v, dim=-1))
        n = x.shape[-1]
        k = torch.arange(n, device=x.device)
        # a window starting a block is that block alone: do not count it twice
        prefix = torch.where(k % width == 0, torch.full_like(prefix, fill), prefix)
        return self.shift(self.tau * torch.logaddexp(suffix, prefix), a, -BIG)

    def window_min(self, x: Any, a: int, b: int) -> Any:
        return -self.window_max(-x, a, b)
