"""`pinstt simulate`: closed loop through verified.onnx -> sim/<scenario>.mcap + .json summary."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from pinstt.commands.common import (add_case_argument, case_files, conventional_output,
                                    stage_outputs)
from pinstt.errors import ConfigError, GuaranteeViolation
from pinstt.pipeline.preflight import MAX_ROLLOUTS, MAX_SIM_STEPS, load_case_and_spec
from pinstt.stl.semantics import robustness
from pinstt.systems.settings import system_settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_case_argument(parser)
    parser.add_argument("--tube", required=True, type=Path, help="verified.onnx")
    parser.add_argument("--scenario", default="nominal",
                        help="the scenario to run: a key of the settings' scenarios: section "
                             "(default: nominal)")
    parser.add_argument("-o", "--output", type=Path,
                        help="MCAP log to write; the summary goes beside it as .json (default: "
                             "artifacts/<case>/sim/<scenario>.mcap, where the workflow puts it)")
    parser.add_argument("--rollouts", type=int, help="Monte Carlo rollouts (default: simulation.rollouts)")
    parser.add_argument("--dt", type=float, help="control step in s (default: simulation.dt)")
    parser.add_argument("--quiet", action="store_true",
                        help="no progress of the closed loop (shown for more than one rollout)")
    parser.add_argument("--substeps", type=int, default=None,
                        help="checks of the guarantee per control step over continuous time "
                             "(default 8; 1: the control samples only)")
    parser.add_argument("--controller", choices=("python", "c"), default="python",
                        help="run the Python controller (default) or the generated C controller, "
                             "compiled with the system C compiler and checked against the Python "
                             "one at every step (docs/controller-on-robot.md)")
    parser.add_argument("--c-source", type=Path, metavar="DIR",
                        help="the folder of controller.c and controller.h (default: controller/ "
                             "beside the tube)")
    parser.add_argument("--uncertified", action="store_true",
                        help="run a tube not certified for this case (the log and summary are "
                             "labelled UNCERTIFIED)")



def log_bytes(horizon: float, dt: float, rollouts: int, dim: int) -> int:
    """A floor on the simulation log's size: per step, a few compressed numbers per component
    of each logged rollout (write_simulation_log logs at most 10)."""
    steps = int(round(horizon / dt)) + 1
    return steps * (64 + 16 * min(rollouts, 10) * dim)


def run(args: argparse.Namespace) -> int:
    from pinstt.deploy.model import TubeModel
    from pinstt.sim.closed_loop import write_simulation_log
    from pinstt.sim.scenario import run_scenario

    args.output = conventional_output(args, f"artifacts/<case>/sim/{args.scenario}.mcap")

    case, spec = load_case_and_spec(args.case)
    if args.scenario not in case.scenarios:
        raise ConfigError(f"{case.path}: no scenario '{args.scenario}' (known: "
                          f"{', '.join(case.scenarios)}); add it under 'scenarios:'")
    if args.rollouts is not None and not 1 <= args.rollouts <= MAX_ROLLOUTS:
        raise ConfigError(f"--rollouts {args.rollouts}: expected 1 to {MAX_ROLLOUTS} rollouts")
    if args.dt is not None and not spec.horizon / MAX_SIM_STEPS <= args.dt <= spec.horizon:
        raise ConfigError(f"--dt {args.dt:g}: expected a step in [{spec.horizon / MAX_SIM_STEPS:g}, "
                          f"{spec.horizon:g}] s (at most {MAX_SIM_STEPS} steps over the horizon)")
    from pinstt.sim.continuous import SUBSTEPS

    substeps = SUBSTEPS if args.substeps is None else args.substeps
    if not 1 <= substeps <= 1000:
        raise ConfigError(f"--substeps {substeps}: expected 1 to 1000 checks per step")
    dt = float(case.simulation["dt"] if args.dt is None else args.dt)
    rollouts = int(case.simulation["rollouts"] if args.rollouts is None else args.rollouts)
    outputs = stage_outputs({"log": args.output, "summary": args.output.with_suffix(".json")},
                            {**case_files(case), "tube": args.tube},
                            need={"log": log_bytes(spec.horizon, dt, rollouts, spec.layout.dim)})
    tube = TubeModel(args.tube, case=args.case, uncertified=args.uncertified)
    label = "certified" if tube.certified else "UNCERTIFIED"
    if not tube.certified:
        print(f"{args.tube}: UNCERTIFIED tube (--uncertified): nothing about this run is "
              f"guaranteed; the log and summary are labelled UNCERTIFIED")
    # robustness of the actual trajectory, sampled at the control step; the spec's interval
    # bounds must be multiples of dt (true for the default 0.01 s and every shipped case)
    def rho(traj: np.ndarray, step: float) -> float:
        return float(robustness(spec, np.asarray(traj), step))

    from pinstt.util.progress import Progress

    loop, build = None, None
    if args.controller == "c":
        import tempfile

        from pinstt.ccode.loop import compiled_loop

        if not tube.certified:
            raise ConfigError("--controller c: needs a certified tube (drop --uncertified): the C "
                              "code is checked against the certified weights the tube carries")
        build = tempfile.TemporaryDirectory(prefix="pinstt-c-")
        folder = args.c_source or args.tube.parent / "controller"
        loop = compiled_loop(folder, tube, case, spec, Path(build.name))
    steps = int(round(spec.horizon / dt)) + 1
    with Progress(steps, f"simulate {rollouts} rollouts", unit="step",
                  enabled=rollouts > 1 and not args.quiet) as bar:
        result = run_scenario(tube, system_settings(case, spec), case.controller,
                              case.scenarios[args.scenario], t_final=spec.horizon, dt=dt,
                              rollouts=rollouts, robustness_fn=rho,
                              regions_for_scene=dict(spec.regions),
                              lipschitz=(float(case.tube["L_c"]), float(case.tube["L_r"])),
                              progress=lambda done, total: bar.set(done),
                              reference=tube.evaluate_float64 if tube.certified else None,
                              substeps=substeps, float32_bound=tube.float32_bound,
                              controller_wrapper=None if loop is None else loop.wrap)
    if loop is not None:
        result.summary["compiled_controller"] = loop.report()
        build.cleanup()
    from pinstt.sim.guarantee import coverage, judge
    from pinstt.stl.roles import region_roles

    tracking_proven = tube.certified and tube.tracking_proven
    reasons = coverage(case.system, case.scenarios[args.scenario], dt,
                       float(case.simulation["dt"]), spec.layout.dim)
    verdict = judge(result.summary, tracking_proven, reasons)
    result.summary["guarantee"] = verdict
    if isinstance(result.summary, dict):
        result.summary["certification"] = label
    with outputs:
        mcap_path, summary_path = write_simulation_log(
            result, args.output, roles=region_roles(spec),
            inputs={"spec": case.spec_path, "case": case.path, "tube": args.tube},
            seed=case.scenarios[args.scenario].get("seed"),
            extra_meta={"scenario": args.scenario, "case": case.name, "certification": label,
                        "components": list(spec.layout.components),
                        "agent_names": list(spec.layout.agents)})
    summary = json.loads(Path(summary_path).read_text())["summary"]
    print(format_summary(mcap_path, args.scenario, summary)
          + ("" if tube.certified else "\n  UNCERTIFIED tube: no guarantee holds for this run"))
    compiled = result.summary.get("compiled_controller")
    if compiled is not None and not compiled["within_bound"]:
        raise GuaranteeViolation(
            f"{mcap_path}: the compiled controller's input differs from the Python controller's "
            f"by {compiled['max_difference_over_bound']:.3g} times the proven bound (largest "
            f"|u_c - u| = {compiled['max_abs_u_difference']:.3g}); log and summary kept "
            f"({summary_path}); please report this.")
    if verdict["violated"]:
        raise GuaranteeViolation(
            f"{mcap_path}: GUARANTEE BROKEN: the tracking proof covers scenario "
            f"'{args.scenario}', yet the closed loop {'; '.join(verdict['broken'])}. "
            f"Log and summary kept ({summary_path}); please report this.")
    return 0


def format_summary(mcap_path: Path, scenario: str, s: dict) -> str:
    """A few lines a person reads: tube, input bound, task, timing (the JSON has the rest)."""
    from pinstt.util.progress import plural

    stl, tube, inp, fun = s["stl"], s["tube"], s["input"], s["funnel"]
    step = s["timing"].get("single_rollout_step_us") or {}
    lines = [
        f"{mcap_path}: scenario '{scenario}', {plural(s['rollouts'], 'rollout')}, "
        f"{plural(s['steps'], 'step')} of {s['dt']:g} s",
        f"  tube:   {plural(tube['exits'], 'exit')}, min margin r - ||x - c|| = {tube['min_margin']:.4g} m",
        f"  input:  max |u_i|/ubar_i = {inp['max_abs_over_limit']:.3f}, "
        f"{plural(inp['violations'], 'violation')}",
        f"  task:   {stl['satisfied_count']}/{s['rollouts']} satisfied, min robustness "
        f"{stl['min_robustness']:+.4g}",
        f"  funnel: max |e_v|/gamma_v = {fun['max_abs_e_v_over_gamma']:.3g} "
        f"({plural(fun['rollouts_outside'], 'rollout')} left it)",
    ]
    if step:
        lines.append(f"  controller: {step['median']:.2f} us/step median, {step['p99']:.2f} p99")
    cont = s.get("continuous")
    if cont:
        fun_c = cont["funnel"] or {}
        lines.append(f"  continuous time ({cont['method']}, {cont['substeps']} per step, float64 "
                     f"tube): {cont['tube']['exits']} exits, min margin "
                     f"{cont['tube']['min_margin']:.4g} m, lower bound between checks "
                     f"{cont['tube']['continuous_lower_bound']:.4g} m"
                     + (f"; max |e_v|/gamma_v {fun_c['max_abs_e_v_over_gamma']:.3g}"
                        if fun_c else "")
                     + f"; float32 error {cont['float32']['max_cover_error']:.3g} "
                       f"(proven <= {cont['float32']['proven_bound']:.3g})")
    compiled = s.get("compiled_controller")
    if compiled:
        lines.append(f"  compiled: C controller in the loop ({compiled['steps']} steps); max "
                     f"|u_c - u_python| = {compiled['max_abs_u_difference']:.3g}, "
                     f"{compiled['max_difference_over_bound']:.2g} of its proven bound")
    g = s.get("guarantee")
    if g:
        if g["stress_test"]:
            why = "; ".join(g["outside_model_class"])
            lines.append(f"  proof:  stress test, outside the certified model class ({why})")
        elif g["covered_by_proof"]:
            lines.append("  proof:  covered by the tracking proof: "
                         + ("VIOLATED" if g["violated"] else "held"))
        else:
            lines.append("  proof:  tracking NOT proven for this tube; nothing guaranteed")
    lines.append(f"  summary: {Path(mcap_path).with_suffix('.json')}")
    return "\n".join(lines)
