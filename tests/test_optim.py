"""pinstt's Adam and schedules do torch.optim's arithmetic exactly (so a seed trains the same tube)."""

from __future__ import annotations

import math

import pytest
import torch

from pinstt.tube.optim import Adam, CosineAnnealing, ReduceOnPlateau


def _problem(dtype: torch.dtype) -> tuple[torch.nn.Module, torch.Tensor]:
    torch.manual_seed(3)
    net = torch.nn.Sequential(torch.nn.Linear(1, 8), torch.nn.Tanh(), torch.nn.Linear(8, 2)).to(dtype)
    return net, torch.linspace(-1, 1, 17, dtype=dtype).reshape(-1, 1)


def _loss(net: torch.nn.Module, x: torch.Tensor) -> torch.Tensor:
    return ((net(x) - torch.sin(3 * x)) ** 2).mean()


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_adam_with_plateau_matches_torch_bit_for_bit(dtype: torch.dtype) -> None:
    ours, x = _problem(dtype)
    ref, _ = _problem(dtype)
    opt = Adam(ours.parameters(), lr=0.05)
    sched = ReduceOnPlateau(opt, factor=0.5, patience=2, threshold=1e-3)
    t_opt = torch.optim.Adam(ref.parameters(), lr=0.05)
    t_sched = torch.optim.lr_scheduler.ReduceLROnPlateau(t_opt, factor=0.5, patience=2,
                                                         threshold=1e-3)
    for _ in range(120):
        for net, o in ((ours, opt), (ref, t_opt)):
            o.zero_grad(set_to_none=True)
            _loss(net, x).backward()
            o.step()
        with torch.no_grad():
            sched.step(float(_loss(ours, x)))
            t_sched.step(float(_loss(ref, x)))
        assert opt.lr == t_opt.param_groups[0]["lr"]
    assert opt.lr < 0.05  # the plateau schedule did act
    for a, b in zip(ours.parameters(), ref.parameters()):
        assert torch.equal(a, b)


def test_cosine_annealing_matches_torch() -> None:
    ours, x = _problem(torch.float64)
    ref, _ = _problem(torch.float64)
    opt = Adam(ours.parameters(), lr=0.02)
    sched = CosineAnnealing(opt, 50, eta_min=0.02 * 0.02)
    t_opt = torch.optim.Adam(ref.parameters(), lr=0.02)
    t_sched = torch.optim.lr_scheduler.CosineAnnealingLR(t_opt, 50, eta_min=0.02 * 0.02)
    for _ in range(50):
        for net, o, s in ((ours, opt, sched), (ref, t_opt, t_sched)):
            o.zero_grad(set_to_none=True)
            _loss(net, x).backward()
            o.step()
            s.step()
        assert math.isclose(opt.lr, t_opt.param_groups[0]["lr"], rel_tol=0, abs_tol=0)
    for a, b in zip(ours.parameters(), ref.parameters()):
        assert torch.equal(a, b)
