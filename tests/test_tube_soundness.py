"""Soundness of the interval tube robustness: its lower bound never exceeds the robustness of
any signal that stays in the tube (sampled directions, fractions, switching between them)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinstt.stl import ir
from pinstt.stl.semantics import robustness_signal
from pinstt.stl.tube_bounds import tube_robustness_signal
from stl_strategies import formulas, layouts, predicates, primitive_shapes

DT = 0.5
small = st.floats(-3, 3, allow_nan=False)
# bounds on the grid: multiples of DT up to 2 s
grid_bounds = st.integers(0, 4).map(lambda k: k * DT)


@st.composite
def tube_cases(draw: st.DrawFn):  # noqa: ANN201 - (formula, layout, c, r, rng seed)
    layout = draw(layouts())
    regions = {f"R{i}": draw(primitive_shapes(layout.agent_dim).filter(_moderate)) for i in range(2)}
    leaves = predicates(layout, regions).filter(_moderate_pred)
    formula = draw(formulas(leaves, bounds=grid_bounds, max_leaves=6))
    n = int(round(ir.formula_horizon(formula) / DT)) + 1 + draw(st.integers(0, 3))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    c = np.cumsum(rng.normal(scale=0.5, size=(n, layout.dim)), axis=0)
    r = np.abs(rng.normal(scale=0.4, size=(n, 1))) + 1e-3
    return formula, layout, c, np.repeat(r, layout.n_agents, axis=1), seed


def _moderate(shape: ir.Shape) -> bool:
    values = [abs(v) for v in np.ravel(getattr(shape, "center", getattr(shape, "normal", [0])))]
    if abs(getattr(shape, "offset", 0.0)) >= 1e3:
        return False  # huge offsets only test float cancellation, not the bounds
    return max(values, default=0.0) < 1e3 and all(
        abs(v) < 1e3 for v in np.ravel(getattr(shape, "half", [getattr(shape, "radius", 1.0)])))


def _moderate_pred(p: ir.Formula) -> bool:
    if isinstance(p, ir.Linear):
        return all(abs(w) < 1e3 for _, w in p.weights) and abs(p.offset) < 1e3
    if isinstance(p, ir.Bearing):
        return abs(p.lo) < 1e3
    return True


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                    HealthCheck.filter_too_much])
@given(tube_cases())
def test_interval_lower_bound_is_below_every_signal_in_the_tube(case) -> None:
    formula, layout, c, r, seed = case
    bounds = tube_robustness_signal(formula, layout, c, r, DT)
    half_open = tube_robustness_signal(formula, layout, c, r, DT, closed_until=False)
    rng = np.random.default_rng(seed)
    n, dim = c.shape
    k, m = layout.n_agents, layout.agent_dim
    for trial in range(40):
        dirs = rng.normal(size=(n, k, m))
        if trial % 3 == 0:  # one direction held for the whole signal
            dirs[:] = dirs[0]
        dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
        frac = 1.0 if trial % 2 else rng.uniform(size=(n, k, 1))
        x = c + (frac * r[:, :, None] * dirs).reshape(n, dim)
        rho = robustness_signal(formula, layout, x, DT)
        valid = n - int(round(ir.formula_horizon(formula) / DT))
        lo, hi = bounds.lo[:valid], bounds.hi[:valid]
        got = rho[:valid]
        finite = np.isfinite(got)
        tol = 1e-9 * np.maximum(1.0, np.abs(got[finite]))  # float rounding of large values
        assert np.all(lo[finite] <= got[finite] + tol)
        assert np.all(got[finite] <= hi[finite] + tol)
        assert np.all(half_open.lo[:valid][finite] <= got[finite] + tol)
    # the closed-window lower end can only be lower than the half-open one
    assert np.all(bounds.lo <= half_open.lo + 1e-12)


def test_ball_bounds_are_exact() -> None:
    """For a ball region the interval is attained: nearest and farthest tube points."""
    layout = ir.SignalLayout(("x", "y"))
    p = ir.InRegion("A", ir.Ball((0.0, 0.0), 1.0))
    c = np.array([[3.0, 0.0], [0.2, 0.0]])
    r = np.array([[0.5], [0.5]])
    b = tube_robustness_signal(p, layout, c, r, 1.0)
    assert np.allclose(b.lo, [1 - 3 - 0.5, 1 - 0.2 - 0.5])
    assert np.allclose(b.hi, [1 - 2.5, 1.0])
