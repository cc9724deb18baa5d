"""Whether a case's training starts from the planner's plan, read from its raw settings: the
workflow's rules (workflow/rules/common.smk) and the benchmarks' in-process run
(pinstt.baselines.ours) decide it the same way. No heavy imports: the Snakefile loads it."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pinstt.case.robots import find


def plan_stated(settings: Mapping[str, Any]) -> bool:
    """training.warm_start: plan in the case settings (no plan found is then an error)."""
    training = settings.get("training")
    return isinstance(training, Mapping) and training.get("warm_start") == "plan"


def plan_by_default(settings: Mapping[str, Any]) -> bool:
    """No warm start stated and a point-mass model (whose state is the signal itself, so the
    planner's path can be the tube's centre): the plan is optional (none: a cold start)."""
    training, system = settings.get("training"), settings.get("system")
    stated = isinstance(training, Mapping) and training.get("warm_start") is not None
    model = system.get("model") if isinstance(system, Mapping) else None
    declared = find(model)
    return not stated and declared is not None and declared.point_mass


def uses_plan(settings: Mapping[str, Any]) -> bool:
    """Whether training warm-starts from the planner: stated, or by default."""
    return plan_stated(settings) or plan_by_default(settings)
