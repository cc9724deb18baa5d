"""Unit tests: Psi, the two-stage controller (hand-computed values), feasibility conditions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pinstt.certify.psi import make_psi
from pinstt.control.controller import (Funnel, TwoStageController, controller_from_config,
                                       funnel_input, reference_velocity)
from pinstt.control.feasibility import check_input, check_velocity, max_disturbance
from pinstt.errors import ConfigError
from pinstt.control.loop import Measurement, TubeSample

QUAD = {"psi": {"kind": "tanh_cubic", "gain": 5}, "law": "paper", "p_v": 0.4, "q_v": 0.002, "mu_v": 2.0,
        "a_r_bar": 2.5}


def quad_controller(dim: int = 3) -> TwoStageController:
    return controller_from_config(QUAD, velocity_limit=np.full(dim, 2.0),
                                  input_limit=np.full(dim, 4.0))


# ---------------------------------------------------------------------------------- Psi

def test_psi_default_is_papers_tanh_cubic() -> None:
    psi = make_psi()
    assert psi.kind == "tanh_cubic" and psi.gain == 5.0
    assert psi(0.5) == pytest.approx(math.tanh(5 * 0.125))
    assert psi.scalar(-0.5) == pytest.approx(-math.tanh(5 * 0.125))
    assert psi.at_one == pytest.approx(math.tanh(5.0))


@pytest.mark.parametrize("cfg, x, expected", [
    ({"kind": "tanh", "gain": 2}, 0.3, math.tanh(0.6)),
    ({"kind": "saturated_linear", "gain": 2}, 0.3, 0.6),
    ({"kind": "saturated_linear", "gain": 2}, -0.9, -1.0),
    ("tanh_cubic", 1.0, math.tanh(5.0)),
])
def test_psi_kinds(cfg, x, expected) -> None:
    psi = make_psi(cfg)
    assert float(psi(x)) == pytest.approx(expected)
    assert psi.scalar(x) == pytest.approx(expected)


@pytest.mark.parametrize("kind", ["tanh_cubic", "tanh", "saturated_linear"])
@given(x=st.floats(-1e6, 1e6))
def test_psi_bounded_and_odd(kind, x) -> None:
    psi = make_psi({"kind": kind})
    assert -1.0 <= psi.scalar(x) <= 1.0
    assert psi.scalar(-x) == -psi.scalar(x)


@pytest.mark.parametrize("cfg, key", [({"kind": "cubic"}, "controller.psi.kind"),
                                      ({"kind": "tanh", "gain": -1}, "controller.psi.gain"),
                                      ({"kind": "tanh", "k": 1}, "controller.psi"),
                                      (3, "controller.psi")])
def test_psi_config_errors_name_the_key(cfg, key) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        make_psi(cfg)


# ------------------------------------------------------------------------ Stage I and II

def test_reference_velocity_hand_computed() -> None:
    psi = make_psi()
    x = np.array([[1.3, 1.4, 1.0]])
    v_r = reference_velocity(x, np.array([1.0, 1.0, 1.0]), 1.0, 2.0, psi)
    # ||x - c|| = 0.5, e_x = 0.5, unit = (0.6, 0.8, 0), magnitude tanh(5 * 0.125) * 2
    mag = math.tanh(0.625) * 2.0
    np.testing.assert_allclose(v_r, [[-0.6 * mag, -0.8 * mag, 0.0]], rtol=1e-14)


def test_reference_velocity_zero_at_centre() -> None:
    x = np.array([[2.0, 3.0], [2.5, 3.0]])
    v_r = reference_velocity(x, np.array([2.0, 3.0]), 0.5, 1.0, make_psi())
    assert np.all(np.isfinite(v_r))
    np.testing.assert_array_equal(v_r[0], [0.0, 0.0])
    np.testing.assert_allclose(v_r[1], [-math.tanh(5.0), 0.0])


def test_funnel_width_hand_computed() -> None:
    f = Funnel(np.full(3, 0.4), np.full(3, 0.002), np.full(3, 2.0))
    np.testing.assert_allclose(f.width(0.0), [0.4] * 3)
    np.testing.assert_allclose(f.width(1.5), [(0.4 - 0.002) * math.exp(-3.0) + 0.002] * 3)
    assert f.width(np.array([0.0, 1.0])).shape == (2, 3)
    np.testing.assert_allclose(f.rate_bound, [2.0 * 0.398] * 3)


def test_two_stage_hand_computed() -> None:
    ctl = quad_controller()
    t, c, r = 0.5, np.array([1.0, 1.0, 1.0]), 0.5
    x = np.array([[1.1, 0.9, 1.05]])
    v = np.array([[0.1, 0.2, -0.1]])
    out = ctl(TubeSample(t, c, r, np.zeros(3), 0.0), Measurement(x, v))
    d = x[0] - c
    dist = float(np.linalg.norm(d))
    v_r = -d / dist * math.tanh(5 * (dist / r) ** 3) * 2.0
    gamma = 0.398 * math.exp(-1.0) + 0.002
    e_v = v[0] - v_r
    tau = [-math.tanh(5 * (e / gamma) ** 3) * 4.0 for e in e_v]
    np.testing.assert_allclose(out.v_ref[0], v_r, rtol=1e-13)
    np.testing.assert_allclose(out.e_v[0], e_v, rtol=1e-13)
    np.testing.assert_allclose(out.gamma, [gamma] * 3, rtol=1e-14)
    np.testing.assert_allclose(out.u[0], tau, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ctl.single(t, x[0].tolist(), v[0].tolist(), c.tolist(), r), tau,
                               rtol=1e-12, atol=1e-15)


finite = st.floats(-1e4, 1e4, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(x=st.lists(finite, min_size=3, max_size=3), v=st.lists(finite, min_size=3, max_size=3),
       t=st.floats(0, 100), r=st.floats(1e-3, 10))
def test_input_bounded_and_single_matches_batched(x, v, t, r) -> None:
    ctl = quad_controller()
    c = [1.0, -2.0, 0.5]
    out = ctl(TubeSample(t, np.array(c), r, np.zeros(3), 0.0),
              Measurement(np.array([x]), np.array([v])))
    assert np.all(np.abs(out.u) <= 4.0)
    np.testing.assert_allclose(ctl.single(t, x, v, c, r), out.u[0], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("dim, groups, mode", [(2, 1, "shared"), (4, 1, "shared"),
                                               (4, 2, "shared"), (6, 3, "joint_inner")])
def test_single_matches_batched_generic_paths(dim, groups, mode) -> None:
    rng = np.random.default_rng(dim + groups)
    funnel = Funnel(np.full(dim, 0.3), np.full(dim, 0.01), np.linspace(0.5, 2.0, dim))
    ctl = TwoStageController(make_psi({"kind": "tanh", "gain": 3}), 1.5, np.full(dim, 2.0), funnel,
                             groups=groups, agent_radius=mode)
    x, v, c = rng.normal(size=(5, dim)), rng.normal(size=(5, dim)), rng.normal(size=dim)
    out = ctl(TubeSample(0.7, c, 0.8, np.zeros(dim), 0.0), Measurement(x, v))
    for i in range(5):
        np.testing.assert_allclose(ctl.single(0.7, x[i].tolist(), v[i].tolist(), c.tolist(), 0.8),
                                   out.u[i], rtol=1e-12, atol=1e-14)


def test_groups_steer_each_agent_to_its_slice() -> None:
    psi = make_psi()
    c = np.array([0.0, 0.0, 10.0, 10.0])
    x = np.array([[0.3, 0.0, 10.0, 10.4]])
    v_r = reference_velocity(x, c, np.array([1.0, 2.0]), 1.0, psi, groups=2)
    np.testing.assert_allclose(v_r[0, :2], [-math.tanh(5 * 0.3 ** 3), 0.0])
    np.testing.assert_allclose(v_r[0, 2:], [0.0, -math.tanh(5 * 0.2 ** 3)])
    ctl = TwoStageController(psi, 1.0, np.ones(4), Funnel(np.full(4, 0.2), np.full(4, 0.01),
                                                          np.ones(4)),
                             groups=2, agent_radius="joint_inner")
    assert ctl.agent_radii(2.0) == pytest.approx(2.0 / math.sqrt(2))


@pytest.mark.parametrize("cfg, key", [
    ({"q_v": 0.1, "mu_v": 1}, "controller.p_v"),
    ({"p_v": 0.1, "q_v": 0.2, "mu_v": 1}, "controller.q_v"),
    ({"p_v": [0.1, 0.2], "q_v": 0.01, "mu_v": 1}, "controller.p_v"),
    ({"p_v": 0.1, "q_v": 0.01, "mu_v": -1}, "controller.mu_v"),
    ({"p_v": 0.1, "q_v": 0.01, "mu_v": 1, "gain": 3}, "controller"),
    ({"p_v": 0.1, "q_v": 0.01, "mu_v": 1, "agent_radius": "x"}, "controller.agent_radius"),
])
def test_controller_config_errors_name_the_key(cfg, key) -> None:
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        controller_from_config(cfg, velocity_limit=np.ones(3), input_limit=np.ones(3))


def test_funnel_input_is_minus_psi_times_bound() -> None:
    tau = funnel_input(np.array([[0.1, -0.2]]), np.array([0.1, 0.1]), np.array([3.0, 5.0]),
                       make_psi({"kind": "saturated_linear", "gain": 0.5}))
    np.testing.assert_allclose(tau, [[-1.5, 5.0]])


# --------------------------------------------------------------------------- feasibility

def test_feas1_quadrotor_numbers() -> None:
    ok = check_velocity(2.0, 1.0, 0.5, 0.4)
    assert ok.passed and ok.margin == pytest.approx(2.0 - 1.9)
    # per-axis p_v enters through its Euclidean norm
    vec = check_velocity(2.0, 1.0, 0.5, [0.4, 0.4, 0.4])
    assert not vec.passed and vec.margin == pytest.approx(0.5 - math.sqrt(3) * 0.4)
    strict = check_velocity(2.0, 1.0, 0.5, 0.4, psi=make_psi())
    assert strict.margin == pytest.approx(2.0 * math.tanh(5.0) - 1.9)
    assert not check_velocity(2.0, 1.0, 0.5, 0.4, d_bar=0.2).passed


def test_feas2_quadrotor_numbers() -> None:
    kw = dict(p_v=0.4, q_v=0.002, mu_v=2.0, a_r_bar=2.5)
    res = check_input([4.0, 4.0, 4.0], w_bar=0.3, **kw)
    assert res.passed
    assert res.margin == pytest.approx(4.0 - (0.3 + 2 * 0.398 + 2.5))
    assert res.detail["required"] == pytest.approx([3.596] * 3)
    wmax = max_disturbance(4.0, **kw)
    assert wmax == pytest.approx([4.0 - 0.796 - 2.5])
    assert not check_input(4.0, w_bar=float(wmax[0]) + 1e-6, **kw).passed
    strict = check_input(4.0, w_bar=float(wmax[0]), psi=make_psi(), **kw)
    assert not strict.passed and strict.margin == pytest.approx(4 * (math.tanh(5.0) - 1))


def test_feas2_general_el_terms() -> None:
    res = check_input([10.0, 5.0], p_v=0.2, q_v=0.01, mu_v=1.0, a_r_bar=[1.0, 0.5],
                      w_bar=[1.0, 2.0], m_lo=0.5, m_i=2.0, V_lo=[-3.0, -1.0], V_hi=[1.0, 2.0])
    required = (np.array([3.0, 2.0]) + 2.0 * np.array([1.0, 2.0]) + 0.19
                + np.array([1.0, 0.5])) / 0.5
    np.testing.assert_allclose(res.detail["required"], required)
    assert res.margin == pytest.approx(float(np.min(np.array([10.0, 5.0]) - required)))
    assert not res.passed
