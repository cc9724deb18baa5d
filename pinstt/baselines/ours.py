"""PINSTT's own row: the shipped tube (verified.onnx) and controller, timed from the workflow's logs."""

from __future__ import annotations

import csv
import time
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


def same_weights(a: Any, b: Any) -> bool:
    """Whether two NetParams are the same network: every field, every array bit for bit."""
    arrays = lambda p: ([p.head_w, p.head_b, p.c_offset, p.c_scale]  # noqa: E731
                        + [x for layer in p.hidden for x in layer])
    scalars = lambda p: (p.dim, p.t_final, p.activation, p.r_floor, p.r_scale,  # noqa: E731
                         len(p.hidden))
    return scalars(a) == scalars(b) and all(
        x.shape == y.shape and np.array_equal(x, y) for x, y in zip(arrays(a), arrays(b)))


def synthesise(case: str, specs: str | Path = "specs",
               artifacts: str | Path = "artifacts") -> dict[str, Any]:
    """The case's offline stages (sample, plan when the workflow uses it, train, verify) run in
    this process and timed as the baselines are: each stage's own work, after the imports, so
    the time is the method's and not Python's start-up. Returns the stage seconds, whether the
    certificate's tube part passed, and whether the tube is the workflow's own (the same float64
    weights as ``artifacts/<case>/tube.npz``: training is deterministic)."""
    import tempfile

    from pinstt.certify.collocation import make_collocation
    from pinstt.certify.params import net_params
    from pinstt.certify.verify import verify_tube
    from pinstt.errors import ConfigError, InfeasibleError, PlanNotFoundError
    from pinstt.files.artifacts import make_meta
    from pinstt.pipeline.preflight import load_case_and_spec
    from pinstt.plan.search import plan
    from pinstt.plan.store import write_plan
    from pinstt.plan.uses import plan_stated, uses_plan
    from pinstt.tube.store import load_tube
    from pinstt.tube.train import train

    cfg, spec = load_case_and_spec(Path(specs, f"{case}.yaml"))
    seconds: dict[str, float] = {}
    clock = time.perf_counter
    start = clock()
    coll = make_collocation(spec, cfg.tube, str(cfg.path))
    seconds["sample"] = clock() - start
    with tempfile.TemporaryDirectory() as folder:
        plan_file = None
        if uses_plan(cfg.data):
            start = clock()
            try:
                found = plan(spec, cfg)
                plan_file = Path(folder, "plan.npz")
                write_plan(plan_file, found, make_meta("plan", {}, seed=None))
            except (PlanNotFoundError, InfeasibleError, ConfigError):
                if plan_stated(cfg.data):
                    raise
                plan_file = None  # the workflow's --optional plan: training starts cold
            seconds["plan"] = clock() - start
        start = clock()
        net, _ = train(spec, cfg, coll, progress=False, plan=plan_file)
        seconds["train"] = clock() - start
    start = clock()
    params = net_params(net)
    result = verify_tube(params, spec, cfg)
    seconds["verify"] = clock() - start
    stored_path = Path(artifacts, case, "tube.npz")
    same = same_weights(params, load_tube(stored_path)[0]) if stored_path.exists() else None
    return {"seconds": seconds, "total": float(sum(seconds.values())),
            "certified": bool(result.passed), "same_tube": same, "params": params}


def simulate(case: str, scenario: dict[str, Any] | str = "nominal", specs: str | Path = "specs",
             artifacts: str | Path = "artifacts", tube_file: str = "verified.onnx") -> tuple[
        BaselineResult, Any]:
    """Run the case's certified tube in one scenario (a name of the case's or a dict).

    Returns the :class:`BaselineResult` (online time: the controller's own measured time) and
    the raw :class:`pinstt.sim.closed_loop.SimulationResult`.
    """
    from pinstt.deploy.model import TubeModel
    from pinstt.pipeline.preflight import load_case_and_spec
    from pinstt.sim.scenario import run_scenario
    from pinstt.stl.semantics import robustness
    from pinstt.systems.settings import system_settings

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
