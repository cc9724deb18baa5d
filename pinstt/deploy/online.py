"""The controller of a certified case as one Python call per control step.

``OnlineController("artifacts/quadrotor/verified.onnx", case="specs/quadrotor.yaml")`` loads the tube (a certified
:class:`pinstt.TubeModel`, re-checked for its case) and builds the case's two-stage law exactly
as ``pinstt simulate`` does; calling it with the time and the robot's state returns the input.
It is the Python counterpart of the generated C controller (docs/controller-on-robot.md).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.control.loop import Measurement, TubeSample


class OnlineController:
    """``u = controller(t, x, v)`` for a point-mass case, ``tau = controller(t, x, q, dq, jac)``
    for the arm (end-effector position x, joints q and speeds dq, Jacobian jac (3, 7)).

    It keeps ``tube`` (the TubeModel), ``law`` (the Python controller object, e.g.
    :class:`pinstt.control.controller.TwoStageController`), ``arm`` and ``t_final``.

    Parameters
    ----------
    tube: the case's ``verified.onnx``.
    case: its settings file (``specs/<case>.yaml``), which the tube must be certified for.
    """

    def __init__(self, tube: str | os.PathLike[str], *, case: str | os.PathLike[str]) -> None:
        """Load and re-check the tube; build the case's law."""
        from pinstt.ccode.export import case_controller
        from pinstt.ccode.source import is_arm
        from pinstt.deploy.model import TubeModel
        from pinstt.pipeline.preflight import load_case_and_spec

        self.tube = TubeModel(tube, case=case)
        settings, spec = load_case_and_spec(Path(case))
        _, self.law = case_controller(settings, spec)
        self.arm = is_arm(self.law)
        self.t_final = self.tube.t_final

    def output(self, t: float, x: Any, *state: Any) -> Any:
        """The full :class:`pinstt.control.loop.ControlOutput` (u, v_r, e_v, gamma_v) at t."""
        c, r, dc, dr = self.tube.evaluate(np.array([float(t)]))
        sample = TubeSample(float(t), c[0], float(r[0]), dc[0], float(dr[0]))
        x = np.asarray(x, dtype=float).reshape(1, -1)
        if self.arm:
            q, dq, jac = (np.asarray(a, dtype=float) for a in state)
            meas = Measurement(x, np.zeros_like(x), {"q": q.reshape(1, -1),
                                                     "dq": dq.reshape(1, -1),
                                                     "jacobian": jac.reshape(1, 3, -1)})
        else:
            (v,) = state
            meas = Measurement(x, np.asarray(v, dtype=float).reshape(1, -1))
        return self.law(sample, meas)

    def __call__(self, t: float, x: Any, *state: Any) -> np.ndarray:
        """The input at t for the measured state (see the class docstring)."""
        return self.output(t, x, *state).u[0]
