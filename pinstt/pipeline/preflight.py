"""Checks every stage runs first: all settings the later stages read, and the work they imply.

A setting that only ``verify`` or ``simulate`` reads (a velocity limit, a scenario's keys, the
controller's Psi) is checked here as well, so a bad one is refused by ``sample`` in a second,
not by ``verify`` after the training time is spent. Sizes (time points, ball samples, network
size, simulation steps) are estimated before anything is allocated and refused beyond a limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pinstt.case.config import CaseConfig, load_case, per_axis
from pinstt.case.robots import robot
from pinstt.control import params
from pinstt.errors import ConfigError
from pinstt.stl import ir, parse_file

#: memory one stage may plan to use (bytes); a larger estimate is refused before allocating
MEMORY_LIMIT = 4 * 2**30
#: training work (epochs x time points x width^2 x depth multiply-adds) beyond which it would
#: run for many hours on a CPU
WORK_LIMIT = 1e14
#: most time points on the collocation / verification grid
MAX_TIME_POINTS = 2_000_000
#: most control steps of one simulated run
MAX_SIM_STEPS = 10_000_000
#: most Monte Carlo rollouts of one simulate run (the schema caps simulation.rollouts too)
MAX_ROLLOUTS = 100_000


@dataclass(frozen=True)
class Sizes:
    """The sizes a case implies, estimated from its settings and spec (no allocation)."""

    time_points: float
    ball_samples: float
    network_bytes: float
    sampled_bytes: float
    train_work: float
    sim_steps: float
    sim_bytes: float


def _gib(n: float) -> str:
    """Bytes in GiB, short."""
    return f"{n / 2**30:.3g} GiB"


def estimate(case: CaseConfig, spec: ir.Spec) -> Sizes:
    """Sizes of the collocation set, the network passes and the simulation of ``case``."""
    tube, training, sim = case.tube, case.training, case.simulation
    points = spec.horizon / float(tube["grid_spacing"]) + 1
    n = spec.layout.agent_dim
    if n >= 2:
        balls = float(tube["directions"]) ** (n - 1) * float(tube["fractions"])
    else:
        balls = 2.0 * float(tube["fractions"])
    width, depth = float(tube["width"]), float(tube["depth"])
    # values, time derivatives and interval bounds of every hidden layer, with autograd's copies
    network = points * width * depth * 8 * 16
    sampled = points * balls * spec.layout.dim * 8 * 4 if tube["robustness"] == "sampled" \
        else balls * n * 8
    work = float(training["max_epochs"]) * points * width * width * depth
    steps = spec.horizon / float(sim["dt"]) + 1
    # state, velocity, reference, control, tube and margins per rollout and step
    sim_bytes = steps * float(sim["rollouts"]) * spec.layout.dim * 8 * 12
    return Sizes(points, balls, network, sampled, work, steps, sim_bytes)


def check_sizes(case: CaseConfig, spec: ir.Spec) -> None:
    """Refuse settings whose estimated memory or work is beyond the limits, naming the key."""
    s, path, h = estimate(case, spec), case.path, spec.horizon
    spacing = float(case.tube["grid_spacing"])
    if s.time_points > MAX_TIME_POINTS:
        raise ConfigError(f"{path}: key 'tube.grid_spacing' = {spacing:g} gives {s.time_points:.3g} "
                          f"time points over the horizon of {h:g} s (limit {MAX_TIME_POINTS}); "
                          f"use a spacing of at least {h / (MAX_TIME_POINTS - 1):.3g} s")
    if s.network_bytes > MEMORY_LIMIT:
        raise ConfigError(f"{path}: keys 'tube.width' = {case.tube['width']}, 'tube.depth' = "
                          f"{case.tube['depth']} and 'tube.grid_spacing' = {spacing:g} need about "
                          f"{_gib(s.network_bytes)} to evaluate the network on "
                          f"{s.time_points:.3g} time points (limit {_gib(MEMORY_LIMIT)}); use a "
                          "smaller network or a coarser grid")
    if s.sampled_bytes > MEMORY_LIMIT:
        raise ConfigError(f"{path}: keys 'tube.directions' = {case.tube['directions']} and "
                          f"'tube.fractions' = {case.tube['fractions']} give {s.ball_samples:.3g} "
                          f"ball samples, about {_gib(s.sampled_bytes)} (limit "
                          f"{_gib(MEMORY_LIMIT)}); use fewer directions or fractions")
    if s.train_work > WORK_LIMIT:
        raise ConfigError(f"{path}: key 'training.max_epochs' = {case.training['max_epochs']} with "
                          f"{s.time_points:.3g} time points and a {case.tube['width']}-wide, "
                          f"{case.tube['depth']}-deep network is about {s.train_work:.3g} "
                          f"multiply-adds (limit {WORK_LIMIT:g}, hours of CPU); lower it")
    dt = float(case.simulation["dt"])
    if s.sim_steps > MAX_SIM_STEPS:
        raise ConfigError(f"{path}: key 'simulation.dt' = {dt:g} gives {s.sim_steps:.3g} control "
                          f"steps over {h:g} s (limit {MAX_SIM_STEPS}); use dt >= "
                          f"{h / (MAX_SIM_STEPS - 1):.3g} s")
    if s.sim_bytes > MEMORY_LIMIT:
        raise ConfigError(f"{path}: key 'simulation.rollouts' = {case.simulation['rollouts']} at "
                          f"dt {dt:g} s needs about {_gib(s.sim_bytes)} of records (limit "
                          f"{_gib(MEMORY_LIMIT)}); use fewer rollouts or a larger dt")
    if dt > h:
        raise ConfigError(f"{path}: key 'simulation.dt' = {dt:g} s is longer than the horizon "
                          f"({h:g} s)")


def _in_file(exc: ConfigError, case: CaseConfig, where: str = "") -> ConfigError:
    """``exc`` with the settings file (and e.g. the scenario) named, if it does not say so."""
    message = str(exc)
    if message.startswith(str(case.path)):
        return exc
    return ConfigError(f"{case.path}: {where}{message}")


def _later_stage_settings(case: CaseConfig, spec: ir.Spec) -> None:
    """What verify (feas1/feas2, initial velocity) and simulate (plant, controller) read."""
    from pinstt.certify.psi import make_psi

    system, ctrl = case.system, case.controller
    make_psi(ctrl.get("psi"))
    if not robot(system["model"]).point_mass:  # an arm's plant reads its own keys (_scenarios)
        return
    n, path = spec.layout.dim, case.path
    # verify's feasibility conditions read these per axis of the whole signal
    for key in ("velocity_limit", "acceleration_limit"):
        if key not in system:
            raise ConfigError(f"key 'system.{key}': missing; verify (feas1, feas2) and simulate "
                              f"need the robot's {key.replace('_', ' ')} (a number, or one per "
                              f"axis: {', '.join(spec.layout.names())})")
        per_axis(system[key], n, f"system.{key}", path)
    per_axis(system.get("disturbance_bound", 0.0), n, "system.disturbance_bound", path)
    if "velocity_limit" in ctrl:
        per_axis(ctrl["velocity_limit"], n, "controller.velocity_limit", path)
    for key in ("p_v", "q_v", "mu_v", "a_r_bar"):  # optional where the funnel is derived
        if key in ctrl:
            per_axis(ctrl[key], n, f"controller.{key}", path)
    params.vector(system, "initial_velocity", n, "system", default=0.0)
    from pinstt.certify.tracking import mass_ratio_range

    mass_ratio_range(system, path)  # verify's model class and simulate's payloads


def _warm_start(case: CaseConfig, spec: ir.Spec) -> None:
    """The waypoints train's warm start will follow (region names, sizes, times)."""
    if not isinstance(case.training.get("warm_start"), dict):
        return
    from pinstt.certify.task import initial_state
    from pinstt.tube.waypoints import parse_waypoints

    parse_waypoints(spec, case, initial_state(spec, case))


