"""Sign assumptions of the bounds are refused, not silently used (issue 20, item 5)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from pinstt.certify.bounds import evaluate, net_params
from pinstt.certify.curvature import curvature_bounds
from pinstt.certify.psi import make_psi
from pinstt.certify.sanity import check_network
from pinstt.certify.tracking import TrackingSetup
from pinstt.commands.cli import main
from pinstt.errors import ArtifactError, ConfigError
from pinstt.files.artifacts import make_meta
from pinstt.stl.parser import parse
from pinstt.tube.network import TubeNet
from pinstt.tube.store import save_tube


def _net(r_scale: float = 1.0, r_floor: float = 0.2):  # noqa: ANN202 - NetParams
    torch.manual_seed(0)
    return net_params(TubeNet(2, 10.0, width=8, depth=2, r_floor=r_floor, r_scale=r_scale))


def test_curvature_bounds_hold_for_a_negative_radius_scale() -> None:
    """A negative r_scale turned r's lower bound into an upper one (+0.359 in the review)."""
    p = _net(r_scale=-0.5, r_floor=2.0)
    t = np.linspace(0.0, 10.0, 20001)
    _, r, _, dr = evaluate(p, t)
    edges = np.linspace(0.0, 10.0, 101)
    b = curvature_bounds(p, edges[:-1], edges[1:])
    k = np.minimum((t / 0.1).astype(int), 99)
    assert np.all(r >= b.r_lo[k]) and np.all(r <= b.r_hi[k])
    assert np.all(dr >= b.dr_lo[k]) and np.all(dr <= b.dr_hi[k])


@pytest.mark.parametrize("field, value, words", [("r_scale", -0.5, "r_scale"),
                                                 ("r_scale", 0.0, "r_scale"),
                                                 ("r_floor", -0.1, "r_floor")])
def test_sanity_refuses_a_radius_head_of_the_wrong_sign(field, value, words) -> None:
    spec = parse("signal x, y\nhorizon 10\nregion O = ball([50.0, 0.0], 1.0)\nspec G[0,10] !O\n")
    p = replace(_net(), **{field: value})
    with pytest.raises(ArtifactError, match=words):
        check_network(p, spec)


def test_verify_refuses_a_hand_made_tube_with_a_negative_radius_scale(case_copy, tmp_path,
                                                                      capsys) -> None:
    yml = case_copy("stlfrag-2")
    from pinstt.pipeline.preflight import load_case_and_spec

    case, spec = load_case_and_spec(yml)
    torch.manual_seed(0)
    net = TubeNet(spec.layout.dim, spec.horizon, width=8, depth=1, r_scale=-0.5, r_floor=1.0)
    tube = tmp_path / "tube.npz"
    save_tube(tube, net, make_meta("tube", {"spec": case.spec_path, "case": case.path}))
    code = main(["verify", "--case", str(yml), "--tube", str(tube), "-o",
                 str(tmp_path / "cert.json"), "--quiet"])
    err = capsys.readouterr().err
    assert code != 0 and "r_scale = -0.5 must be > 0" in err and "Traceback" not in err


def _setup(**over) -> TrackingSetup:  # noqa: ANN003
    psi = make_psi({"kind": "tanh_cubic", "gain": 5.0})
    n = 2
    base = dict(law="feedforward", psi=psi, consts=psi.constants(), vbar=1.0, kappa=1.5,
                velocity_limit=np.full(n, 1.0), taubar=np.full(n, 1.0), p_v=np.full(n, 0.1),
                q_v=np.full(n, 0.1), mu_v=np.zeros(n), w_bar=np.full(n, 0.1),
                mass_ratio=(1.0, 1.0), dt=0.01, tolerance=1e-4, agents=1, block=2)
    return TrackingSetup(**{**base, **over})


@pytest.mark.parametrize("over, key", [
    ({"taubar": np.array([1.0, -1.0])}, "system.acceleration_limit"),
    ({"w_bar": np.array([-0.1, 0.1])}, "system.disturbance_bound"),
    ({"p_v": np.zeros(2), "q_v": np.zeros(2)}, "controller.p_v"),
    ({"q_v": np.full(2, 0.2)}, "controller.q_v"),
    ({"mu_v": np.full(2, -1.0)}, "controller.mu_v"),
    ({"dt": 0.0}, "simulation.dt"),
    ({"mass_ratio": (1.2, 1.0)}, "system.mass_ratio"),
    ({"agent_radius": "mine"}, "controller.agent_radius"),
])
def test_tracking_setup_refuses_the_wrong_sign(over, key) -> None:
    _setup()  # the base is fine
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        _setup(**over)


def test_tracking_fails_where_the_radius_bound_is_not_positive() -> None:
    """Every tracking bound divides by r: a cell whose proven r is <= 0 fails the proof."""
    from pinstt.certify.tracking import tracking_checks

    p = replace(_net(r_floor=0.0), head_b=_net().head_b - np.array([0.0, 0.0, 60.0]))
    c, r, dc, dr = evaluate(p, np.array([0.0]))
    checks, _ = tracking_checks(p, _setup(), 10.0, c[0], dc[0], c[0], float(r[0]), dc[0],
                                float(dr[0]), 1.0, 1.0)
    positive = next(ch for ch in checks if ch.name == "radius_positive")
    assert not positive.passed
