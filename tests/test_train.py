"""Tube synthesis: collocation, training to a positive margin, infeasible tasks, tube.npz."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from pinstt.case.config import load_case
from pinstt.certify.bounds import evaluate
from pinstt.certify.certificate import weights_sha256
from pinstt.certify.collocation import make_collocation, read_collocation
from pinstt.commands.cli import main
from pinstt.errors import ArtifactError, ConfigError, InfeasibleError, NoTubeFoundError
from pinstt.stl import parse, parse_file
from pinstt.stl.goals import training_goals
from pinstt.stl.tube_bounds import tube_robustness
from pinstt.tube.store import load_tube, save_tube
from pinstt.tube.train import TubeObjective, no_tube_message, train

FAR_SPEC = """signal x, y
horizon 2
region Far = ball([100, 100], 0.5)
spec F[0,1] Far
"""

# reachable, but two disjoint regions at once: only training can find out
CONFLICT_SPEC = """signal x, y
horizon 2
region A = ball([-1, -0.5], 0.2)
region B = ball([-1, -1.5], 0.2)
spec F[1,2] G[0,0] (A & B)
"""


def _train(yml: Path, **overrides):  # noqa: ANN202
    case = load_case(yml, overrides=overrides or None)
    spec = parse_file(case.spec_path)
    coll = make_collocation(spec, case.tube, str(case.path))
    return spec, case, coll, train(spec, case, coll, progress=False)


def test_collocation_grid_divides_every_bound(case_copy) -> None:
    case = load_case(case_copy("quadrotor"))
    spec = parse_file(case.spec_path)
    coll = make_collocation(spec, case.tube, str(case.path))
    assert coll.t[0] == 0 and coll.t[-1] == pytest.approx(20.0)
    assert np.allclose(np.diff(coll.t), 0.05)
    assert coll.theta.shape[1] == 2 and coll.lam.max() == 1.0
    assert coll.eps > coll.eps_time == pytest.approx(0.025)


def test_grid_spacing_that_does_not_divide_a_bound_is_refused(case_copy) -> None:
    yml = case_copy("quadrotor")
    case = load_case(yml, overrides={"tube": {"grid_spacing": 0.3}})
    spec = parse_file(case.spec_path)
    with pytest.raises(ConfigError, match="grid_spacing.*does not divide the time bound"):
        make_collocation(spec, case.tube, str(case.path))


def test_stlfrag2_trains_to_a_positive_margin_and_is_deterministic(case_copy) -> None:
    yml = case_copy("stlfrag-2")
    spec, case, coll, (net, report) = _train(yml)
    assert report.robustness > case.tube["delta"]
    assert all(v == 0.0 for v in report.terms.values())
    # the sound lower bound over the inflated tube, recomputed in float64, is positive
    with torch.no_grad():
        c, r, _, _ = net.double()(torch.as_tensor(coll.t))
    infl = (case.tube["L_c"] + case.tube["L_r"]) * coll.spacing / 2
    lo = tube_robustness(spec, c.numpy(), (r.numpy() + infl)[:, None], coll.spacing).lo
    assert lo > 0
    _, _, _, (net2, report2) = _train(yml)
    assert report2.epochs == report.epochs
    for a, b in zip(net.state_dict().values(), net2.double().state_dict().values()):
        assert torch.equal(a, b)


@pytest.mark.slow
def test_quadrotor_trains_to_a_positive_margin(case_copy) -> None:
    _, case, _, (_, report) = _train(case_copy("quadrotor"))
    assert report.robustness > case.tube["delta"]


def test_different_seeds_give_different_tubes(case_copy) -> None:
    yml = case_copy("stlfrag-2")
    _, _, _, (a, _) = _train(yml)
    _, _, _, (b, _) = _train(yml, training={"seed": 7})
    assert not torch.equal(a.head.weight, b.head.weight)


def test_infeasible_task_exits_3_with_the_message_and_no_file(case_copy, tmp_path, capsys) -> None:
    yml = case_copy("far", yaml_text=(Path(__file__).parents[1] / "specs/stlfrag-2.yaml")
                    .read_text().replace("stlfrag-2.stl", "far.stl"), stl_text=FAR_SPEC)
    coll = tmp_path / "coll.npz"
    assert main(["sample", "--case", str(yml), "-o", str(coll)]) == 0
    tube = tmp_path / "tube.npz"
    code = main(["train", "--case", str(yml), "--collocation", str(coll), "-o", str(tube), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    assert "infeasible: specification cannot be achieved within the declared limits" in err
    assert "proof: the reachability bound" in err
    assert "moves at most L_c + L_r = 0.6 m/s" in err  # refused before training starts
    assert not tube.exists()
    assert not list(tmp_path.glob(".tube.npz*"))


def test_a_stalled_loss_is_no_tube_found_exit_7_not_infeasible(case_copy, tmp_path,
                                                               capsys) -> None:
    """Two disjoint regions at once: the reachability bound proves nothing, training stalls."""
    yml = case_copy("conflict", yaml_text=(Path(__file__).parents[1] / "specs/stlfrag-2.yaml")
                    .read_text().replace("stlfrag-2.stl", "conflict.stl"), stl_text=CONFLICT_SPEC)
    with pytest.raises(NoTubeFoundError, match="no tube found") as info:
        _train(yml)
    assert info.value.exit_code == 7 and not isinstance(info.value, InfeasibleError)
    assert info.value.report.epochs < 2000  # type: ignore[attr-defined]
    assert info.value.report.terms["robustness"] > 0  # type: ignore[attr-defined]
    text = str(info.value)
    assert "robustness = " in text and "must reach delta = 0.01 m" in text  # its target
    assert "change tube.delta" in text and "not a proof that the task is infeasible" in text
    coll, tube = tmp_path / "coll.npz", tmp_path / "tube.npz"
    assert main(["sample", "--case", str(yml), "-o", str(coll)]) == 0
    code = main(["train", "--case", str(yml), "--collocation", str(coll), "-o", str(tube),
                 "--quiet", "--log", str(tmp_path / "train.mcap")])
    assert code == 7 and not tube.exists()
    assert "pinstt train: no tube found" in capsys.readouterr().err
    from pinstt.sim.mcap_log import read_metadata

    assert read_metadata(tmp_path / "train.mcap")["outcome"] == "no tube found"


def test_rate_hinge_pulls_on_the_worst_point() -> None:
    """One point in a thousand above its rate target weighs as much as its own excess (the
    verifier bounds the supremum), not a thousandth of it; none above gives exactly zero."""
    from pinstt.tube.train import rate_hinge

    excess = torch.full((1000,), -0.1, dtype=torch.float64, requires_grad=True)
    assert float(rate_hinge(excess).detach()) == 0.0
    with torch.no_grad():
        excess[7] = 0.02
    value = rate_hinge(excess)
    value.backward()
    assert float(value.detach()) == pytest.approx(0.02 + 0.02 / 1000)
    assert float(excess.grad[7]) == pytest.approx(1 + 1 / 1000)
    assert float(excess.grad.abs().sum()) == pytest.approx(1 + 1 / 1000)


def test_no_tube_message_names_each_target_and_setting(case_copy) -> None:
    """Each term is reported against the target training held it to, not the declared limit."""
    case = load_case(case_copy("stlfrag-2"))
    spec = parse_file(case.spec_path)
    coll = make_collocation(spec, case.tube, str(case.path))
    obj = TubeObjective(spec, case, coll, torch.float64)
    keep = 1 - case.tube["rate_margin"]
    terms = {"radius": 0.0, "robustness": 0.0, "speed": 0.002, "radius_rate": 0.0007, "start": 0.0}
    text = no_tube_message(terms, 0.05, obj, 900, "the loss stopped improving")
    assert "900 epochs (the loss stopped improving) with 2 loss term(s)" in text
    assert (f"(1 - rate_margin)·L_r = {keep:g}·{case.tube['L_r']:g} = "
            f"{keep * case.tube['L_r']:.4g} m/s (mean + largest excess 0.0007)") in text
    assert f"(1 - rate_margin)·L_c = {keep:g}·{case.tube['L_c']:g}" in text
    assert "change tube.L_r, tube.rate_margin" in text and "change tube.L_c" in text
    assert "robustness =" not in text  # only the positive terms are listed


def test_goal_splitting_drops_the_start_premise() -> None:
    spec = parse("""signal x, y
