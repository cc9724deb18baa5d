"""Feasibility conditions of the controller (paper ``eqn:feas1``, ``eqn:feas2``).

Each check returns ``Check(passed, margin, detail)``: ``margin`` is available minus required
(>= 0 iff passed; the smallest over axes for per-axis conditions) and ``detail`` is a JSON-able
dict of every term, so a certificate can list them.

Passing ``psi`` gives the strict form: Stage I reaches only ``Psi(1) * vbar`` at the tube
boundary and Stage II only ``Psi(1) * taubar`` at the funnel boundary (e.g. tanh(5) = 0.99991
for the paper's tanh(5 x^3)), so the available side is scaled by Psi(1). Without ``psi`` the
conditions are the paper's as printed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from pinstt.certify.psi import Psi
from pinstt.errors import ConfigError

ArrayLike = float | Sequence[float] | np.ndarray


class Check(NamedTuple):
    """Outcome of one feasibility condition."""

    passed: bool
    margin: float
    detail: dict[str, Any]


def _axes(value: ArrayLike, name: str, dim: int | None = None) -> np.ndarray:
    """A (dim,) float array from a scalar or per-axis sequence, refusing non-finite values."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: expected a finite scalar or per-axis list, got {value!r}")
    if dim is not None and arr.shape[0] not in (1, dim):
        raise ConfigError(f"{name}: expected 1 or {dim} values, got {arr.shape[0]}")
    return np.broadcast_to(arr, (dim,)).copy() if dim is not None else arr


def _scale(psi: Psi | None) -> float:
    """Fraction of a bound the controller reaches at an error's limit: Psi(1), or 1 (paper)."""
    return 1.0 if psi is None else float(psi.at_one)


def check_velocity(v_bar: float, L_c: float, L_r: float, p_v: ArrayLike,
                   psi: Psi | None = None, d_bar: float = 0.0) -> Check:
    """Eq. feas1: ``vbar >= L_c + L_r + ||p_v||`` (vbar scaled by Psi(1) if psi is given).

    ``d_bar`` bounds ||d1||, a disturbance acting on the position rate (x' = v + d1, paper
    Eq. omni); it adds to the requirement the same way ||p_v|| does (0 in the paper's EL model).
    """
    p = _axes(p_v, "controller.p_v")
    available = _scale(psi) * float(v_bar)
    required = float(L_c) + float(L_r) + float(np.linalg.norm(p)) + float(d_bar)
    margin = available - required
    return Check(bool(margin >= 0), margin, {
        "condition": "eqn:feas1", "v_bar": float(v_bar), "available": available,
        "L_c": float(L_c), "L_r": float(L_r), "norm_p_v": float(np.linalg.norm(p)),
        "d_bar": float(d_bar),
        "required": required, "strict_psi": psi.to_config() if psi is not None else None})


def feas2_terms(*, p_v: ArrayLike, q_v: ArrayLike, mu_v: ArrayLike, a_r_bar: ArrayLike,
                w_bar: ArrayLike = 0.0, m_lo: float = 1.0, m_i: float = 1.0,
                V_lo: ArrayLike = 0.0, V_hi: ArrayLike = 0.0, dim: int) -> dict[str, np.ndarray]:
    """The per-axis terms of Eq. feas2's right-hand side, each (dim,)."""
    if not m_lo > 0:
        raise ConfigError(f"m_lo: the inertia bound must be > 0, got {m_lo!r}")
    p, q, mu = (_axes(v, n, dim) for v, n in ((p_v, "controller.p_v"), (q_v, "controller.q_v"),
                                              (mu_v, "controller.mu_v")))
    drift = np.maximum(-_axes(V_lo, "V_lo", dim), _axes(V_hi, "V_hi", dim))
    return {"drift": drift, "disturbance": float(m_i) * _axes(w_bar, "w_bar", dim),
            "funnel_rate": mu * (p - q), "a_r_bar": _axes(a_r_bar, "controller.a_r_bar", dim)}


def check_input(tau_bar: ArrayLike, *, p_v: ArrayLike, q_v: ArrayLike, mu_v: ArrayLike,
                a_r_bar: ArrayLike, w_bar: ArrayLike = 0.0, m_lo: float = 1.0, m_i: float = 1.0,
                V_lo: ArrayLike = 0.0, V_hi: ArrayLike = 0.0, psi: Psi | None = None) -> Check:
    """Eq. feas2 per axis: ``taubar >= (max(-V_lo, V_hi) + m_i wbar + mu_v (p_v - q_v) + abar_r)
    / m_lo`` (taubar scaled by Psi(1) if psi is given). Double integrator: m_lo = m_i = 1, V = 0.
    """
    tau = _axes(tau_bar, "system.acceleration_limit")
    terms = feas2_terms(p_v=p_v, q_v=q_v, mu_v=mu_v, a_r_bar=a_r_bar, w_bar=w_bar, m_lo=m_lo,
                        m_i=m_i, V_lo=V_lo, V_hi=V_hi, dim=tau.shape[0])
    required = sum(terms.values()) / float(m_lo)
    available = _scale(psi) * tau
    margins = available - required
    return Check(bool(np.all(margins >= 0)), float(np.min(margins)), {
        "condition": "eqn:feas2", "tau_bar": tau.tolist(), "available": available.tolist(),
        "m_lo": float(m_lo), "m_i": float(m_i),
        **{name: value.tolist() for name, value in terms.items()},
        "required": required.tolist(), "margin_per_axis": margins.tolist(),
        "strict_psi": psi.to_config() if psi is not None else None})


def max_disturbance(tau_bar: ArrayLike, *, p_v: ArrayLike, q_v: ArrayLike, mu_v: ArrayLike,
                    a_r_bar: ArrayLike, m_lo: float = 1.0, m_i: float = 1.0,
                    V_lo: ArrayLike = 0.0, V_hi: ArrayLike = 0.0,
                    psi: Psi | None = None) -> np.ndarray:
    """(p,) largest disturbance bound wbar for which Eq. feas2 still holds (negative: none)."""
    tau = _axes(tau_bar, "system.acceleration_limit")
    terms = feas2_terms(p_v=p_v, q_v=q_v, mu_v=mu_v, a_r_bar=a_r_bar, w_bar=0.0, m_lo=m_lo,
                        m_i=m_i, V_lo=V_lo, V_hi=V_hi, dim=tau.shape[0])
    return (float(m_lo) * _scale(psi) * tau - sum(terms.values())) / float(m_i)
