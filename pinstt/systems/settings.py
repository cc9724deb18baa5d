"""The ``system:`` settings a plant model reads, from a case and its spec."""

from __future__ import annotations


def system_settings(case, spec) -> dict:  # noqa: ANN001 - CaseConfig, Spec
    """The ``system:`` keys the plant models read, with ``dim`` taken from the spec."""
    system = dict(case.system)
    system.pop("disturbance_bound", None)
    system.pop("mass_ratio", None)
    system.pop("workspace", None)
    if system["model"] == "franka":
        return {k: v for k, v in system.items() if k in (
            "model", "initial_state", "initial_joints", "substeps", "integrator", "armature",
            "torque_limit", "velocity_limit")}
    if system["model"] == "multi_agent":  # a flat initial_state needs the agent count
        system.setdefault("agents", spec.layout.n_agents)
    system.setdefault("dim", spec.layout.agent_dim if system["model"] == "multi_agent" else spec.layout.dim)
    return system