horizon 5
region S = ball([0, 0], 1)
region A = ball([3, 0], 1)
region B = ball([9, 9], 1)
spec S -> (F[0,5] A & G[0,5] (B | x >= -100))""")
    goals = training_goals(spec.formula, spec.layout, np.array([0.0, 0.0]))
    assert len(goals) == 2  # the premise S holds at x0, so only the conclusion's conjuncts remain


def test_tube_round_trip_and_refusals(case_copy, tmp_path) -> None:
    yml = case_copy("stlfrag-2")
    _, _, _, (net, _) = _train(yml)
    path = tmp_path / "tube.npz"
    meta = {"kind": "tube", "format_version": 2, "inputs": {}}
    save_tube(path, net, meta)
    loaded, meta2 = load_tube(path)
    assert meta2 == meta
    t = np.linspace(0, 20, 11)
    with torch.no_grad():
        expected = [x.numpy() for x in net.double()(torch.from_numpy(t))]
    for a, b in zip(expected, evaluate(loaded, t)):  # the float64 weights, exactly
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert weights_sha256(loaded) == weights_sha256(net)
    bad = tmp_path / "bad.npz"
    save_tube(bad, net, {**meta, "format_version": 999})
    with pytest.raises(ArtifactError, match="format version 999 is not supported"):
        load_tube(bad)
    (tmp_path / "junk.npz").write_bytes(b"not a tube")
    with pytest.raises(ArtifactError, match="not a loadable pinstt tube"):
        load_tube(tmp_path / "junk.npz")
    old = tmp_path / "tube.pt"  # format version 1 was a torch file: refused by name
    torch.save({"meta_json": json.dumps({**meta, "format_version": 1})}, old)
    with pytest.raises(ArtifactError, match="tube format version 1 .* rebuild it"):
        load_tube(old)


def test_collocation_file_round_trip(case_copy, tmp_path) -> None:
    yml = case_copy("stlfrag-2")
    assert main(["sample", "--case", str(yml), "-o", str(tmp_path / "c.npz")]) == 0
    coll, meta = read_collocation(tmp_path / "c.npz")
    assert meta["kind"] == "collocation" and meta["inputs"]["spec"]["sha256"]
    assert coll.t.size == 401


def test_sampled_mode_trains_with_the_paper_losses(case_copy) -> None:
    yml = case_copy("stlfrag-2")
    _, case, coll, (net, report) = _train(yml, tube={"robustness": "sampled", "eta_hat": 0.0})
    assert report.robustness > 0


@pytest.mark.parametrize("peak, terms, accepted", [
    (0.93, {"speed": 1e-4, "radius_rate": 0.0}, True),     # within half the rate margin
    (0.97, {"speed": 1e-4, "radius_rate": 0.0}, False),    # into the verifier's own half
    (0.93, {"speed": 1e-4, "robustness": 1e-3}, False),    # only rate hinges may be left
])
def test_stall_on_a_rate_hinge_within_half_the_margin_is_handed_on(tmp_path, peak, terms,
                                                                   accepted) -> None:
    """A run stalled on a tiny speed hinge (target 0.9 L_c) whose peak speed on a fine grid is
    still below 0.95 L_c goes to the verifier; anything else stays 'no tube found'."""
    (tmp_path / "t.stl").write_text(FAR_SPEC.replace("F[0,1] Far", "G[0,2] !Far"))
    (tmp_path / "t.yaml").write_text(
        "system: {model: double_integrator, velocity_limit: 2, acceleration_limit: 4,"
        " initial_state: [0, 0]}\ntube: {L_c: 1.0, L_r: 0.2, grid_spacing: 0.1}\n"
        "controller: {law: paper}\n")
    case = load_case(tmp_path / "t.yaml")
    spec = parse_file(case.spec_path)
    coll = make_collocation(spec, case.tube, str(case.path))
    objective = TubeObjective(spec, case, coll, torch.float64)
    from pinstt.tube.network import TubeNet

    net = TubeNet(2, spec.horizon, width=1, depth=1).double()
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        net.hidden[0].weight.fill_(1e-3)            # h = tanh(1e-3 s): dh/dt peaks at s = 0
        net.head.weight[0, 0] = peak / (1e-3 * 2.0 / spec.horizon)
        net.head.bias[0] = net.head.weight[0, 0] * float(torch.tanh(torch.tensor(1e-3)))  # c(0) = x0
        net.head.bias[2] = 1.0
    now, _ = objective.terms(net, 0.0)
    assert all(float(v) == 0 for k, v in now.items() if k != "speed")  # only the speed hinge
    assert objective.rates_within_half_margin(net, terms) is accepted
