"""pinstt's robustness equals rtamt's discrete-time offline monitor on random formulas/signals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinstt.stl import ir, parse
from pinstt.stl.printer import format_formula
from pinstt.stl.rtamt_bridge import rtamt_monitor, to_rtamt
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


def rtamt_signal(f: ir.Formula, x: np.ndarray) -> np.ndarray:
    """rtamt's robustness of ``f`` at every sample of ``x`` (N, 2), sampling period DT seconds."""
    return rtamt_monitor(f, LAYOUT, DT)(x)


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


def test_box_regions_translate_to_abs_predicates() -> None:
    spec = parse("signal x, y\nhorizon 2\nregion B = corners([0, -1], [1, 1])\n"
                 "spec F[0,1] B & G[0,2] !B\n")
    assert "abs(x - 0.5) <= 0.5" in to_rtamt(spec.formula, spec.layout)
    x = np.random.default_rng(3).uniform(-2, 2, size=(9, 2))
    ours = robustness(spec, x, DT)
    assert abs(ours - rtamt_monitor(spec.formula, spec.layout, DT)(x)[0]) <= TOL