def _scenarios(case: CaseConfig, spec: ir.Spec) -> None:
    """Build each scenario's plant and controller as simulate will (keys, kinds, sizes)."""
    from pinstt.sim.scenario import make_plant
    from pinstt.systems.settings import system_settings

    for name, scenario in case.scenarios.items():
        try:
            plant = make_plant(system_settings(case, spec), scenario)
            plant.make_controller(case.controller)
        except ImportError:  # the arm's dynamics engine is optional; simulate will say so
            return
        except ConfigError as exc:
            raise _in_file(ConfigError(_scenario_message(str(exc), name)), case) from None


def _scenario_message(message: str, name: str) -> str:
    """A plant reader's ``scenario.<key>: ...`` as ``key 'scenarios.<name>.<key>': ...``."""
    head, sep, rest = message.partition(":")
    if sep and head == "scenario":
        return f"key 'scenarios.{name}':{rest}"
    if sep and head.startswith("scenario.") and " " not in head:
        return f"key 'scenarios.{name}.{head[len('scenario.'):]}':{rest}"
    return f"scenario '{name}': {message}"


def check_agents(case: CaseConfig, spec: ir.Spec) -> None:
    """The settings' agent count and per-agent dimension against the spec's signal (before any
    per-axis or per-scenario check, whose errors would name a symptom instead)."""
    system, layout = case.system, spec.layout
    declared = (f"the spec {case.spec_path} declares {layout.n_agents} agent(s)"
                + (f" ({', '.join(layout.agents)})" if layout.agents else "")
                + f" of {layout.agent_dim} component(s) ({', '.join(layout.components)})")
    if not robot(system["model"]).point_mass:  # the signal is the arm's end-effector
        return
    agents = system.get("agents")
    if agents is not None and int(agents) != layout.n_agents:
        raise ConfigError(f"{case.path}: key 'system.agents' is {agents} but {declared}; set "
                          f"system.agents: {layout.n_agents} (or leave it out: it defaults to the "
                          "spec's count), or change the spec's 'agents' line")
    dim = system.get("dim")
    if dim is not None and int(dim) != layout.agent_dim:
        raise ConfigError(f"{case.path}: key 'system.dim' is {dim} but {declared}; set "
                          f"system.dim: {layout.agent_dim}, or change the spec's 'signal' line")
    x0 = system.get("initial_state")
    flat = [v for row in x0 for v in (row if isinstance(row, list) else [row])] \
        if isinstance(x0, list) else []
    if isinstance(x0, list) and len(flat) != layout.dim:
        per = (f"{layout.n_agents} agents x {layout.agent_dim} = " if layout.n_agents > 1 else "")
        raise ConfigError(f"{case.path}: key 'system.initial_state' has {len(flat)} number(s) but "
                          f"{declared}: it needs {per}{layout.dim} (one position per agent, "
                          "agent by agent in the order of the spec's 'agents' line)")


def check_case(case: CaseConfig, spec: ir.Spec) -> None:
    """Every check a later stage would make of ``case``, and the size limits; ConfigError if not."""
    check_agents(case, spec)
    check_sizes(case, spec)
    try:
        _later_stage_settings(case, spec)
        _warm_start(case, spec)
    except ConfigError as exc:
        raise _in_file(exc, case) from None
    _scenarios(case, spec)


def load_case_and_spec(path: Path) -> tuple[CaseConfig, ir.Spec]:
    """The validated case settings (all that any later stage reads) and its parsed spec."""
    case = load_case(path)
    spec = parse_file(case.spec_path)
    check_case(case, spec)
    return case, spec
