"""Entry point for ``pinstt simulate``: a case config's dicts -> plant, controller, closed loop.

The case config (``specs/<case>.yaml``) has the sections this module reads::

    system: {model: double_integrator, dim: 3, velocity_limit: 2.0, acceleration_limit: 4.0,
             initial_state: [1, 1, 1], initial_velocity: [0, 0, 0]}
    controller: {psi: {kind: tanh_cubic, gain: 5}, p_v: 0.4, q_v: 0.002, mu_v: 2.0,
                 a_r_bar: 2.5}
    scenarios: {nominal: {disturbance: none},
                random: {disturbance: random, bound: 0.3, seed: 1},
                worst_case: {disturbance: worst_case, bound: 0.3}}
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from pinstt.control import params
from pinstt.control.controller import TwoStageController
from pinstt.control.feasibility import check_input, check_velocity
from pinstt.errors import ConfigError
from pinstt.sim.closed_loop import RobustnessFn, SimulationResult, simulate
from pinstt.control.loop import Plant
from pinstt.systems.double_integrator import DoubleIntegrator
from pinstt.case.robots import load, robot

def make_plant(system_cfg: Mapping[str, Any], scenario_cfg: Mapping[str, Any] | None) -> Plant:
    """The plant of the robot ``system.model`` names (its declaration in
    :mod:`pinstt.case.robots`), with the scenario's disturbance."""
    if not isinstance(system_cfg, Mapping):
        raise ConfigError("system: expected a mapping")
    return load(robot(system_cfg.get("model")).plant).from_config(system_cfg, scenario_cfg)


def controller_for_case(case: Any, scenario: str | None = None) -> Any:
    """The case's two-stage controller with its plant's limits (``case``: a loaded CaseConfig).

    Call it with a :class:`~pinstt.control.loop.TubeSample` and a
    :class:`~pinstt.control.loop.Measurement`; it returns the input within the input limit."""
    scenario_cfg = case.scenarios.get(scenario) if scenario else None
    return make_plant(case.system, scenario_cfg).make_controller(case.controller)


def _raw_p_v(controller_cfg: Mapping[str, Any], dim: int) -> Any:
    """p_v as written: a scalar stays a scalar (the paper's feas1 arithmetic uses it as ||p_v||)."""
    value = controller_cfg.get("p_v")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    return params.vector(controller_cfg, "p_v", dim, "controller")


def feasibility(plant: Plant, controller: Any, controller_cfg: Mapping[str, Any],
                lipschitz: tuple[float, float] | None,
                observed: tuple[float, float]) -> dict[str, Any]:
    """feas1 / feas2 of a double-integrator run with its two-stage controller, as JSON.

    ``feas1``/``feas2`` are the paper's conditions as printed (a scalar p_v counts as ||p_v||);
    ``feas1_strict``/``feas2_strict`` are what the proof needs: ||p_v|| over every axis of the
    per-axis funnel, and the bounds scaled by Psi(1). feas1 uses the declared (L_c, L_r) if
    given, else the tube's rates observed on the grid. Other plants: not applicable here.
    """
    if not (isinstance(plant, DoubleIntegrator) and isinstance(controller, TwoStageController)):
        return {"applicable": False}
    if controller.law != "paper":
        return {"applicable": False, "reason": "the feedforward law's conditions are proven by "
                "'pinstt verify' (the certificate's tracking part, docs/tracking-proof.md)"}
    funnel, dist = controller.funnel, plant.disturbance
    lc, lr = lipschitz if lipschitz is not None else observed
    out: dict[str, Any] = {"applicable": True, "lipschitz_source":
                           "declared" if lipschitz is not None else "observed on the grid"}
    a_r_bar = (params.vector(controller_cfg, "a_r_bar", funnel.dim, "controller")
               if "a_r_bar" in controller_cfg else None)
    forms = {"": (_raw_p_v(controller_cfg, funnel.dim), None),
             "_strict": (funnel.p_v, controller.psi)}
    for suffix, (p_v, psi) in forms.items():
        feas1 = check_velocity(controller.vbar, lc, lr, p_v, psi=psi, d_bar=dist.position_bound)
        out["feas1" + suffix] = {"passed": feas1.passed, "margin": feas1.margin, **feas1.detail}
        if a_r_bar is not None:
            feas2 = check_input(controller.taubar, p_v=funnel.p_v, q_v=funnel.q_v,
                                mu_v=funnel.mu_v, a_r_bar=a_r_bar, w_bar=dist.bound, psi=psi)
            out["feas2" + suffix] = {"passed": feas2.passed, "margin": feas2.margin,
                                     **feas2.detail}
    return out


