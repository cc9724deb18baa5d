"""The robot models a case may name (``system.model``), each declared once as a plug-in.

A declaration says everything the generic stages need to know of a robot: its state layout
(which ``system:`` keys its plant reads, and whether its limits are per signal axis), its
simulation plant, its tracking proof, its design budget, its training constraints and its plot
panels. The stages ask :func:`robot` and never compare a model name. The plant and the proof
are named by module (and function), imported only when a stage needs them, so this module
imports nothing of them and every floor may read it (docs/adding-a-robot.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from pinstt.errors import ConfigError

_PAIR = {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 2,
         "maxItems": 2}


@dataclass(frozen=True)
class Robot:
    """One robot model's declaration.

    model: the ``system.model`` name.
    plant: module with ``from_config(system_cfg, scenario_cfg) -> Plant`` (the simulation).
    proof: ``"module:function"`` of the tracking proof, called as ``function(case, params, x0,
        c0, r0, f32_errors) -> (checks, summary)``; None: the point-mass proof
        (:mod:`pinstt.certify.tracking`), which needs per-axis limits.
    plant_keys: the ``system:`` keys the plant reads (the rest is for the verifier); None: every
        key but the verifier's model class, with ``dim`` (and ``agents``) from the spec.
    per_agent: the signal is several agents' positions, ``system.dim`` per agent.
    point_mass: the limits (``velocity_limit``, ``acceleration_limit``) bound the signal's own
        axes: the derived tube rates and funnel, the design step, the planner's reachability
        bound and the training's tracking terms are sized from them, and the controller's
        defaults are the case settings'; False: the limits are in joint space, the tube's rates
        are stated by the case and the controller keeps the plant's own defaults.
    start_fraction: training's constraint on the tube's start: the largest e_x(0) it may give
        it, a number or ``"module:function"`` called with the case (None: the point-mass law's
        own bound from the velocity limit and the funnel).
    joint_panels: the simulation figures show joint-space signals (torques, joint speed
        errors) rather than the signal's axes.
    input_unit, funnel_unit: units of the input and of the Stage II funnel, for figures.
    schema: JSON Schema of the ``system:`` keys only this model reads (case settings).
    """

    model: str
    plant: str
    proof: str | None = None
    plant_keys: tuple[str, ...] | None = None
    per_agent: bool = False
    point_mass: bool = True
    start_fraction: float | str | None = None
    joint_panels: bool = False
    input_unit: str = "m/s²"
    funnel_unit: str = "m/s"
    schema: Mapping[str, Any] = field(default_factory=dict)


_ARM_PLANT_KEYS = ("model", "initial_state", "initial_joints", "substeps", "integrator",
                   "armature", "torque_limit", "velocity_limit")

ROBOTS: dict[str, Robot] = {r.model: r for r in (
    Robot("double_integrator", "pinstt.systems.double_integrator"),
    Robot("multi_agent", "pinstt.systems.multi_agent", per_agent=True),
    Robot("franka", "pinstt.systems.franka", "pinstt.systems.franka_proof:arm_tracking",
          plant_keys=_ARM_PLANT_KEYS, point_mass=False, start_fraction=0.9, joint_panels=True,
          input_unit="N·m", funnel_unit="rad/s"),
    Robot("two_link", "pinstt.systems.two_link", "pinstt.systems.two_link_proof:two_link_tracking",
          plant_keys=_ARM_PLANT_KEYS + ("link_lengths", "link_masses"), point_mass=False,
          start_fraction="pinstt.systems.arm:start_fraction", joint_panels=True, input_unit="N·m", funnel_unit="rad/s",
          schema={"link_lengths": _PAIR, "link_masses": _PAIR}),
)}


def robot(model: Any) -> Robot:
    """The declaration of ``model``; ConfigError naming the known models if there is none."""
    found = ROBOTS.get(model) if isinstance(model, str) else None
    if found is None:
        raise ConfigError(f"system.model: unknown model {model!r} "
                          f"(known: {', '.join(sorted(ROBOTS))})")
    return found


def find(model: Any) -> Robot | None:
    """The declaration of ``model``, or None (e.g. for a log written by another pinstt)."""
    return ROBOTS.get(model) if isinstance(model, str) else None


def load(path: str) -> Any:
    """The object a declaration names: ``"module"`` or ``"module:attribute"``."""
    import importlib

    module, _, attribute = path.partition(":")
    loaded = importlib.import_module(module)
    return getattr(loaded, attribute) if attribute else loaded
