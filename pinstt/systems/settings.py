"""The ``system:`` settings a plant model reads, from a case and its spec."""

from __future__ import annotations

from pinstt.case.robots import robot


def system_settings(case, spec) -> dict:  # noqa: ANN001 - CaseConfig, Spec
    """The ``system:`` keys the plant models read, with ``dim`` taken from the spec."""
    system = dict(case.system)
    system.pop("disturbance_bound", None)
    system.pop("mass_ratio", None)
    system.pop("workspace", None)
    declared = robot(system["model"])
    if declared.plant_keys is not None:
        return {k: v for k, v in system.items() if k in declared.plant_keys}
    if declared.per_agent:  # a flat initial_state needs the agent count
        system.setdefault("agents", spec.layout.n_agents)
    system.setdefault("dim", spec.layout.agent_dim if declared.per_agent else spec.layout.dim)
    return system