def run_scenario(tube: Any, system_cfg: Mapping[str, Any], controller_cfg: Mapping[str, Any],
                 scenario_cfg: Mapping[str, Any] | None, t_final: float | None = None,
                 dt: float = 0.01, rollouts: int = 1, robustness_fn: RobustnessFn | None = None,
                 regions_for_scene: Mapping[str, Any] | None = None, *,
                 lipschitz: tuple[float, float] | None = None,
                 keep_rollouts: int | None = None,
                 progress: Callable[[int, int], None] | None = None,
                 reference: Any = None, substeps: int = 1,
                 float32_bound: float | None = None,
                 controller_wrapper: Callable[[Any], Any] | None = None) -> SimulationResult:
    """Simulate one scenario of a case.

    Parameters
    ----------
    tube: TubeModel (or anything with ``evaluate(t) -> (c, r, dc, dr)``, or such a callable).
    system_cfg, controller_cfg: the case config's ``system:`` and ``controller:`` dicts.
    scenario_cfg: one entry of ``scenarios:`` (e.g. ``{disturbance: random, bound: 0.3,
        seed: 1}``); None means no disturbance.
    t_final: horizon (s); default ``tube.t_final``.
    dt: control and integration step (s).
    rollouts: R disturbance realisations simulated at once (Monte Carlo).
    robustness_fn: ``f(trajectory (T, m), dt) -> rho`` (the STL semantics), per rollout.
    regions_for_scene: ``{name: shape}`` kept on the result for ``write_simulation_log``.
    lipschitz: declared (L_c, L_r) for the feas1 report (default: rates observed on the grid).
    keep_rollouts: rollouts with full per-step records (default all).
    progress: ``f(steps done, steps in all)``, called as the closed loop advances.
    reference, substeps, float32_bound: the certified float64 tube for the continuous-time
        check (:func:`pinstt.sim.closed_loop.simulate`; ``lipschitz`` bounds it between checks).
    controller_wrapper: ``f(controller) -> controller`` run in the loop instead of the case's
        Python controller (e.g. the compiled one, :class:`pinstt.ccode.build.CompiledLoop`).

    Returns the :class:`SimulationResult`; its summary has a ``feasibility`` entry.
    """
    if t_final is None:
        t_final = getattr(tube, "t_final", None)
        if t_final is None:
            raise ConfigError("t_final: not given and the tube has no t_final")
    if isinstance(rollouts, bool) or not isinstance(rollouts, int) or rollouts < 1:
        raise ConfigError(f"rollouts: expected a positive integer, got {rollouts!r}")
    plant = make_plant(system_cfg, scenario_cfg)
    controller = plant.make_controller(controller_cfg)
    in_loop = controller if controller_wrapper is None else controller_wrapper(controller)
    result = simulate(tube, plant, in_loop, float(t_final), dt, rollouts=rollouts,
                      robustness_fn=robustness_fn, keep_rollouts=keep_rollouts,
                      a_r_bar=controller_cfg.get("a_r_bar"), progress=progress,
                      reference=reference, substeps=substeps, lipschitz=lipschitz,
                      float32_bound=float32_bound)
    result.regions = regions_for_scene
    tube_stats = result.summary["tube"]
    result.summary["feasibility"] = feasibility(
        plant, controller, controller_cfg, lipschitz,
        (tube_stats["max_center_rate"], tube_stats["max_radius_rate"]))
    result.summary["scenario"] = dict(scenario_cfg or {"disturbance": "none"})
    return result
