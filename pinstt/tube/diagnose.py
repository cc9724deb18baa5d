"""Why no tube was found: the conjunct and time window where robustness is worst, and the speed
the task needs against the tube's speed bound (for the "no tube found" message, exit 7)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pinstt.case.config import CaseConfig
from pinstt.certify.bounds import evaluate, net_params
from pinstt.certify.task import initial_state
from pinstt.stl import ir
from pinstt.stl.goals import training_goals
from pinstt.stl.printer import format_formula
from pinstt.stl.speed_need import SpeedNeed, speed_needs
from pinstt.stl.tube_bounds import tube_robustness_signal


@dataclass(frozen=True)
class WorstPart:
    """The conjunct with the lowest robustness bound, and the operator and window inside it
    where that bound is decided."""

    conjunct: str
    robustness: float
    where: str
    t_lo: float
    t_hi: float

    def describe(self) -> str:
        """One sentence for the message."""
        window = (f"t = {self.t_lo:g} s" if self.t_lo == self.t_hi
                  else f"t in [{self.t_lo:g}, {self.t_hi:g}] s")
        inside = "" if self.where == self.conjunct else f", at {self.where}"
        return (f"robustness is worst in the conjunct {self.conjunct} (lower bound "
                f"{self.robustness:+.4g} m){inside}, over {window}")


def worst_part(net: Any, spec: ir.Spec, case: CaseConfig, t: np.ndarray,
               spacing: float) -> WorstPart:
    """Locate the worst conjunct of the tube ``net`` on the grid ``t`` (the training goals, with
    the balls inflated as training and the verifier inflate them)."""
    c, r, _, _ = evaluate(net_params(net), t)
    inflation = (float(case.tube["L_c"]) + float(case.tube["L_r"])) * spacing / 2
    rad = np.repeat((r + inflation)[:, None], spec.layout.n_agents, axis=1)
    regions = dict(spec.regions)

    def lo(f: ir.Formula) -> np.ndarray:
        return np.asarray(tube_robustness_signal(f, spec.layout, c, rad, spacing).lo)

    def text(f: ir.Formula) -> str:
        return format_formula(f, spec.layout, regions)

    def locate(f: ir.Formula, k: int) -> tuple[ir.Formula, float, float]:
        if isinstance(f, ir.Always):
            a = min(t.size - 1, k + int(round(f.interval.a / spacing)))
            b = min(t.size - 1, k + int(round(f.interval.b / spacing)))
            inner = lo(f.arg)[a:b + 1]
            return locate(f.arg, a + int(np.argmin(inner))) if inner.size else (f, t[k], t[k])
        if isinstance(f, (ir.Eventually, ir.Until)):
            return f, float(t[k] + f.interval.a), float(min(t[k] + f.interval.b, t[-1]))
        if isinstance(f, ir.And):
            worst = min(f.args, key=lambda g: float(lo(g)[k]))
            return locate(worst, k)
        return f, float(t[k]), float(t[k])

    goals = training_goals(spec.formula, spec.layout, initial_state(spec, case))
    values = [float(lo(g)[0]) for g in goals]
    goal = goals[int(np.argmin(values))]
    where, t_lo, t_hi = locate(goal, 0)
    return WorstPart(text(goal), min(values), text(where), t_lo, t_hi)


def speed_explanations(spec: ir.Spec, case: CaseConfig, speed_limit: float) -> list[str]:
    """The task's speed needs (:mod:`pinstt.stl.speed_need`) that exceed the centre speed
    training allows, each with the setting that changes it."""
    l_c = float(case.tube["L_c"])
    lines = []
    for need in speed_needs(spec, initial_state(spec, case)):
        if need.speed <= speed_limit:
            break
        lines.append(f"{need.describe()}; the tube's centre may move at most (1 - rate_margin)"
                     f"·L_c = {speed_limit:.3g} m/s (L_c = {l_c:g}): raise tube.L_c "
                     + _robot_note(need, case, spec) + ", or widen that time window")
    return lines


def _robot_note(need: SpeedNeed, case: CaseConfig, spec: ir.Spec) -> str:
    """What bounds L_c: the robot's velocity limit (the 2-norm of one agent's per-axis limits),
    and the funnel, for the tracking proof."""
    from pinstt.case.config import per_axis

    limit = case.system.get("velocity_limit")
    if limit is None:
        return "(stated for this robot)"
    layout = spec.layout
    axes = np.asarray(per_axis(limit, layout.dim, "system.velocity_limit", case.path), float)
    robot = float(np.max(np.linalg.norm(axes.reshape(layout.n_agents, layout.agent_dim), axis=1)))
    if need.speed > robot:
        return (f"(but even the robot's velocity limit, {robot:.3g} m/s over its axes, cannot "
                f"reach {need.speed:.3g} m/s: raise system.velocity_limit)")
    from pinstt.files.settings import read_yaml

    raw = read_yaml(case.path)
    stated = isinstance(raw, dict) and "L_c" in ((raw.get("tube") or {}))
    return ("(stated in the settings; the tracking proof lets it go up to what "
            "system.velocity_limit leaves after the funnel controller.p_v, see 'pinstt design')"
            if stated else "(its default is derived from system.velocity_limit less the funnel "
            "controller.p_v; 'pinstt design' prints both)")
