"""Adam and the two learning-rate schedules training uses, without ``torch.optim``.

``torch.optim.Optimizer`` imports ``torch._dynamo`` when it is built (about 1.2 s, more than the
quadrotor's whole training); these few lines do the same arithmetic as torch's single-tensor
Adam on CPU (the path it takes for CPU tensors), op for op, so a seed trains the same tube.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import torch


class Adam:
    """Adam (Kingma & Ba), no weight decay, no amsgrad: ``torch.optim.Adam``'s CPU update."""

    def __init__(self, params: Iterable[torch.Tensor], lr: float, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        self.params = [p for p in params if p.requires_grad]
        self.lr, (self.beta1, self.beta2), self.eps = float(lr), betas, float(eps)
        self.steps = [0 for _ in self.params]
        self.exp_avg = [torch.zeros_like(p, memory_format=torch.preserve_format) for p in self.params]
        self.exp_avg_sq = [torch.zeros_like(p, memory_format=torch.preserve_format)
                           for p in self.params]

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Forget the gradients (``None``, as ``torch.optim`` does by default)."""
        for p in self.params:
            if set_to_none:
                p.grad = None
            elif p.grad is not None:
                p.grad.zero_()

    @torch.no_grad()
    def step(self) -> None:
        """One update of every parameter that has a gradient."""
        for i, p in enumerate(self.params):
            if p.grad is None:
                continue
            grad = p.grad
            self.steps[i] += 1
            step = float(self.steps[i])
            self.exp_avg[i].lerp_(grad, 1 - self.beta1)
            self.exp_avg_sq[i].mul_(self.beta2).addcmul_(grad, grad, value=1 - self.beta2)
            bias_correction1 = 1 - self.beta1 ** step
            bias_correction2 = 1 - self.beta2 ** step
            step_size = self.lr / bias_correction1
            denom = (self.exp_avg_sq[i].sqrt() / bias_correction2 ** 0.5).add_(self.eps)
            p.addcdiv_(self.exp_avg[i], denom, value=-step_size)


class ReduceOnPlateau:
    """Multiply the rate by ``factor`` after more than ``patience`` epochs without a relative
    improvement of ``threshold`` (``torch.optim.lr_scheduler.ReduceLROnPlateau``, mode min)."""

    def __init__(self, opt: Adam, factor: float, patience: int, threshold: float,
                 eps: float = 1e-8) -> None:
        self.opt, self.factor, self.patience = opt, float(factor), int(patience)
        self.threshold, self.eps = float(threshold), float(eps)
        self.best, self.bad_epochs = math.inf, 0

    def step(self, metric: float) -> None:
        """Record this epoch's loss; lower the rate once it has stalled."""
        current = float(metric)
        if current < self.best * (1.0 - self.threshold):
            self.best, self.bad_epochs = current, 0
        else:
            self.bad_epochs += 1
        if self.bad_epochs > self.patience:
            new = self.opt.lr * self.factor
            if self.opt.lr - new > self.eps:
                self.opt.lr = new
            self.bad_epochs = 0


class CosineAnnealing:
    """Cosine decay of the rate from its start to ``eta_min`` over ``t_max`` steps
    (``torch.optim.lr_scheduler.CosineAnnealingLR``'s recursive form, within the first period)."""

    def __init__(self, opt: Adam, t_max: int, eta_min: float) -> None:
        self.opt, self.t_max, self.eta_min, self.epoch = opt, int(t_max), float(eta_min), 0
        self.base = opt.lr

    def step(self) -> None:
        """Advance one step."""
        self.epoch += 1
        k, t_max = self.epoch, self.t_max
        if (k - 1 - t_max) % (2 * t_max) == 0:
            self.opt.lr = self.opt.lr + (self.base - self.eta_min) * (1 - math.cos(math.pi / t_max)) / 2
            return
        self.opt.lr = ((1 + math.cos(math.pi * k / t_max)) / (1 + math.cos(math.pi * (k - 1) / t_max))
                       * (self.opt.lr - self.eta_min) + self.eta_min)
