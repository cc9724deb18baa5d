"""K double-integrator agents driven together (paper Sec. 7, formation task).

The signal is all agents' positions concatenated, agent k owning axes [k d, (k+1) d); the
tube's centre is read the same way, and each agent's Stage I steers towards its own slice.
The tube radius is either one per agent (r of shape (K,)) or a single joint radius, read per
``controller.agent_radius`` (see :data:`pinstt.control.controller.AGENT_RADIUS_MODES`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pinstt.control import params
from pinstt.systems.disturbance import Disturbance, disturbance_from_config
from pinstt.systems.double_integrator import DoubleIntegrator, read_limits_and_start

SYSTEM_KEYS = {"model", "agents", "dim", "velocity_limit", "acceleration_limit", "initial_state",
               "initial_velocity", "disturbance_bound", "workspace", "mass_ratio"}


class MultiAgentDoubleIntegrator(DoubleIntegrator):
    """K agents of dimension d, simulated as one (K d)-D double integrator with K groups.

    Limits and starts are (K d,) arrays (agent-major), or broadcast from per-axis values.
    """

    def __init__(self, agents: int, agent_dim: int, velocity_limit: np.ndarray,
                 acceleration_limit: np.ndarray, initial_state: np.ndarray,
                 initial_velocity: np.ndarray | None = None,
                 disturbance: Disturbance | None = None, mass_ratio: float = 1.0) -> None:
        """K = ``agents`` agents in ``agent_dim`` dimensions each (one mass ratio for all)."""
        self.groups = int(agents)
        self.agent_dim = int(agent_dim)
        super().__init__(agents * agent_dim, velocity_limit, acceleration_limit, initial_state,
                         initial_velocity, disturbance, mass_ratio)

    def describe(self) -> dict[str, Any]:
        """JSON-able settings, with the agent count and per-agent dimension."""
        return {**super().describe(), "model": "multi_agent", "agent_dim": self.agent_dim}


def _per_agent(cfg: Mapping[str, Any], agents: int, agent_dim: int) -> dict[str, Any]:
    """A copy of ``cfg`` whose per-axis limits (length d) are repeated for every agent."""
    out = dict(cfg)
    for key in ("velocity_limit", "acceleration_limit"):
        value = cfg.get(key)
        if isinstance(value, (list, tuple)) and len(value) == agent_dim != agents * agent_dim:
            out[key] = list(value) * agents
    return out


def from_config(system_cfg: Mapping[str, Any],
                scenario_cfg: Mapping[str, Any] | None = None) -> MultiAgentDoubleIntegrator:
    """K agents from ``system: {model: multi_agent, agents: K, dim: d, ...}`` and a scenario.

    ``initial_state`` is a list of K positions (or one flat list of K d numbers, then
    ``agents`` and ``dim`` are needed); K and d default to the nested list's shape. Limits are
    scalars, per-axis lists of d (shared by all agents) or of K d.
    """
    params.check_keys(system_cfg, SYSTEM_KEYS, "system")
    start = system_cfg.get("initial_state")
    nested = isinstance(start, (list, tuple)) and bool(start) and all(
        isinstance(p, (list, tuple)) for p in start)
    agents = params.positive_int(system_cfg, "agents", "system",
                                 default=len(start) if nested else None)
    agent_dim = params.positive_int(system_cfg, "dim", "system",
                                    default=len(start[0]) if nested else None)
    dim = agents * agent_dim
    limits = read_limits_and_start(_per_agent(system_cfg, agents, agent_dim), dim)
    scenario = dict(scenario_cfg or {})
    ratio = params.number(scenario, "mass_ratio", "scenario", default=1.0, positive=True)
    scenario.pop("mass_ratio", None)
    return MultiAgentDoubleIntegrator(
        agents, agent_dim, disturbance=disturbance_from_config(
            scenario, dim, groups=agents, default_bound=system_cfg.get("disturbance_bound")),
        mass_ratio=ratio, **limits)
