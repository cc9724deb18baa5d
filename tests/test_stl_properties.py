"""Property tests: printer/parser round trip on random IR; algebraic laws of the semantics."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinstt.stl import ir
from pinstt.stl.parser import parse
from pinstt.stl.printer import format_spec
from pinstt.stl.semantics import robustness_signal
from stl_strategies import formulas, intervals, linear_predicates, specs

# ---- round trip ---------------------------------------------------------------------------


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(specs())
def test_print_parse_round_trip(spec: ir.Spec) -> None:
    text = format_spec(spec)
    back = parse(text, "<roundtrip>")
    assert back == spec, text
    assert format_spec(back) == text  # canonical: printing is a fixed point


# ---- semantics laws -----------------------------------------------------------------------

DT = 0.5
LAYOUT = ir.SignalLayout(("x", "y"))
REGIONS = {
    "A": ir.Ball((0.0, 0.0), 1.0),
    "B": ir.Box((0.5, -0.5), (0.5, 1.0)),
}
#: interval bounds on the grid: 0 .. 3 s in steps of DT
grid_bound = st.integers(0, 6).map(lambda k: k * DT)
small = st.floats(-3, 3, allow_nan=False).filter(lambda v: abs(v) > 1e-3)
leaves = st.one_of(
    linear_predicates(LAYOUT, small, st.floats(-2, 2)),
    st.sampled_from([ir.InRegion(n, s) for n, s in REGIONS.items()]),
    st.just(ir.TrueF()), st.just(ir.FalseF()),
)
numeric_formulas = formulas(leaves, grid_bound, max_leaves=6)


@st.composite
def signal_for(draw: st.DrawFn, *fs: ir.Formula) -> tuple[np.ndarray, int]:
    """A random 2-D signal covering the formulas, and the number of valid leading samples."""
    need = max(round(ir.formula_horizon(f) / DT) for f in fs)
    extra = draw(st.integers(1, 6))
    n = need + extra
    seed = draw(st.integers(0, 2**32 - 1))
    x = np.random.default_rng(seed).uniform(-2, 2, size=(n, 2))
    return x, extra


def rho(f: ir.Formula, x: np.ndarray) -> np.ndarray:
    """Robustness at every sample."""
    return robustness_signal(f, LAYOUT, x, DT)


def same_on_prefix(f: ir.Formula, g: ir.Formula, data: st.DataObject) -> None:
    """rho(f) == rho(g) on the samples where both see the whole window."""
    x, valid = data.draw(signal_for(f, g))
    np.testing.assert_array_equal(rho(f, x)[:valid], rho(g, x)[:valid])


LAWS = settings(max_examples=60, deadline=None)


@LAWS
@given(numeric_formulas, st.data())
def test_double_negation(f: ir.Formula, data: st.DataObject) -> None:
    same_on_prefix(ir.Not(ir.Not(f)), f, data)


@LAWS
@given(numeric_formulas, intervals(grid_bound), st.data())
def test_eventually_is_true_until(f: ir.Formula, i: ir.Interval, data: st.DataObject) -> None:
    same_on_prefix(ir.Eventually(i, f), ir.Until(i, ir.TrueF(), f), data)


@LAWS
@given(numeric_formulas, intervals(grid_bound), st.data())
def test_always_is_not_eventually_not(f: ir.Formula, i: ir.Interval, data: st.DataObject) -> None:
    same_on_prefix(ir.Always(i, f), ir.Not(ir.Eventually(i, ir.Not(f))), data)


@LAWS
@given(numeric_formulas, numeric_formulas, st.data())
def test_de_morgan(f: ir.Formula, g: ir.Formula, data: st.DataObject) -> None:
    same_on_prefix(ir.Not(ir.And((f, g))), ir.Or((ir.Not(f), ir.Not(g))), data)
    same_on_prefix(ir.Not(ir.Or((f, g))), ir.And((ir.Not(f), ir.Not(g))), data)


@LAWS
@given(numeric_formulas, st.lists(grid_bound, min_size=3, max_size=3).map(sorted), st.data())
def test_eventually_splits(f: ir.Formula, abc: list[float], data: st.DataObject) -> None:
    a, b, c = abc
    whole = ir.Eventually(ir.Interval(a, c), f)
    split = ir.Or((ir.Eventually(ir.Interval(a, b), f), ir.Eventually(ir.Interval(b, c), f)))
    same_on_prefix(whole, split, data)


@LAWS
@given(numeric_formulas, numeric_formulas, st.data())
def test_implication_is_not_or(f: ir.Formula, g: ir.Formula, data: st.DataObject) -> None:
    same_on_prefix(ir.Implies(f, g), ir.Or((ir.Not(f), g)), data)
