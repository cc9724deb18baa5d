"""What the trainer and the verifier both read from a task: the start state and the paper's
Lipschitz constant of Theorem 3.3 (a module of its own, so the verifier never imports the trainer).
"""

from __future__ import annotations

import math

import numpy as np

from pinstt.case.config import CaseConfig
from pinstt.errors import ConfigError
from pinstt.stl import ir

def initial_state(spec: ir.Spec, case: CaseConfig) -> np.ndarray:
    """The declared initial position x0 as a flat (dim,) array."""
    x0 = np.asarray(case.system["initial_state"], dtype=float)
    if x0.shape != (spec.layout.dim,):
        raise ConfigError(f"{case.path}: key 'system.initial_state' has {x0.size} entries but the "
                          f"spec's signal has {spec.layout.dim} ({', '.join(spec.layout.names())})")
    return x0


def theorem_lipschitz(spec: ir.Spec, case: CaseConfig, eps: float, r_bar: float) -> float:
    """The paper's L of Theorem 3.3 (``th:constr``) for the sampled mode's margin eta_hat = -L eps."""
    l_rho = max((ir.predicate_lipschitz(p) for p in ir.predicates(spec.formula)), default=1.0)
    l_rho = 1.0 if not math.isfinite(l_rho) else l_rho
    n = spec.layout.agent_dim
    l_s = math.sqrt(max(n - 1, 1))
    l_mu = l_rho * r_bar * math.sqrt(l_s**2 + 1)
    l_c, l_r = case.tube["L_c"], case.tube["L_r"]
    return max(l_r, math.sqrt(l_mu**2 + l_rho**2 * (l_c + l_r) ** 2))
