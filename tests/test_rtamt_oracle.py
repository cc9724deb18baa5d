"""pinstt's robustness equals rtamt's discrete-time offline monitor on random formulas/signals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinstt.stl import ir, parse
from pinstt.stl.printer import format_formula
from pinstt.stl.semantics import robustness, robustness_signal
from stl_strategies import formulas, linear_predicates

rtamt = pytest.importorskip("rtamt", reason="rtamt (the reference monitor) is not installed")

DT = 0.25
LAYOUT = ir.SignalLayout(("x", "y"))
TOL = 1e-9

grid_bound = st.integers(0, 8).map(lambda k: k * DT)
coeff = st.floats(-3, 3, allow_nan=False).filter(lambda v: abs(v) > 1e-3)
leaves = linear_predicates(LAYOUT, coeff, st.floats(-2, 2, allow_nan=False))
oracle_formulas = formulas(leaves, grid_bound, max_leaves=8,
                           ops=("not", "and", "or", "implies", "F", "G", "U"))


def rtamt_text(f: ir.Formula) -> str:
    """``f`` in rtamt's STL syntax, fully parenthesised, bounds in seconds."""
    names = LAYOUT.names()
    if isinstance(f, ir.Linear):
        terms = [repr(f.offset)] + [f"{w!r}*{names[i]}" for i, w in f.weights]
        return f"(({' + '.join(terms)}) >= 0)"
    if isinstance(f, ir.Not):
        return f"(not {rtamt_text(f.arg)})"
    if isinstance(f, (ir.And, ir.Or)):
        op = " and " if isinstance(f, ir.And) else " or "
        return "(" + op.join(rtamt_text(a) for a in f.args) + ")"
    if isinstance(f, ir.Implies):
        return f"({rtamt_text(f.lhs)} implies {rtamt_text(f.rhs)})"
    iv = f"[{f.interval.a!r},{f.interval.b!r}]"
    if isinstance(f, ir.Eventually):
        return f"(eventually{iv} {rtamt_text(f.arg)})"
    if isinstance(f, ir.Always):
        return f"(always{iv} {rtamt_text(f.arg)})"
    if isinstance(f, ir.Until):
        return f"({rtamt_text(f.lhs)} until{iv} {rtamt_text(f.rhs)})"
    raise TypeError(f"no rtamt form for {f!r}")


def rtamt_signal(f: ir.Formula, x: np.ndarray) -> np.ndarray:
    """rtamt's robustness of ``f`` at every sample of ``x`` (N, 2), sampling period DT seconds."""
    spec = rtamt.StlDiscreteTimeSpecification()
    for name in LAYOUT.names():
        spec.declare_var(name, "float")
    spec.unit = "s"
    spec.set_sampling_period(DT, "s", 0.1)
    spec.spec = rtamt_text(f)
    spec.parse()
    data = {"time": [k * DT for k in range(x.shape[0])]}
    data.update({name: x[:, j].tolist() for j, name in enumerate(LAYOUT.names())})
    return np.array([v for _, v in spec.evaluate(data)], dtype=float)


@st.composite
def cases(draw: st.DrawFn) -> tuple[ir.Formula, np.ndarray, int]:
    """A formula, a signal long enough for it, and the number of fully covered samples."""
    f = draw(oracle_formulas)
    need = round(ir.formula_horizon(f) / DT)
    extra = draw(st.integers(2, 8))  # rtamt needs at least two samples
    seed = draw(st.integers(0, 2**32 - 1))
    x = np.random.default_rng(seed).uniform(-2, 2, size=(need + extra, 2))
    return f, x, extra


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cases())
def test_matches_rtamt(case: tuple[ir.Formula, np.ndarray, int]) -> None:
    f, x, valid = case
    ours = robustness_signal(f, LAYOUT, x, DT)
    theirs = rtamt_signal(f, x)
    np.testing.assert_allclose(ours[:valid], theirs[:valid], rtol=0, atol=TOL,
                               err_msg=format_formula(f, LAYOUT))


def test_matches_rtamt_on_a_parsed_spec() -> None:
    spec = parse("signal x, y\nhorizon 3\n"
                 "spec G[0,1] (x >= -1 -> F[0.5,1.5] y >= 0) & (x >= 0 U[0.25,1] y >= 0.5)\n")
    x = np.random.default_rng(7).uniform(-2, 2, size=(13, 2))
    assert abs(robustness(spec, x, DT) - rtamt_signal(spec.formula, x)[0]) <= TOL


def test_until_agrees_with_rtamt_by_hand() -> None:
    # the half-open window [t, t1) of both monitors: value 2 (a closed window would give 1)
    f = parse("signal x, y\nhorizon 1\nspec x >= 0 U[0.5,0.5] y >= 0\n").formula
    x = np.array([[3.0, -5.0], [2.0, 1.0], [-1.0, 4.0], [5.0, 0.0]])
    assert robustness_signal(f, LAYOUT, x, DT)[0] == rtamt_signal(f, x)[0] == 2.0
