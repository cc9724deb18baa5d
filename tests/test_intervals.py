"""The interval algebra every proof uses (pinstt.intervals): each enclosure contains the exact
values at points sampled inside its input intervals, and the round-off factors are Higham's."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pinstt.intervals.activations import (act2_eval, act2_range, act_eval, act_range,
                                          sig_slope_range, sigmoid, slope_range, softplus)
from pinstt.intervals.interval import (abs_range, add_iv, affine_iv, magnitude, mul_iv, scale_iv,
                                      sq_iv)
from pinstt.intervals.roundoff import EPS, U32, U64, dot_gamma, gamma, pad
from pinstt.intervals.taylor import tm_affine, tm_function, tm_mul, tm_range, tm_scale

ends = st.floats(-30.0, 30.0, allow_nan=False)
widths = st.floats(0.0, 8.0, allow_nan=False)
SAMPLES = np.linspace(0.0, 1.0, 257)


def box(lo: float, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A one-element interval and points of it, ends included."""
    return np.array([lo]), np.array([lo + width]), lo + width * SAMPLES


def inside(values: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    return bool(np.all(values >= lo) and np.all(values <= hi))


@settings(max_examples=60, deadline=None)
@given(ends, widths, ends, widths)
def test_products_sums_squares_and_scalings_enclose(a: float, wa: float, b: float,
                                                     wb: float) -> None:
    alo, ahi, x = box(a, wa)
    blo, bhi, y = box(b, wb)
    xx, yy = np.meshgrid(x, y)
    assert inside(xx * yy, *mul_iv(alo, ahi, blo, bhi))
    assert inside(xx + yy, *add_iv(alo, ahi, blo, bhi))
    assert inside(x * x, *sq_iv(alo, ahi))
    assert inside(np.abs(x), *abs_range(alo, ahi))
    assert np.max(np.abs(x)) == magnitude(alo, ahi)[0]
    assert inside(0.5 - 3.0 * x, *scale_iv(-3.0, alo, ahi, 0.5))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), widths)
def test_an_affine_map_encloses(seed: int, width: float) -> None:
    rng = np.random.default_rng(seed)
    w, b = rng.normal(size=(5, 3)), rng.normal(size=5)
    lo = rng.uniform(-3.0, 3.0, size=(1, 3))
    hi = lo + width * rng.uniform(size=(1, 3))
    points = lo + (hi - lo) * rng.uniform(size=(400, 3))
    z_lo, z_hi = affine_iv(lo, hi, w, b)
    assert inside(points @ w.T + b, z_lo, z_hi)


@pytest.mark.parametrize("name", ["tanh", "silu"])
@settings(max_examples=60, deadline=None)
@given(lo=ends, width=widths)
def test_activation_ranges_enclose(name: str, lo: float, width: float) -> None:
    zlo, zhi, z = box(lo, width)
    value, slope = act_eval(name, z)
    assert inside(value, *act_range(name, zlo, zhi))
    assert inside(slope, *slope_range(name, zlo, zhi))
    assert inside(act2_eval(name, z), *act2_range(name, zlo, zhi))
    s = sigmoid(z)
    assert inside(s * (1.0 - s), *pad(*sig_slope_range(zlo, zhi)))


def test_the_activations_are_the_textbook_functions() -> None:
    z = np.linspace(-40.0, 40.0, 801)
    assert np.allclose(sigmoid(z), 1.0 / (1.0 + np.exp(-z)), rtol=1e-15, atol=0.0)
    assert np.allclose(softplus(z), np.log1p(np.exp(-np.abs(z))) + np.maximum(z, 0.0))
    t, dt = act_eval("tanh", z)
    assert np.array_equal(t, np.tanh(z)) and np.allclose(dt, 1.0 / np.cosh(z) ** 2)
    s, ds = act_eval("silu", z)
    assert np.allclose(s, z * sigmoid(z)) and np.allclose(np.gradient(s, z)[1:-1], ds[1:-1],
                                                          atol=2e-3)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(1e-4, 0.5))
def test_taylor_models_enclose_a_tanh_layer(seed: int, rho: float) -> None:
    # x(d) = x0 + x1 d over |d| <= rho, through an affine map, tanh, a product and a scaling
    rng = np.random.default_rng(seed)
    x0, x1 = rng.normal(size=(1, 3)), rng.normal(size=(1, 3))
    w, b = rng.normal(size=(4, 3)), rng.normal(size=4)
    r = np.array([[rho]])
    d = np.linspace(-rho, rho, 401)[:, None]
    x = x0 + x1 * d
    tm = (x0, x1, np.zeros((1, 3)))
    z_tm = tm_affine(tm, w, b, r)
    z = x @ w.T + b
    assert inside(z, *tm_range(z_tm, r))
    zlo, zhi = tm_range(z_tm, r)
    f0, f1 = act_eval("tanh", z_tm[0])
    s_lo, s_hi = slope_range("tanh", zlo, zhi)
    h_tm = tm_function(f0, f1, z_tm, r, s_lo, s_hi, 4.0 / (3.0 * math.sqrt(3.0)))
    h = np.tanh(z)
    assert inside(h, *tm_range(h_tm, r))
    assert inside(h * z, *tm_range(tm_mul(h_tm, z_tm, r), r))
    assert inside(2.0 - 0.5 * h, *tm_range(tm_scale(h_tm, -0.5, 2.0), r))


def test_round_off_factors() -> None:
    assert U64 == EPS / 2 and U32 == 2.0 ** -24
    assert gamma(10, U32) == 10 * U32 / (1 - 10 * U32)
    # the float64 proofs' dot-product factor: twice gamma_{n+2} of the machine epsilon
    for n in (1, 3, 64, 128, 10_000):
        assert dot_gamma(n) == 2.0 * (n + 2) * EPS / (1.0 - (n + 2) * EPS)
    lo, hi = pad(np.array([-1.0, 0.0]), np.array([1.0, 0.0]))
    assert np.all(lo < [-1.0, 0.0]) and np.all(hi > [1.0, 0.0])
