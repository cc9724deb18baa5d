"""Write the generated controller for a certified tube, once it is compiled and checked.

Called by ``pinstt export --controller`` after the certificate is re-derived (the same
custody checks as the ONNX model). Before the two files are written, the code is compiled with
the system C compiler and run: its tube at the probe times must lie within the proven float32
bound of each time's cell (as onnxruntime's must for the ONNX model), and its input at random
states must agree with the Python controller within :mod:`pinstt.ccode.agreement`'s bound.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.ccode.agreement import input_difference_bound
from pinstt.ccode.build import CompiledController, compile_shared
from pinstt.ccode.source import is_arm, write_sources
from pinstt.certify.bounds import evaluate
from pinstt.certify.export import check_deployed, proven_float32_bound
from pinstt.certify.params import NetParams
from pinstt.errors import CertificateError
from pinstt.control.loop import Measurement, TubeSample

#: random states at which the compiled law is compared with the Python one before writing
AGREEMENT_STATES = 200


@dataclass(frozen=True)
class ControllerCheck:
    """What export proved and observed about the generated controller."""

    bound: float  # proven float32 bound of its tube (the ONNX model's: the same operations)
    observed: float  # largest tube error seen at the probe times
    observed_where: str
    worst_input_ratio: float  # largest |u_c - u_python| over its bound at random states


def own_kernels_within_the_model() -> None:
    """Refuse to export unless every function of the generated code is proven at least as
    accurate as the float32 bound assumes (then that bound, and the tracking proof's delta built
    on it, cover the C code)."""
    from pinstt.ccode.mathlib import C_FUNC_ACCURACY
    from pinstt.certify.float32 import FUNC_ACCURACY

    for name, (abs_c, rel_c) in C_FUNC_ACCURACY.items():
        abs_m, rel_m = FUNC_ACCURACY[name]
        if not (abs_c <= abs_m and rel_c <= rel_m):
            raise CertificateError(f"the generated code's {name} is proven to (abs {abs_c:.3g}, "
                                   f"rel {rel_c:.3g}), above the accuracy the float32 bound "
                                   f"assumes (abs {abs_m:.3g}, rel {rel_m:.3g}); the controller "
                                   "was not written")


def case_controller(case: Any, spec: Any) -> tuple[Any, Any]:
    """(plant, controller) of a case exactly as ``pinstt simulate`` builds them."""
    from pinstt.sim.scenario import make_plant
    from pinstt.systems.settings import system_settings

    plant = make_plant(system_settings(case, spec), None)
    return plant, plant.make_controller(case.controller)


def load_compiled(folder: Path, build_dir: Path, controller: Any, dim: int) -> CompiledController:
    """Compile the controller in ``folder`` into ``build_dir`` and load it."""
    lib = compile_shared(folder, build_dir)
    return CompiledController(lib, arm=is_arm(controller), m=dim,
                              p=int(controller.taubar.shape[0]))


def random_states(controller: Any, plant: Any, net: NetParams, count: int,
                  seed: int = 0) -> list[tuple[float, TubeSample, Measurement]]:
    """``count`` random (t, float64 tube sample, measurement) around the certified tube: x
    within two radii of the centre, velocities (and for the arm joints and Jacobians) spread
    over the limits."""
    rng = np.random.default_rng(seed)
    times = rng.uniform(0.0, net.t_final, count)
    c, r, dc, dr = evaluate(net, times)
    out = []
    vlim = np.asarray(plant.velocity_limit, dtype=float)
    for k, t in enumerate(times):
        x = c[k] + rng.normal(size=net.dim) * r[k]
        sample = TubeSample(float(t), c[k], float(r[k]), dc[k], float(dr[k]))
        if is_arm(controller):
            q = np.asarray(plant.q0) + rng.normal(scale=0.3, size=vlim.size)
            extra = {"q": q[None], "dq": (rng.uniform(-1, 1, vlim.size) * vlim)[None],
                     "jacobian": rng.normal(scale=0.4, size=(1, net.dim, vlim.size))}
            out.append((float(t), sample, Measurement(x[None], np.zeros((1, net.dim)), extra)))
        else:
            v = rng.uniform(-1.0, 1.0, net.dim) * vlim
            out.append((float(t), sample, Measurement(x[None], v[None])))
    return out


def compiled_step(compiled: CompiledController, t: float, meas: Measurement) -> np.ndarray:
    """The compiled input for rollout 0 of ``meas`` at t."""
    if compiled.arm:
        ex = meas.extra
        return compiled.control_ex(t, meas.x[0], ex["q"][0], ex["dq"][0], ex["jacobian"][0])[1][0]
    return compiled.control_ex(t, meas.x[0], meas.v[0])[1][0]


def agreement_ratio(compiled: CompiledController, controller: Any, plant: Any, net: NetParams,
                    bound: float, count: int = AGREEMENT_STATES, seed: int = 0) -> float:
    """Largest |u_compiled - u_python| over its bound, at random states; the Python controller
    reads the float64 network (within ``bound`` of the compiled tube)."""
    worst = 0.0
    for t, sample, meas in random_states(controller, plant, net, count, seed):
        ref = controller(sample, meas)
        limit = input_difference_bound(controller, sample, compiled.tube(t), meas, ref, bound)
        diff = np.abs(compiled_step(compiled, t, meas) - ref.u[0])
        worst = max(worst, float(np.max(diff / limit[0])))
    return worst


def export_c(net: NetParams, folder: Path, controller: Any, plant: Any,
             provenance: dict[str, Any], probe: np.ndarray, tolerance: float,
             cells: int) -> ControllerCheck:
    """Write ``folder/controller.{h,c}`` once its float32 tube is proven within tolerance and
    the compiled code passed both checks (CertificateError otherwise; nothing is written)."""
    own_kernels_within_the_model()
    bound = proven_float32_bound(net, cells, tolerance, "controller")
    provenance = {**provenance, "float32_error_bound": repr(bound.worst)}
    with tempfile.TemporaryDirectory(prefix="pinstt-c-") as tmp:
        staging = Path(tmp)
        write_sources(staging, net, controller, provenance)
        compiled = load_compiled(staging, staging, controller, net.dim)
        other = np.linspace(float(probe.min()), float(probe.max()), 7)
        observed, where = check_deployed(
            net, [probe, other], bound, lambda batch: list(compiled.tube_many(batch)),
            "the compiled controller's float32 tube",
            "this compiler or C library breaks the arithmetic the bound assumes; the controller "
            "was not written")
        ratio = agreement_ratio(compiled, controller, plant, net, bound.worst)
        if not ratio <= 1.0:
            raise CertificateError(f"the compiled controller's input differs from the Python "
                                   f"controller's by {ratio:.3g} times the proven bound at a "
                                   "random state; the controller was not written")
    write_sources(folder, net, controller, provenance)
    return ControllerCheck(bound.worst, observed, where, ratio)
