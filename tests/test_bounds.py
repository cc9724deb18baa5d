"""Continuous-time interval bounds of the tube network and the bisection prover."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinstt.certify.bounds import evaluate, net_params, network_bounds, prove
from pinstt.tube.network import TubeNet

torch.set_num_threads(1)

#: the reference evaluation is float64 too; allow its own round-off
REF_TOL = 1e-11


def _net(seed: int, *, dim: int = 2, width: int = 16, depth: int = 2, activation: str = "tanh",
         t_final: float = 10.0, scale: float = 1.0, r_floor: float = 0.1) -> TubeNet:
    """A random tube network with weights multiplied by ``scale``."""
    torch.manual_seed(seed)
    net = TubeNet(dim, t_final, width, depth, activation, r_floor=r_floor,
                  c_offset=np.linspace(-1, 1, dim), c_scale=np.linspace(2.0, -1.5, dim),
                  r_scale=0.7)
    with torch.no_grad():
        for layer in net.hidden:
            layer.weight.mul_(scale)
            layer.bias.mul_(scale)
    return net


def _dense_check(net: TubeNet, t_lo: np.ndarray, t_hi: np.ndarray, per_cell: int = 201) -> None:
    """Every densely evaluated point of every cell lies inside that cell's bounds."""
    b = network_bounds(net, t_lo, t_hi)
    u = np.linspace(0.0, 1.0, per_cell)
    for k in range(t_lo.size):
        t = t_lo[k] + u * (t_hi[k] - t_lo[k])
        c, r, dc, dr = evaluate(net, t)

        def inside(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
            """All of x within [lo, hi] up to the reference round-off."""
            tol = REF_TOL * (1.0 + np.abs(x))
            return bool(np.all(x >= lo - tol) and np.all(x <= hi + tol))

        assert inside(c, b.c_lo[k], b.c_hi[k]), k
        assert inside(dc, b.dc_lo[k], b.dc_hi[k]), k
        assert inside(r, b.r_lo[k], b.r_hi[k]), k
        assert inside(dr, b.dr_lo[k], b.dr_hi[k]), k
        speed = np.linalg.norm(dc, axis=1)
        assert np.all(speed <= b.speed_upper()[k] + REF_TOL * (1 + speed)), k
        assert np.all(np.abs(dr) <= b.radius_rate_upper()[k] + REF_TOL * (1 + np.abs(dr))), k


def test_evaluate_matches_torch_float64() -> None:
    """The numpy float64 evaluation is the network's own formula."""
    for act in ("tanh", "silu"):
        net = _net(0, dim=3, depth=3, activation=act)
        t = np.linspace(0.0, 10.0, 97)
        ours = evaluate(net, t)
        with torch.no_grad():
            ref = net.double()(torch.from_numpy(t))
        for a, b in zip(ours, ref):
            np.testing.assert_allclose(a, b.numpy(), rtol=0, atol=1e-13)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), dim=st.integers(1, 3), width=st.integers(1, 12),
       depth=st.integers(1, 3), activation=st.sampled_from(["tanh", "silu"]),
       scale=st.floats(0.1, 12.0), t_final=st.floats(0.5, 60.0),
       cuts=st.lists(st.floats(0.0, 1.0), min_size=2, max_size=9))
def test_network_bounds_sound(seed: int, dim: int, width: int, depth: int, activation: str,
                              scale: float, t_final: float, cuts: list[float]) -> None:
    """Bounds contain the network over random cells, for random nets of both activations."""
    net = _net(seed, dim=dim, width=width, depth=depth, activation=activation,
               t_final=t_final, scale=scale)
    edges = np.sort(np.asarray(cuts)) * t_final
    _dense_check(net, edges[:-1], edges[1:], per_cell=101)


