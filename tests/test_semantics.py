"""Hand-computed robustness values for every operator and predicate; signal checks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinstt.errors import TrajectoryError
from pinstt.stl import parse
from pinstt.stl.semantics import robustness, robustness_signal

INF = math.inf


def spec1(formula: str, *, signal: str = "x, y", horizon: float = 10, regions: str = ""):
    """A spec over ``signal`` with the given regions and formula."""
    return parse(f"signal {signal}\nhorizon {horizon}\n{regions}\nspec {formula}\n")


def rho_all(spec, x, dt: float = 1.0) -> np.ndarray:
    """Robustness at every sample of ``x`` (N, dim)."""
    return robustness_signal(spec.formula, spec.layout, np.asarray(x, dtype=float), dt)


def two(xs, ys) -> np.ndarray:
    """A 2-D signal from its component lists."""
    return np.column_stack([xs, ys]).astype(float)


# ---- Boolean operators -------------------------------------------------------------------

X = two([3, 0, 1.5], [-1, 2, 0.5])  # p := x >= 1 -> [2, -1, 0.5]; q := y >= 0 -> [-1, 2, 0.5]


@pytest.mark.parametrize("formula, expected", [
    ("x >= 1", [2, -1, 0.5]),
    ("x - 2*y >= 1", [4, -5, -0.5]),            # x - 2y - 1
    ("2*x <= y + 1", [-6, 3, -1.5]),            # y + 1 - 2x
    ("!(x >= 1)", [-2, 1, -0.5]),
    ("x >= 1 & y >= 0", [-1, -1, 0.5]),
    ("x >= 1 | y >= 0", [2, 2, 0.5]),
    ("x >= 1 -> y >= 0", [-1, 2, 0.5]),          # max(-p, q)
    ("x >= 1 <-> y >= 0", [-1, -1, 0.5]),        # min(max(-p, q), max(p, -q))
    ("not x >= 1 or y >= 0 and true", [-1, 2, 0.5]),
    ("true", [INF, INF, INF]),
    ("false", [-INF, -INF, -INF]),
    ("x >= 1 & true", [2, -1, 0.5]),
    ("x >= 1 | false", [2, -1, 0.5]),
])
def test_boolean(formula: str, expected: list[float]) -> None:
    np.testing.assert_allclose(rho_all(spec1(formula), X), expected, rtol=0, atol=1e-12)


def test_iff_by_hand() -> None:
    # p = 2, q = -1: min(max(-2, -1), max(2, 1)) = -1
    s = spec1("x >= 0 <-> y >= 0")
    assert rho_all(s, two([2], [-1]))[0] == -1.0


# ---- temporal operators (dt = 1) ----------------------------------------------------------

P = two([0, 1, 5, 2, 0, 0], [0] * 6)  # p := x >= 1 -> h = [-1, 0, 4, 1, -1, -1]


def test_eventually() -> None:
    r = rho_all(spec1("F[1,2] x >= 1"), P)
    np.testing.assert_array_equal(r[:4], [4, 4, 1, -1])


def test_always() -> None:
    r = rho_all(spec1("G[1,2] x >= 1"), P)
    np.testing.assert_array_equal(r[:4], [0, 1, -1, -1])


def test_point_interval() -> None:
    np.testing.assert_array_equal(rho_all(spec1("F[2,2] x >= 1"), P)[:4], [4, 1, -1, -1])
    np.testing.assert_array_equal(rho_all(spec1("G[0,0] x >= 1"), P), [-1, 0, 4, 1, -1, -1])


def test_nested_eventually_always() -> None:
    # G[0,1] p = [-1, 0, 1, -1, -1]; F[0,2] of it at 0 = max(-1, 0, 1) = 1
    assert rho_all(spec1("F[0,2] G[0,1] x >= 1"), P)[0] == 1.0


def test_until_with_positive_lower_bound() -> None:
    # f = x, g = y: rho(t) = max_{j in [t+1, t+2]} min(g[j], min_{i in [t, j)} f[i])
    x = two([3, 2, -1, 5, 1], [-5, 1, 4, 0, 2])
    r = rho_all(spec1("x >= 0 U[1,2] y >= 0"), x)
    # t=0: j=1 -> min(1, 3) = 1; j=2 -> min(4, 3, 2) = 2            => 2
    # t=1: j=2 -> min(4, 2) = 2;  j=3 -> min(0, 2, -1) = -1          => 2
    # t=2: j=3 -> min(0, -1) = -1; j=4 -> min(2, -1, 5) = -1         => -1
    np.testing.assert_array_equal(r[:3], [2, 2, -1])


def test_until_window_is_half_open() -> None:
    # with a closed window [t, t1] the value at 0 would be min(4, 3, 2, -1) vs 1 -> 1, not 2
    x = two([3, 2, -1, 5], [-5, 1, 4, 0])
    assert rho_all(spec1("x >= 0 U[2,2] y >= 0"), x)[0] == 2.0


def test_until_zero_lower_bound() -> None:
    # t=0: j=0 -> g0 = -5; j=1 -> min(1, 3) = 1; j=2 -> min(4, 3, 2) = 2 => 2
    x = two([3, 2, -1, 5], [-5, 1, 4, 0])
    assert rho_all(spec1("x >= 0 U[0,2] y >= 0"), x)[0] == 2.0
    # the right operand at t itself needs no left operand: f = -9 everywhere, g0 = 1
    assert rho_all(spec1("x >= 0 U[0,2] y >= 0"), two([-9, -9, -9], [1, -3, -3]))[0] == 1.0


def test_until_with_sampling_period() -> None:
    # dt = 0.5: U[0.5, 1] is U over steps [1, 2]
    x = two([3, 2, -1, 5, 1], [-5, 1, 4, 0, 2])
    r = robustness_signal(spec1("x >= 0 U[0.5,1] y >= 0").formula, spec1("true").layout, x, 0.5)
    assert r[0] == 2.0


def test_implication_of_temporal() -> None:
    # S -> F[0,1] T: not in S at 0 (h = -1) -> max(1, ...) >= 1
    s = spec1("x >= 1 -> F[0,1] y >= 0")
    assert rho_all(s, two([0, 0], [-3, -2]))[0] == 1.0
    assert rho_all(s, two([5, 0], [-3, -2]))[0] == -2.0


# ---- region and multi-agent predicates ---------------------------------------------------


@pytest.mark.parametrize("region, point, expected", [
    ("ball([0, 0], 1)", (3, 4), -4.0),                       # 1 - 5
    ("ball([1, 1], 2)", (1, 1), 2.0),
    ("box([0, 0], [1, 2])", (0.5, 3), -1.0),                 # min(1 - 0.5, 2 - 3)
    ("box([0, 0], 1)", (0.25, -0.5), 0.5),                   # cube: min(0.75, 0.5)
    ("corners([0, -1], [0.9, -0.5])", (0.45, -0.75), 0.25),  # centre of Red: min(0.45, 0.25)
    ("halfspace([3, 4], 10)", (0, 0), 2.0),                  # (10 - 0) / 5
    ("halfspace([3, 4], 10)", (2, 2), -0.8),                 # (10 - 14) / 5
    ("ball([0, 0], 1) | ball([5, 0], 1)", (4, 0), 0.0),      # max(-3, 0)
])
def test_region_signed_distance(region: str, point: tuple[float, float], expected: float) -> None:
    s = spec1("A", regions=f"region A = {region}")
    assert rho_all(s, two([point[0]], [point[1]]))[0] == pytest.approx(expected, abs=1e-12)


def test_cylinder() -> None:
    s = spec1("O", signal="x, y, z", regions="region O = cylinder(z, [1, 1], 0.5)")
    x = np.array([[1.0, 2.0, 100.0], [1.0, 1.25, -7.0]])
    np.testing.assert_allclose(rho_all(s, x), [-0.5, 0.25], atol=1e-12)
    s = spec1("O", signal="x, y, z", regions="region O = cylinder(x, [0, 0], 1)")
    assert rho_all(s, np.array([[50.0, 0.6, 0.8]]))[0] == pytest.approx(0.0, abs=1e-12)


def agents(formula: str, regions: str = ""):
    """A two-agent planar spec."""
    return parse(f"agents a1, a2 : x, y\nhorizon 1\n{regions}\nspec {formula}\n")


def test_agent_in_region() -> None:
    s = agents("a2 in A", "region A = ball([0, 0], 1)")
    assert rho_all(s, np.array([[0.0, 0.0, 3.0, 4.0]]))[0] == pytest.approx(-4.0)
    s = agents("a1 in ball([0, 0], 1)")
    assert rho_all(s, np.array([[0.0, 0.5, 3.0, 4.0]]))[0] == pytest.approx(0.5)


def test_relative_and_distance() -> None:
    x = np.array([[0.0, 0.0, -1.0, 1.3]])  # a2 - a1 = (-1, 1.3)
    assert rho_all(agents("rel(a2, a1) in ball([-1, 1], 0.5)"), x)[0] == pytest.approx(0.2)
    x = np.array([[0.0, 0.0, 3.0, 4.0]])   # |a1 - a2| = 5
    assert rho_all(agents("dist(a1, a2) >= 0.2"), x)[0] == pytest.approx(4.8)
    assert rho_all(agents("dist(a1, a2) <= 6"), x)[0] == pytest.approx(1.0)


@pytest.mark.parametrize("offset, interval, expected", [
    ((-1.0, 1.0), "[3*pi/4 - 0.1, 3*pi/4 + 0.1]", 0.1),
    ((-1.0, 0.0), "[pi - 0.1, pi + 0.1]", 0.1),
    ((-1.0, -1e-12), "[pi - 0.1, pi + 0.1]", 0.1),     # angle ~ -pi wraps onto pi
    ((-1.0, -1.0), "[-3*pi/4 - 0.1, -3*pi/4 + 0.1]", 0.1),
    ((0.0, 1.0), "[pi - 0.1, pi + 0.1]", 0.1 - math.pi / 2),
    ((-1.0, 1.0), "[0, pi]", math.pi / 4),              # 3pi/4 against the middle pi/2
])
def test_bearing(offset: tuple[float, float], interval: str, expected: float) -> None:
    s = agents(f"bearing(a2, a1) in {interval}")
    x = np.array([[2.0, 3.0, 2.0 + offset[0], 3.0 + offset[1]]])
    assert rho_all(s, x)[0] == pytest.approx(expected, abs=1e-9)


# ---- robustness(): value at t = 0, batches, signal checks --------------------------------


def test_robustness_at_zero_and_batches() -> None:
    s = spec1("F[1,2] x >= 1", horizon=2)
    assert robustness(s, P[:3], 1.0) == 4.0
    batch = np.stack([P[:3], -P[:3]])
    np.testing.assert_array_equal(robustness(s, batch, 1.0), [4.0, -2.0])  # -x: h = [-1, -2, -6]


def test_signal_too_short() -> None:
    s = spec1("F[0,5] x >= 1", horizon=5)
    with pytest.raises(TrajectoryError, match=r"signal covers 2 s but the formula needs 5 s \(6 samples"):
        robustness(s, np.zeros((3, 2)), 1.0)
    assert robustness(s, np.zeros((6, 2)), 1.0) == -1.0  # exactly long enough


def test_signal_wrong_width() -> None:
    s = spec1("x >= 1")
    with pytest.raises(TrajectoryError, match="signal has 3 components but the spec declares 2"):
        robustness(s, np.zeros((4, 3)), 1.0)


def test_bound_not_multiple_of_dt() -> None:
    s = spec1("F[0,0.25] x >= 1", horizon=1)
    with pytest.raises(TrajectoryError, match="interval bound 0.25 s is not a multiple of the sampling"):
        robustness(s, np.zeros((10, 2)), 0.1)


@pytest.mark.parametrize("seed", range(5))
def test_numpy_windows_equal_brute_force(seed: int) -> None:
    """The O(N) van Herk windows (no scipy) against the direct min/max of every window."""
    from pinstt.stl.backend import NumpyOps

    rng = np.random.default_rng(seed)
    for _ in range(40):
        n = int(rng.integers(1, 50))
        x = rng.normal(size=(int(rng.integers(1, 4)), n))
        x[rng.random(x.shape) < 0.1] = np.inf  # infinities (e.g. `true`) stay exact
        a = int(rng.integers(0, 8))
        b = a + int(rng.integers(0, 30))
        for window, reduce, fill in ((NumpyOps.window_max, np.max, -np.inf),
                                     (NumpyOps.window_min, np.min, np.inf)):
            want = np.full_like(x, fill)
            for k in range(n):
                seg = x[:, k + a: k + b + 1]
                if seg.shape[-1]:
                    want[:, k] = reduce(seg, axis=-1)
            assert np.array_equal(window(x, a, b), want)
