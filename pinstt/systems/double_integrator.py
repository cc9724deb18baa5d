"""n-D double integrator ``x' = v + d1, v' = u + d2`` (paper Eq. omni / drone), R rollouts.

Integrated exactly under a zero-order hold of u, d1 and d2 over each step dt:
``x+ = x + (v + d1) dt + (u + d2) dt^2 / 2``, ``v+ = v + (u + d2) dt``. The velocity limit is
declared for the controller (Stage I) and for reports; the plant itself does not clip.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pinstt.control import params
from pinstt.control.controller import TwoStageController, controller_from_config
from pinstt.errors import ConfigError
from pinstt.control.loop import Measurement, TubeSample
from pinstt.systems.disturbance import Disturbance, disturbance_from_config

#: ``system:`` keys read here; ``disturbance_bound`` is the scenarios' default bound (and the
#: verifier's wbar), ``workspace`` is for other stages.
SYSTEM_KEYS = {"model", "dim", "velocity_limit", "acceleration_limit", "initial_state",
               "initial_velocity", "disturbance_bound", "workspace", "mass_ratio"}


class DoubleIntegrator:
    """Point mass in n-D with bounded acceleration input (implements the Plant protocol).

    Parameters
    ----------
    dim: n, the signal and input dimension.
    velocity_limit, acceleration_limit: (n,) bounds (vbar per axis, taubar).
    initial_state, initial_velocity: (n,) start, copied to every rollout.
    disturbance: the disturbance model (default none).
    mass_ratio: true mass / nominal mass (an unmodelled payload): the plant's acceleration is
        u / mass_ratio, the controller never knows it (Assumption 2's m_lo = 1 / mass_ratio).
    """

    groups = 1

    def __init__(self, dim: int, velocity_limit: np.ndarray, acceleration_limit: np.ndarray,
                 initial_state: np.ndarray, initial_velocity: np.ndarray | None = None,
                 disturbance: Disturbance | None = None, mass_ratio: float = 1.0) -> None:
        """Store the limits and start; call :meth:`reset` before stepping."""
        self.mass_ratio = float(mass_ratio)
        self.signal_dim = self.input_dim = int(dim)
        self._vlim = np.asarray(velocity_limit, dtype=float).reshape(dim)
        self._ulim = np.asarray(acceleration_limit, dtype=float).reshape(dim)
        self.x0 = np.asarray(initial_state, dtype=float).reshape(dim)
        self.v0 = (np.zeros(dim) if initial_velocity is None
                   else np.asarray(initial_velocity, dtype=float).reshape(dim))
        self.disturbance = disturbance if disturbance is not None else Disturbance(dim)
        self.reset(1)

    @property
    def input_limit(self) -> np.ndarray:
        """(n,) acceleration bound taubar."""
        return self._ulim

    @property
    def velocity_limit(self) -> np.ndarray:
        """(n,) velocity bound per axis."""
        return self._vlim

    def reset(self, rollouts: int) -> None:
        """R copies at (x0, v0); fresh disturbance realisations."""
        if rollouts < 1:
            raise ConfigError(f"rollouts: must be >= 1, got {rollouts}")
        self.rollouts = int(rollouts)
        self.x = np.tile(self.x0, (rollouts, 1))
        self.v = np.tile(self.v0, (rollouts, 1))
        self.disturbance.reset(rollouts)

    def measure(self) -> Measurement:
        """Position and velocity (R, n) (the arrays are replaced, never mutated, by step)."""
        return Measurement(self.x, self.v)

    def step(self, u: np.ndarray, dt: float, t: float, tube: TubeSample | None = None) -> None:
        """Exact zero-order-hold step of all rollouts under u (R, n)."""
        d1, d2 = self.disturbance.sample(t, self.x, None if tube is None else tube.c)
        acc = u / self.mass_ratio + d2
        self._last = (self.x, self.v + d1, self.v, acc)
        self.x = self.x + (self.v + d1) * dt + (0.5 * dt * dt) * acc
        self.v = self.v + acc * dt

    def within_step(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact positions, velocities and position rates (F, R, n) at the times t + s (s (F,)
        in [0, dt]) of the last step: its held input and disturbance make them closed-form."""
        x, rate, v, acc = self._last
        s = np.asarray(s, dtype=float)[:, None, None]
        return x + rate * s + 0.5 * acc * s * s, v + acc * s, rate + acc * s

    def make_controller(self, controller_cfg: Mapping[str, Any]) -> TwoStageController:
        """The paper's two-stage controller with this plant's limits."""
        return controller_from_config(controller_cfg, velocity_limit=self._vlim,
                                      input_limit=self._ulim, groups=self.groups)

    def describe(self) -> dict[str, Any]:
        """JSON-able model, dims, limits, start and disturbance."""
        return {"model": "double_integrator", "dim": self.signal_dim, "agents": self.groups,
                "velocity_limit": self._vlim.tolist(), "acceleration_limit": self._ulim.tolist(),
                "initial_state": self.x0.tolist(), "initial_velocity": self.v0.tolist(),
                "disturbance": self.disturbance.describe(), "mass_ratio": self.mass_ratio}


def _flat_vector(cfg: Mapping[str, Any], key: str, dim: int, default: Any = None) -> np.ndarray:
    """``system.<key>`` as (dim,): a scalar, a flat list, or nested per-agent lists flattened."""
    value = cfg.get(key, default)
    if value is None:
        raise ConfigError(f"system.{key}: missing")
    if isinstance(value, (list, tuple)):
        try:
            value = np.asarray(value, dtype=float).ravel()
        except (TypeError, ValueError):
            raise ConfigError(f"system.{key}: expected numbers (nested lists of equal length), "
                              f"got {value!r}") from None
    return params.vector({key: value}, key, dim, "system")


def read_limits_and_start(cfg: Mapping[str, Any], dim: int) -> dict[str, np.ndarray]:
    """velocity_limit, acceleration_limit, initial_state, initial_velocity (dim,) from ``system:``."""
    return {
        "velocity_limit": params.vector(cfg, "velocity_limit", dim, "system", positive=True),
        "acceleration_limit": params.vector(cfg, "acceleration_limit", dim, "system",
                                            positive=True),
        "initial_state": _flat_vector(cfg, "initial_state", dim),
        "initial_velocity": _flat_vector(cfg, "initial_velocity", dim, default=0.0),
    }


def from_config(system_cfg: Mapping[str, Any],
                scenario_cfg: Mapping[str, Any] | None = None) -> DoubleIntegrator:
    """A double integrator from ``system:`` and one ``scenarios.<name>:`` dict.

    ``dim`` defaults to the length of ``initial_state``.
    """
    params.check_keys(system_cfg, SYSTEM_KEYS, "system")
    start = system_cfg.get("initial_state")
    dim = params.positive_int(system_cfg, "dim", "system",
                              default=len(start) if isinstance(start, (list, tuple)) else None)
    limits = read_limits_and_start(system_cfg, dim)
    scenario = dict(scenario_cfg or {})
    ratio = params.number(scenario, "mass_ratio", "scenario", default=1.0, positive=True)
    scenario.pop("mass_ratio", None)
    return DoubleIntegrator(dim, disturbance=disturbance_from_config(
        scenario, dim, default_bound=system_cfg.get("disturbance_bound")), mass_ratio=ratio,
        **limits)
