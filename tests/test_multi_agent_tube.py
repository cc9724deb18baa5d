"""Multi-agent tubes: L_c bounds each agent's own centre speed; dist keeps a training gradient."""

from __future__ import annotations

import numpy as np
import torch

from pinstt.certify.bounds import evaluate, prove
from pinstt.stl import ir, parse
from pinstt.stl.backend import NUMPY, TorchOps
from pinstt.stl.tube_bounds import predicate_bounds
from pinstt.tube.network import TubeNet


def _two_agent_net() -> TubeNet:
    torch.manual_seed(0)
    return TubeNet(4, 10.0, width=8, depth=1, r_floor=0.2)


def test_speed_is_proven_per_agent() -> None:
    net = _two_agent_net()
    t = np.linspace(0, 10, 20001)
    dc = evaluate(net, t)[2]
    joint = float(np.max(np.linalg.norm(dc, axis=1)))
    each = float(np.max(np.linalg.norm(dc.reshape(-1, 2, 2), axis=2)))
    assert each < joint
    limit = 0.5 * (each + joint)  # between the per-agent and the joint speed
    assert prove(net, "speed", limit, 10.0, groups=2).passed
    assert not prove(net, "speed", limit, 10.0, groups=1).passed
    tight = prove(net, "speed", each * 0.99, 10.0, groups=2)
    assert not tight.passed and tight.status == "counterexample"


def test_dist_keeps_a_gradient_when_balls_overlap() -> None:
    spec = parse("agents a, b : x, y\nhorizon 1\nspec G[0,1] dist(a, b) >= 1")
    pred = next(iter(ir.predicates(spec.formula)))
    c = torch.tensor([[0.0, 0.0, 0.1, 0.0]], requires_grad=True)  # agents 0.1 m apart
    r = torch.tensor([[0.3, 0.3]])  # balls overlap
    b = predicate_bounds(TorchOps(), pred, spec.layout, c, r)
    (-b.hi).sum().backward()  # the lower end of "outside" pushes the agents apart
    assert c.grad is not None and float(c.grad.abs().sum()) > 0
    # the certificate's numpy bound stays the tight one (and is never above the training one)
    tight = predicate_bounds(NUMPY, pred, spec.layout, c.detach().numpy(), r.numpy())
    assert float(tight.hi[0]) <= float(b.hi[0].detach()) + 1e-12