@pytest.mark.parametrize("activation", ["tanh", "silu"])
def test_network_bounds_sound_saturated(activation: str) -> None:
    """Large weights (saturation, silu's minimum and slope extrema inside cells) stay sound."""
    net = _net(3, dim=2, width=24, depth=3, activation=activation, scale=6.0)
    for n in (1, 7, 64, 500):
        edges = np.linspace(0.0, 10.0, n + 1)
        _dense_check(net, edges[:-1], edges[1:], per_cell=max(21, 2000 // n))


def test_degenerate_cells_are_points() -> None:
    """A zero-width cell gives (almost) exactly the point value."""
    net = _net(5, dim=2, depth=3)
    t = np.array([0.0, 3.3, 10.0])
    b = network_bounds(net, t, t)
    c, r, dc, dr = evaluate(net, t)
    for lo, hi, x in ((b.c_lo, b.c_hi, c), (b.dc_lo, b.dc_hi, dc), (b.r_lo, b.r_hi, r),
                      (b.dr_lo, b.dr_hi, dr)):
        assert np.all(lo <= x + REF_TOL) and np.all(x <= hi + REF_TOL)
        assert np.all(hi - lo < 1e-12)


def test_bounds_tighten_to_second_order() -> None:
    """Halving the cells shrinks the overestimate of the speed bound by about four."""
    net = _net(11, dim=3, width=32, depth=3, activation="silu", scale=2.0)
    t = np.linspace(0.0, 10.0, 40_001)
    true_max = np.linalg.norm(evaluate(net, t)[2], axis=1).max()
    over = []
    for n in (64, 128, 256):
        edges = np.linspace(0.0, 10.0, n + 1)
        over.append(network_bounds(net, edges[:-1], edges[1:]).speed_upper().max() - true_max)
    assert over[0] > 0 and over[1] > 0 and over[2] > 0
    assert over[1] < over[0] / 3 and over[2] < over[1] / 3


def test_network_bounds_rejects_bad_cells() -> None:
    """Cells must be 1-D, finite and ordered."""
    net = _net(0)
    with pytest.raises(ValueError):
        network_bounds(net, np.array([1.0]), np.array([0.0]))
    with pytest.raises(ValueError):
        network_bounds(net, np.array([0.0, 1.0]), np.array([1.0]))
    with pytest.raises(ValueError):
        network_bounds(net, np.array([np.nan]), np.array([1.0]))


# --- prove --------------------------------------------------------------------------------


def _dense(net: TubeNet, t_final: float, n: int = 50_001) -> tuple[np.ndarray, ...]:
    """(t, speed, |dr|, r) on a dense grid."""
    t = np.linspace(0.0, t_final, n)
    _, r, dc, dr = evaluate(net, t)
    return t, np.linalg.norm(dc, axis=1), np.abs(dr), r


@pytest.mark.parametrize("activation", ["tanh", "silu"])
def test_prove_passes_smooth_net(activation: str) -> None:
    """With loose limits every check is proven; the bound brackets the sampled worst case."""
    net = _net(1, dim=3, width=64, depth=2, activation=activation, t_final=20.0)
    _, speed, rate, r = _dense(net, 20.0)
    for check, limit, worst in (("speed", 1.2 * speed.max(), speed.max()),
                                ("radius_rate", 1.2 * rate.max(), rate.max())):
        res = prove(net, check, limit, 20.0)
        assert res.passed and res.status == "proven" and res.counterexample_t is None
        assert worst - 1e-12 <= res.proven <= limit
        assert res.margin == pytest.approx(limit - res.proven)
        assert res.observed <= res.proven
        assert res.cells >= 64 and res.cell_lo.size == res.cells
        np.testing.assert_allclose(res.cell_lo[1:], res.cell_hi[:-1])
        assert res.cell_lo[0] == 0.0 and res.cell_hi[-1] == 20.0
    res = prove(net, "radius_min", 0.9 * r.min(), 20.0)
    assert res.passed and res.proven <= r.min() + 1e-12
    assert res.margin == pytest.approx(res.proven - 0.9 * r.min())


def test_prove_tight_limit_is_fast() -> None:
    """A 1 % margin on a 2x64 net is proven with few cells, quickly."""
    import time

    net = _net(2, dim=3, width=64, depth=2, t_final=30.0, scale=3.0)
    _, speed, _, _ = _dense(net, 30.0)
    start = time.perf_counter()
    res = prove(net, "speed", 1.01 * speed.max(), 30.0)
    elapsed = time.perf_counter() - start
    assert res.passed, res
    assert elapsed < 2.0  # typically ~20 ms; generous for a shared machine


def _spike_net(t_final: float = 10.0, *, t0: float = 6.1234, sharp: float = 2000.0) -> TubeNet:
    """A smooth net plus one very steep tanh neuron: a narrow speed spike and radius dip near t0."""
    net = _net(4, dim=2, width=8, depth=1, t_final=t_final, scale=0.3)
    s0 = 2.0 * t0 / t_final - 1.0
    with torch.no_grad():
        layer = net.hidden[0]
        layer.weight[0, 0], layer.bias[0] = sharp, -sharp * s0  # step of width ~1/sharp
        layer.weight[1, 0], layer.bias[1] = sharp, -sharp * (s0 + 4.0 / sharp)
        net.head.weight[:, 0:2] = 0.0
        net.head.weight[0, 0] = 0.01  # centre: a small, steep step -> speed spike
        net.head.weight[2, 0], net.head.weight[2, 1] = -3.0, 3.0  # radius: a narrow dip
    return net


def test_prove_finds_speed_spike() -> None:
    """A spike missed by the initial grid is found by bisection and reported as a counterexample."""
    net = _spike_net()
    t, speed, _, _ = _dense(net, 10.0, 2_000_001)
    base = speed[np.abs(t - 6.1234) > 0.1].max()
    limit = 0.5 * speed.max()
    assert limit > 3 * base  # the spike is what violates
    coarse = np.linalg.norm(evaluate(net, np.linspace(0, 10, 129))[2], axis=1)
    assert coarse.max() < limit  # the initial cell ends and midpoints do not see it
    res = prove(net, "speed", limit, 10.0)
    assert not res.passed and res.status == "counterexample"
    assert res.counterexample_t is not None and abs(res.counterexample_t - 6.1234) < 0.02
    v = np.linalg.norm(evaluate(net, np.array([res.counterexample_t]))[2], axis=1)[0]
    assert v > limit
    assert res.proven >= v and res.margin < 0


def test_prove_finds_radius_dip() -> None:
    """A narrow dip of r below r_d is found."""
    net = _spike_net()
    t, _, _, r = _dense(net, 10.0, 2_000_001)
    outside = r[np.abs(t - 6.1234) > 0.1].min()
    r_d = 0.5 * (outside + r.min())
    res = prove(net, "radius_min", r_d, 10.0)
    assert not res.passed and res.status == "counterexample"
    assert abs(res.counterexample_t - 6.1234) < 0.02
    assert evaluate(net, np.array([res.counterexample_t]))[1][0] < r_d
    assert res.margin < 0 and res.proven <= r.min() + 1e-12


def test_prove_radius_rate_counterexample() -> None:
    """The radius rate check also reports a violating time."""
    net = _spike_net()
    _, _, rate, _ = _dense(net, 10.0, 2_000_001)
    res = prove(net, "radius_rate", 0.5 * rate.max(), 10.0)
    assert res.status == "counterexample"
    assert abs(evaluate(net, np.array([res.counterexample_t]))[3][0]) > 0.5 * rate.max()


def test_prove_inconclusive_when_budget_spent() -> None:
    """A limit just above the true worst case with a tiny budget is inconclusive, not a pass."""
    net = _net(6, dim=2, width=32, depth=3, t_final=10.0, scale=2.0)
    _, speed, _, _ = _dense(net, 10.0)
    res = prove(net, "speed", speed.max() * (1 + 1e-9), 10.0, max_cells=100)
    assert not res.passed and res.status == "inconclusive"
    assert res.counterexample_t is None
    assert res.proven > res.required and res.margin < 0
    lo, hi = res.worst_cell
    assert 0.0 <= lo < hi <= 10.0


def test_prove_tolerance_slack() -> None:
    """``tol`` accepts a bound within tol of the limit."""
    net = _net(7, dim=2, t_final=5.0)
    _, speed, _, _ = _dense(net, 5.0)
    limit = 0.999 * speed.max()
    assert prove(net, "speed", limit, 5.0).status == "counterexample"
    res = prove(net, "speed", limit, 5.0, tol=0.01 * speed.max())
    assert res.passed and -0.01 * speed.max() <= res.margin < 0


def test_prove_rejects_bad_arguments() -> None:
    """Unknown checks and bad limits are refused."""
    net = _net(0)
    with pytest.raises(ValueError, match="unknown check"):
        prove(net, "velocity", 1.0, 10.0)
    with pytest.raises(ValueError):
        prove(net, "speed", float("nan"), 10.0)
    with pytest.raises(ValueError):
        prove(net, "speed", 1.0, 0.0)
    with pytest.raises(ValueError):
        prove(net, "speed", 1.0, 10.0, max_cells=10, initial_cells=64)
    assert net_params(net) is not None
