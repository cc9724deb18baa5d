"""Tracking proof vs Monte Carlo, per case and Stage I law (issue: the closed-loop guarantee).

For every case with a trained tube (``artifacts/<case>/tube.npz``; build them with snakemake
first) and each law (the feedforward law pinstt proves, and the paper's), prints: the tracking
verdict, the proven sup |dv_r/dt| (abar_r), the feas1 / feas2 / sampled-data margins, and over
``--rollouts`` Monte Carlo rollouts at the declared disturbance bound (random, smooth) and the
largest declared mass ratio: the largest observed |dv_r/dt|, tube exits, input violations and
funnel exits. The tube is the float64 network (the deployed ONNX matches it to the tolerance).

    python benchmarks/tracking.py [--cases quadrotor,stlcg-1] [--rollouts 1000]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pinstt.case.config import CaseConfig, _merge  # noqa: E402
from pinstt.certify.bounds import evaluate, net_params  # noqa: E402
from pinstt.certify.tracking import mass_ratio_range  # noqa: E402
from pinstt.certify.verify import verify_tube  # noqa: E402
from pinstt.pipeline.preflight import load_case_and_spec  # noqa: E402
from pinstt.sim.scenario import run_scenario  # noqa: E402
from pinstt.systems.settings import system_settings  # noqa: E402
from pinstt.tube.store import load_tube  # noqa: E402

CASES = ["quadrotor", "stlcg-1", "stlcg-2", "stlfrag-1", "stlfrag-2", "omnibot", "formation"]


class Float64Tube:
    """The certified network evaluated in float64, with TubeModel's ``evaluate``."""

    def __init__(self, net) -> None:  # noqa: ANN001
        self.params = net_params(net)
        self.t_final = self.params.t_final

    def evaluate(self, t: np.ndarray):  # noqa: ANN201
        return evaluate(self.params, t)


def with_law(case: CaseConfig, law: str) -> CaseConfig:
    """The same case with another Stage I law."""
    return CaseConfig(case.path, case.name, case.spec_path,
                      _merge(case.data, {"controller": {"law": law}}))


def margin(v, name: str) -> float:  # noqa: ANN001
    """A tracking check's margin (nan when absent)."""
    for c in v.checks:
        if c.name == name:
            return c.margin
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--rollouts", type=int, default=1000)
    ap.add_argument("--artifacts", type=Path, default=ROOT / "artifacts")
    ap.add_argument("--specs", type=Path, default=ROOT / "specs")
    args = ap.parse_args()
    head = (f"{'case':<11} {'law':<11} {'tracking':<10} {'abar_r proven':>13} "
            f"{'|dv_r/dt| seen':>14} {'feas1':>8} {'feas2':>8} {'sampled':>8} "
            f"{'exits':>5} {'u viol':>6} {'funnel':>6} {'MC s':>6}")
    print(head)
    print("-" * len(head))
    for name in args.cases.split(","):
        tube_path = args.artifacts / name / "tube.npz"
        if not tube_path.exists():
            print(f"{name:<11} (no {tube_path}; run snakemake first)")
            continue
        base, spec = load_case_and_spec(args.specs / f"{name}.yaml")
        net, _ = load_tube(tube_path)
        tube = Float64Tube(net)
        for law in ("feedforward", "paper"):
            case = with_law(base, law)
            v = verify_tube(net, spec, case)
            a_r = max(v.tracking.get("a_r_bar_proven", [float("nan")]))
            scenario = {"disturbance": "random", "bound": case.system.get("disturbance_bound", 0.0),
                        "seed": 7, "mass_ratio": mass_ratio_range(case.system, case.path)[1]}
            t0 = time.perf_counter()
            res = run_scenario(tube, system_settings(case, spec), case.controller, scenario,
                               t_final=spec.horizon, dt=float(case.simulation["dt"]),
                               rollouts=args.rollouts, keep_rollouts=1,
                               lipschitz=(float(case.tube["L_c"]), float(case.tube["L_r"])))
            s = res.summary
            print(f"{name:<11} {law:<11} {'PROVEN' if v.tracking_proven else 'not proven':<10} "
                  f"{a_r:>13.4g} {s['reference']['max_abs_dv_r_dt']:>14.4g} "
                  f"{margin(v, 'feas1'):>+8.3g} {margin(v, 'feas2'):>+8.3g} "
                  f"{margin(v, 'sampled_data'):>+8.3g} {s['tube']['exits']:>5d} "
                  f"{s['input']['rollouts_with_violations']:>6d} "
                  f"{s['funnel']['rollouts_outside']:>6d} {time.perf_counter() - t0:>6.1f}")
    print(f"\n{args.rollouts} rollouts per row; exits / u viol / funnel count rollouts; "
          "margins are available minus required (> 0: holds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
