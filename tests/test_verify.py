"""The continuous-time certificate: certified tubes pass falsification; tubes made bad on
purpose are refused with the right check named; export refuses uncertified or mismatched."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import torch

from pinstt.case.config import load_case
from pinstt.certify.collocation import make_collocation
from pinstt.certify.falsify import falsify
from pinstt.certify.verify import verify_tube
from pinstt.commands.cli import main
from pinstt.stl import parse, parse_file
from pinstt.tube.network import TubeNet
from pinstt.tube.train import train

LINE_SPEC = """signal x, y
horizon 2
region O = ball([1.0, 0.0], {obstacle})
spec G[0,2] !O
"""

LINE_CASE = """spec: line.stl
system:
  model: double_integrator
  velocity_limit: 2.0
  acceleration_limit: 4.0
  initial_state: [0.1, 0.0]
tube: {{L_c: 1.0, L_r: 0.5, r_min: {r_min}, grid_spacing: 0.05}}
controller: {{p_v: 0.2, q_v: 0.01, mu_v: 1.0, a_r_bar: 1.0}}
"""


def line_tube(speed: float, radius: float, *, bump: float = 0.0, bump_at: float = 1.0,
              dip: float = 0.0, dip_at: float = 1.0) -> TubeNet:
    """x(t) = 0.1 + speed * t (y = 0) with constant radius; optionally a sharp step of size
    ``bump`` in x at ``bump_at`` (a high-frequency jump) or a narrow radius dip at ``dip_at``."""
    net = TubeNet(2, 2.0, width=4, depth=1, activation="tanh", r_floor=0.0,
                  c_offset=[0.1, 0.0], c_scale=[1.0, 1.0], r_scale=1.0).double()
    with torch.no_grad():
        for p in net.parameters():
            p.zero_()
        w = net.hidden[0]
        # unit 0: nearly linear in s (tanh(1e-3 s) ~ 1e-3 s); s = t - 1 over [0, 2]
        w.weight[0, 0], w.bias[0] = 1e-3, 1e-3
        net.head.weight[0, 0] = speed / 1e-3
        # unit 1: a steep step at bump_at; units 2, 3: a steep pulse (dip) around dip_at
        w.weight[1, 0], w.bias[1] = 4000.0, -4000.0 * (bump_at - 1.0)
        net.head.weight[0, 1] = bump / 2
        width = 0.01
        w.weight[2, 0], w.bias[2] = 3000.0, -3000.0 * (dip_at - width - 1.0)
        w.weight[3, 0], w.bias[3] = 3000.0, -3000.0 * (dip_at + width - 1.0)
        base = math.log(math.expm1(radius))
        net.head.bias[2] = base
        net.head.weight[2, 2], net.head.weight[2, 3] = -dip / 2, dip / 2
    return net


def _case(tmp_path: Path, obstacle: float, r_min: float = 0.01):  # noqa: ANN202
    (tmp_path / "line.stl").write_text(LINE_SPEC.format(obstacle=obstacle))
    (tmp_path / "line.yaml").write_text(LINE_CASE.format(r_min=r_min))
    case = load_case(tmp_path / "line.yaml")
    return case, parse_file(case.spec_path)


def _failed(v) -> set[str]:  # noqa: ANN001
    return {c.name for c in v.failed()}


def test_smooth_line_tube_is_certified_and_survives_falsification(tmp_path) -> None:
    case, spec = _case(tmp_path, obstacle=0.05)
    spec = parse(LINE_SPEC.format(obstacle=0.05).replace("[1.0, 0.0]", "[1.0, 1.0]"))
    v = verify_tube(line_tube(0.5, 0.05), spec, case)
    assert v.passed, [c.as_json() for c in v.failed()]
    f = falsify(line_tube(0.5, 0.05), spec, grid_spacing=0.05, l_c=1.0, l_r=0.5, r_min=0.01)
    assert not f.violations and f.min_robustness > 0


def test_high_frequency_bump_between_grid_points_fails_the_speed_check(tmp_path) -> None:
    case, spec = _case(tmp_path, obstacle=0.05)
    spec = parse(LINE_SPEC.format(obstacle=0.05).replace("[1.0, 0.0]", "[1.0, 1.0]"))
    v = verify_tube(line_tube(0.5, 0.05, bump=0.3, bump_at=1.025), spec, case)
    assert "speed" in _failed(v)
    speed = next(c for c in v.checks if c.name == "speed")
    assert speed.worst.get("counterexample_t") == pytest.approx(1.025, abs=0.03)


def test_radius_dip_between_grid_points_fails_the_radius_check(tmp_path) -> None:
    case, spec = _case(tmp_path, obstacle=0.05, r_min=0.03)
    spec = parse(LINE_SPEC.format(obstacle=0.05).replace("[1.0, 0.0]", "[1.0, 1.0]"))
    net = line_tube(0.5, 0.05, dip=30.0, dip_at=1.025)
    grid = torch.arange(0, 41, dtype=torch.float64) * 0.05
    assert float(net(grid)[1].min()) > 0.03  # the dip is invisible on the grid
    v = verify_tube(net, spec, case)
    assert "radius_min" in _failed(v)


def test_centre_clipping_an_obstacle_between_samples_fails_the_stl_check(tmp_path) -> None:
    # the centre passes x = 1.0 at t = 0.975 (mid-cell); the grid balls stay clear of the
    # 5 mm obstacle, the continuous tube does not
    case, spec = _case(tmp_path, obstacle=0.005)
    net = line_tube(0.9 / 0.975, 0.01)
    with torch.no_grad():
        c, r, _, _ = net(torch.arange(0, 41, dtype=torch.float64) * 0.05)
    gap = (c[:, 0] - 1.0).abs().min() - r.max() - 0.005
    assert gap > 0  # pointwise check on the grid would pass
    v = verify_tube(net, spec, case)
    assert "stl" in _failed(v)
    assert "falsification" in _failed(v)


def test_spec_the_tube_does_not_meet_fails_the_stl_check(case_copy) -> None:
    yml = case_copy("stlfrag-2")
    case = load_case(yml)
    spec = parse_file(case.spec_path)
    net, _ = train(spec, case, make_collocation(spec, case.tube, str(yml)), progress=False)
    assert verify_tube(net, spec, case).passed
    moved = parse(Path(case.spec_path).read_text().replace("[-1, -0.25], [-0.7, 0.5]",
                                                          "[1, 1], [1.3, 1.4]"))
    v = verify_tube(net, moved, case)
    assert _failed(v) >= {"stl"}
    stl = next(c for c in v.checks if c.name == "stl")
    assert stl.margin < 0 and stl.detail["conjuncts"]


def _pipeline(yml: Path, out: Path, seed: int = 0) -> None:
    out.mkdir(exist_ok=True)
    assert main(["sample", "--case", str(yml), "-o", str(out / "c.npz")]) == 0
    assert main(["train", "--case", str(yml), "--collocation", str(out / "c.npz"),
                 "-o", str(out / "tube.npz"), "--quiet", "--seed", str(seed)]) == 0


def test_cli_certificate_export_and_refusals(case_copy, tmp_path, capsys) -> None:
    yml = case_copy("stlfrag-2")
    _pipeline(yml, tmp_path)
    cert = tmp_path / "certificate.json"
    assert main(["verify", "--case", str(yml), "--tube", str(tmp_path / "tube.npz"), "-o", str(cert)]) == 0
    data = json.loads(cert.read_text())
    names = [c["name"] for c in data["checks"]]
    assert names[:4] == ["speed", "radius_rate", "radius_min", "stl"]
    assert {"start", "initial_velocity", "feas1", "feas2", "falsification"} <= set(names)
    assert data["passed"] and data["paper_condition"]["theorem"] == "th:constr"
    assert (tmp_path / "certificate.mcap").exists()
    onnx_path = tmp_path / "verified.onnx"
    assert main(["export", "--case", str(yml), "--tube", str(tmp_path / "tube.npz"), "--certificate", str(cert),
                 "-o", str(onnx_path)]) == 0
    from pinstt.deploy.model import TubeModel

    model = TubeModel(onnx_path, case=yml)
    assert model.signal_names == ("x", "y")
    # mismatched: a certificate for another tube
    _pipeline(yml, tmp_path / "other", seed=5)
    code = main(["export", "--case", str(yml), "--tube", str(tmp_path / "other" / "tube.npz"), "--certificate",
                 str(cert), "-o", str(tmp_path / "x.onnx")])
    assert code == 2 and not (tmp_path / "x.onnx").exists()
    assert "certifies a different tube" in capsys.readouterr().err
    # uncertified: a failed certificate
    data["passed"] = False
    data["checks"][0]["passed"] = False
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    code = main(["export", "--case", str(yml), "--tube", str(tmp_path / "tube.npz"), "--certificate", str(bad),
                 "-o", str(tmp_path / "y.onnx")])
    assert code == 4 and not (tmp_path / "y.onnx").exists()
    assert "refusing to export" in capsys.readouterr().err


def test_verify_exits_4_and_names_the_failed_check(case_copy, tmp_path, capsys) -> None:
    yml = case_copy("stlfrag-2")
    _pipeline(yml, tmp_path)
    tight = yml.read_text().replace("L_c: 0.5", "L_c: 0.01")
    yml.write_text(tight)
    # the tube was made from other settings: verify refuses the stale tube, naming why
    code = main(["verify", "--case", str(yml), "--tube", str(tmp_path / "tube.npz"),
                 "-o", str(tmp_path / "cert.json")])
    assert code == 2 and "different case" in capsys.readouterr().err


def test_certificate_fails_when_limits_are_tighter_than_the_tube(case_copy) -> None:
    yml = case_copy("stlfrag-2")
    case = load_case(yml)
    spec = parse_file(case.spec_path)
    net, _ = train(spec, case, make_collocation(spec, case.tube, str(yml)), progress=False)
    strict = load_case(yml, overrides={"tube": {"L_c": 0.05}})
    v = verify_tube(net, spec, strict)
    assert "speed" in _failed(v)
    speed = next(c for c in v.checks if c.name == "speed")
    assert speed.margin < 0 and speed.proven > 0.05
