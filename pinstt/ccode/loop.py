"""The compiled controller in the closed loop (``pinstt simulate --controller c``).

The C folder is refused unless it is exactly what pinstt generates from the certified weights
the ONNX tube carries and the case's controller (:func:`pinstt.ccode.source.check_sources`);
it is then compiled and run for every rollout at every step, beside the Python controller on
the same state, whose input it must match within :mod:`pinstt.ccode.agreement`'s bound.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pinstt.ccode.agreement import input_difference_bound
from pinstt.ccode.build import CompiledController
from pinstt.errors import CertificateError
from pinstt.control.loop import ControlOutput, Measurement, TubeSample


def compiled_loop(folder: Path, tube: Any, case: Any, spec: Any, build_dir: Path) -> "CompiledLoop":
    """Check, compile and load the C controller in ``folder`` for a certified TubeModel."""
    from pinstt.ccode.export import case_controller, load_compiled
    from pinstt.ccode.source import HEADER_NAME, SOURCE_NAME, check_sources
    from pinstt.certify.custody import WEIGHTS_KEY, net_from_embedded

    net = net_from_embedded(tube.metadata[WEIGHTS_KEY], str(tube.path))
    _, controller = case_controller(case, spec)
    record, texts = check_sources(Path(folder), net, controller)
    for key in ("weights_sha256", "spec_sha256", "case_sha256"):
        if record.get(key) != tube.metadata.get(key):
            raise CertificateError(f"{folder}: was generated for another {key[:-7]} than "
                                   f"{tube.path} ({key} differs); re-run 'pinstt export "
                                   "--controller' for this tube")
    for name, text in zip((HEADER_NAME, SOURCE_NAME), texts):  # the checked bytes, compiled
        (build_dir / name).write_text(text)
    compiled = load_compiled(build_dir, build_dir, controller, net.dim)
    return CompiledLoop(compiled, float(tube.float32_bound))


class CompiledLoop:
    """The compiled controller as the closed loop's controller, checked against Python.

    At every step it calls the compiled code for every rollout and the Python controller on
    the same state, and records the largest input difference next to the bound that the
    proven float32 error of both tubes allows (:mod:`pinstt.ccode.agreement`).
    """

    def __init__(self, compiled: CompiledController, float32_bound: float) -> None:
        """``float32_bound``: the proven bound of each float32 tube against the certified one."""
        self.compiled = compiled
        self.python: Any = None
        self.float32_bound = float(float32_bound)
        self.groups = 1
        self.max_difference = 0.0
        self.worst_ratio = 0.0
        self.steps = 0
        self.outside_horizon = 0

    def wrap(self, python: Any) -> "CompiledLoop":
        """Run in place of ``python``, the case's Python controller (checked against it)."""
        self.python = python
        self.groups = getattr(python, "groups", 1)
        return self

    def agent_radii(self, r: Any) -> Any:
        """The Python controller's agent radii (for the log)."""
        return getattr(self.python, "agent_radii", lambda rr: rr)(r)

    def __call__(self, tube: TubeSample, meas: Measurement) -> ControlOutput:
        """u from the compiled code for every rollout; the Python law on the same state."""
        ref = self.python(tube, meas)
        rows = meas.x.shape[0]
        outs = [np.empty_like(ref.u), np.empty_like(ref.v_ref), np.empty_like(ref.e_v)]
        gamma = ref.gamma
        c_tube = self.compiled.tube(tube.t)
        for i in range(rows):
            if self.compiled.arm:
                ex = meas.extra
                status, got = self.compiled.control_ex(tube.t, meas.x[i], ex["q"][i],
                                                       ex["dq"][i], ex["jacobian"][i])
                u, v_ref, e_v, gamma = got[0], got[1], got[3], got[4]
            else:
                status, got = self.compiled.control_ex(tube.t, meas.x[i], meas.v[i])
                u, v_ref, e_v, gamma = got
            self.outside_horizon += int(status == 1)
            outs[0][i], outs[1][i], outs[2][i] = u, v_ref, e_v
        bound = input_difference_bound(self.python, tube, c_tube, meas, ref,
                                       2.0 * self.float32_bound)
        diff = np.abs(outs[0] - ref.u)
        self.max_difference = max(self.max_difference, float(diff.max()))
        self.worst_ratio = max(self.worst_ratio, float(np.max(diff / bound)))
        self.steps += 1
        return ControlOutput(outs[0], outs[1], outs[2], gamma)

    def describe(self) -> dict[str, Any]:
        """The Python controller's settings, marked as run compiled."""
        return {**self.python.describe(), "compiled": True}

    def report(self) -> dict[str, Any]:
        """What the run showed: the largest |u_c - u_python| and its ratio to the bound."""
        return {"steps": self.steps, "max_abs_u_difference": self.max_difference,
                "max_difference_over_bound": self.worst_ratio,
                "within_bound": self.worst_ratio <= 1.0,
                "float32_error_bound": self.float32_bound,
                "steps_outside_horizon": self.outside_horizon}
