"""The contract between the closed loop, the controllers and the plants (stable interface).

Shapes: R rollouts simulated at once, m = ``signal_dim`` (the space the tube lives in: the
robot's position, the arm's end-effector position, or all agents' positions concatenated),
p = ``input_dim`` (the space the input and the Stage II funnel act in: the signal space for a
double integrator, the joint space for an arm).

A plant simulates its own dynamics and disturbances; a controller sees only the tube values,
the limits and a :class:`Measurement`. The plant picks the controller that fits it through
:meth:`Plant.make_controller`, so an arm can map Stage I through its Jacobian while a double
integrator uses the plain two-stage law.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class TubeSample:
    """The tube at one time t: centre ``c`` (m,), radius ``r`` (scalar, or (K,) one per agent)
    and their time derivatives ``dc`` (m,), ``dr`` (like r)."""

    t: float
    c: np.ndarray
    r: np.ndarray | float
    dc: np.ndarray
    dr: np.ndarray | float


@dataclass(frozen=True)
class Measurement:
    """What a plant lets a controller see: position ``x`` (R, m) and velocity ``v`` (R, m) in
    signal space, plus plant-specific arrays in ``extra`` (e.g. ``q``, ``dq`` (R, 7) and
    ``jacobian`` (R, m, 7) for an arm). When ``extra`` has ``dq`` (R, p), the closed loop
    compares it, not v, with the plant's ``velocity_limit``."""

    x: np.ndarray
    v: np.ndarray
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class ControlOutput:
    """One controller evaluation for R rollouts.

    u: (R, p) input (torque/acceleration), |u_i| <= input_limit_i.
    v_ref: (R, m) Stage I reference velocity in signal space.
    e_v: (R, p) Stage II velocity error (v - v_ref, mapped to the input space if p != m).
    gamma: (p,) funnel half-width gamma_v(t) that bounds e_v.
    """

    u: np.ndarray
    v_ref: np.ndarray
    e_v: np.ndarray
    gamma: np.ndarray


@runtime_checkable
class Controller(Protocol):
    """A feedback law: tube sample + measurement -> bounded input, knowing no dynamics."""

    def __call__(self, tube: TubeSample, meas: Measurement) -> ControlOutput:
        """Input for all R rollouts at time ``tube.t``."""
        ...


@runtime_checkable
class Plant(Protocol):
    """A simulated robot (vectorised over R rollouts) that the closed loop can drive.

    Attributes
    ----------
    signal_dim: m, dimension of the tube's space.
    input_dim: p, dimension of the input u.
    input_limit: (p,) array, the bound taubar on |u_i|.
    velocity_limit: (p,) array, the bound on |velocity_i| in the input space (signal-space
        velocity for a double integrator, joint velocity for an arm).
    rollouts: R, set by :meth:`reset`.
    """

    signal_dim: int
    input_dim: int
    rollouts: int

    @property
    def input_limit(self) -> np.ndarray:
        """(p,) bound taubar on |u_i|."""
        ...

    @property
    def velocity_limit(self) -> np.ndarray:
        """(p,) bound on |velocity_i| in the input space."""
        ...

    def reset(self, rollouts: int) -> None:
        """Put R = ``rollouts`` copies at the initial state; draw their disturbance realisations."""
        ...

    def measure(self) -> Measurement:
        """Current measurement of all rollouts (x, v (R, m) and plant-specific extras)."""
        ...

    def step(self, u: np.ndarray, dt: float, t: float, tube: TubeSample | None = None) -> None:
        """Advance all rollouts from t to t + dt under input u (R, p), held constant.

        ``tube`` is the tube at t, given so that a worst-case disturbance can push away from the
        centre; a plant must not pass it to its controller (that is the closed loop's job).
        """
        ...

    def make_controller(self, controller_cfg: Mapping[str, Any]) -> Controller:
        """Build the controller suited to this plant from a ``controller:`` config dict."""
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-able description (model, dims, limits, disturbance) for logs and summaries."""
        ...
