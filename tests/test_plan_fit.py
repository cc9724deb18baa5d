"""The warm start follows a long plan: a 17-segment plan of eight timed visits is fitted within
its robustness margin, on a network sized from the plan's corners; a fit that strays from the
plan is reported as such."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from pinstt.certify.collocation import make_collocation
from pinstt.files.artifacts import make_meta
from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.plan.search import plan
from pinstt.plan.store import write_plan
from pinstt.tube.train import build_network, network_shape
from pinstt.tube.warm_start import plan_corners, plan_path, warm_start

#: eight boxes 2.5 m apart, one per 10 s window, alternately on and off the line
VISITS = "signal x, y\nhorizon 80\n\n" + "\n".join(
    f"region R{i} = corners([{2.5 * i + 2}, {-0.5 + (i % 2) * 1.5}], "
    f"[{2.5 * i + 3}, {0.5 + (i % 2) * 1.5}])" for i in range(8)) + "\n\nspec " + " & ".join(
    f"F[{10 * i},{10 * (i + 1)}] R{i}" for i in range(8)) + "\n"

SETTINGS = """\
system:
  model: double_integrator
  velocity_limit: 1.0
  acceleration_limit: 0.5
  disturbance_bound: 0.02
  initial_state: [0, 0]
"""


def test_the_fit_follows_a_long_plan_within_its_margin(tmp_path: Path) -> None:
    (tmp_path / "task.stl").write_text(VISITS)
    (tmp_path / "task.yaml").write_text(SETTINGS)
    case, spec = load_case_and_spec(tmp_path / "task.yaml")
    result = plan(spec, case)
    assert result.encoding == "rest" and result.segments >= 15
    path = tmp_path / "plan.npz"
    write_plan(path, result, make_meta("plan", {}))
    width, depth = network_shape(case, "plan", path)
    assert width is not None and width > case.tube["width"] and depth == 2
    assert width >= 2 * plan_corners(path)
    torch.manual_seed(0)
    net = build_network(spec, case, width, depth).double()
    coll = make_collocation(spec, case.tube, str(case.path))
    report = warm_start(net, spec, case, coll, plan=path, setting="plan", quick=True)
    assert report.follows_plan and report.max_centre_error <= result.robustness
    # independently of the report: the centre on a finer grid than the fit's
    t = np.linspace(0.0, spec.horizon, 8001)
    goal, _, margin = plan_path(path, t)
    with torch.no_grad():
        c = net(torch.as_tensor(t, dtype=torch.float64))[0].numpy()
    assert float(np.max(np.linalg.norm(c - goal, axis=1))) <= margin


def test_a_fit_that_strays_is_reported(tmp_path: Path) -> None:
    (tmp_path / "task.stl").write_text(VISITS)
    (tmp_path / "task.yaml").write_text(SETTINGS + "tube: {width: 8, depth: 2}\n")
    case, spec = load_case_and_spec(tmp_path / "task.yaml")
    path = tmp_path / "plan.npz"
    write_plan(path, plan(spec, case), make_meta("plan", {}))
    assert network_shape(case, "plan", path) == (None, None)   # the stated network is kept
    torch.manual_seed(0)
    net = build_network(spec, case).double()
    coll = make_collocation(spec, case.tube, str(case.path))
    report = warm_start(net, spec, case, coll, plan=path, setting="plan", quick=True)
    assert not report.follows_plan and report.max_centre_error > report.margin
