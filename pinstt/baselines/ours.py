"""PINSTT's own row: the shipped tube (verified.onnx) and controller, timed from the workflow's logs."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.baselines.common import BaselineResult

#: Offline stages the issue counts as synthesis (export is a format conversion, listed apart).
OFFLINE_STAGES = ("sample", "plan", "train", "verify")


def stage_seconds(case: str, artifacts: str | Path = "artifacts", column: str = "s") -> dict[
        str, float]:
    """Seconds of each stage from ``artifacts/<case>/logs/<stage>.benchmark.tsv``.

    column: ``s`` (wall) or ``cpu_time`` (the job's CPU seconds, less sensitive to a loaded
    machine).
    """
    out: dict[str, float] = {}
    for path in sorted(Path(artifacts, case, "logs").glob("*.benchmark.tsv")):
        with path.open() as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
        if rows and rows[-1].get(column) not in (None, "", "NA"):
            out[path.name.split(".")[0]] = float(rows[-1][column])
    return out


def offline_seconds(case: str, artifacts: str | Path = "artifacts", column: str = "s") -> float:
    """sample + plan + train + verify (the stages the case ran), wall or CPU seconds."""
    times = stage_seconds(case, artifacts, column)
    return float(sum(times.get(s, 0.0) for s in OFFLINE_STAGES))


def simulate(case: str, scenario: dict[str, Any] | str = "nominal", specs: str | Path = "specs",
             artifacts: str | Path = "artifacts", tube_file: str = "verified.onnx") -> tuple[
        BaselineResult, Any]:
    """Run the case's certified tube in one scenario (a name of the case's or a dict).

    Returns the :class:`BaselineResult` (online time: the controller's own measured time) and
    the raw :class:`pinstt.sim.closed_loop.SimulationResult`.
    """
    from pinstt.commands.common import load_case_and_spec
    from pinstt.commands.simulate import system_settings
    from pinstt.sim.scenario import run_scenario
    from pinstt.stl.semantics import robustness
    from pinstt.tube.model import TubeModel

    case_path = Path(specs, f"{case}.yaml")
    cfg, spec = load_case_and_spec(case_path)
    name = scenario if isinstance(scenario, str) else "custom"
    scen = cfg.scenarios[scenario] if isinstance(scenario, str) else scenario
    dt = float(cfg.simulation["dt"])
    tube = TubeModel(Path(artifacts, case, tube_file), case=case_path)
    res = run_scenario(tube, system_settings(cfg, spec), cfg.controller, scen,
                       t_final=spec.horizon, dt=dt,
                       robustness_fn=lambda x, step: float(robustness(spec, np.asarray(x), step)),
                       lipschitz=(float(cfg.tube["L_c"]), float(cfg.tube["L_r"])))
    x = res.x[:, 0, :]
    u = res.u[:-1, 0, :] if len(res.u) == len(x) else res.u[:, 0, :]
    rho = float(res.robustness[0])
    ns = np.asarray(res.controller_ns, dtype=float)
    ulim = np.asarray(res.input_limit, dtype=float).ravel()
    result = BaselineResult("PINSTT (ours)", case, name, offline_seconds(case, artifacts),
                            float(ns.sum() * 1e-9), x, u, rho, bool(rho > 0.0),
                            float(ns.mean() * 1e-9) if ns.size else 0.0,
                            "certified tube, model-free controller",
                            {"min_margin": float(np.min(res.margin[:, 0])),
                             "offline_cpu_s": offline_seconds(case, artifacts, "cpu_time"),
                             "max_u_ratio": float(np.max(np.abs(u) / ulim)) if u.size else 0.0,
                             "tracking_proven": bool(getattr(tube, "tracking_proven", False))})
    return result, res
