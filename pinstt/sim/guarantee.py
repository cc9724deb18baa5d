"""Whether a simulated run is covered by the certificate's tracking proof, and whether it held.

A run is *covered* when its scenario stays inside the declared model class (disturbance bound
per axis <= system.disturbance_bound, no position disturbance, mass ratio inside
system.mass_ratio) and runs at the certified control step. Anything else is a *stress test*:
reported, never failed. A covered run of a tube whose tracking is proven must stay in the tube,
inside its funnel and within |u| <= ubar, over continuous time where the run was checked
between samples (the summary's ``continuous`` entry, against the certified float64 network),
and its float32 model within the proven error bound; otherwise ``pinstt simulate`` exits 5.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pinstt.util.progress import plural


def _per_axis(value: Any, dim: int) -> np.ndarray:
    """A scalar or list as (dim,) (a single agent's list is repeated)."""
    arr = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if arr.size in (1, dim):
        return np.broadcast_to(arr, (dim,)) if arr.size == 1 else arr
    return np.resize(arr, dim)


def coverage(system: Mapping[str, Any], scenario: Mapping[str, Any], dt: float,
             certified_dt: float, dim: int) -> list[str]:
    """Why a scenario lies outside the certified model class (empty when it is covered)."""
    from pinstt.certify.tracking import mass_ratio_range

    reasons = []
    declared = _per_axis(system.get("disturbance_bound", 0.0), dim)
    kind = scenario.get("disturbance", "none")
    if kind != "none":
        bound = _per_axis(scenario.get("bound", system.get("disturbance_bound", 0.0)), dim)
        if np.any(bound > declared + 1e-12):
            reasons.append(f"disturbance bound {bound.tolist()} above the declared "
                           f"system.disturbance_bound {declared.tolist()}")
        if float(scenario.get("position_bound", 0.0)) > 0:
            reasons.append("a position disturbance (position_bound > 0), outside the model class")
    lo, hi = mass_ratio_range(system, "system")
    ratio = float(scenario.get("mass_ratio", 1.0))
    if not lo - 1e-12 <= ratio <= hi + 1e-12:
        reasons.append(f"mass ratio {ratio:g} outside the declared system.mass_ratio [{lo:g}, {hi:g}]")
    if abs(dt - certified_dt) > 1e-12 * max(1.0, certified_dt):
        reasons.append(f"control step {dt:g} s, the proof holds for simulation.dt = {certified_dt:g} s")
    return reasons


def judge(summary: Mapping[str, Any], tracking_proven: bool, reasons: list[str]) -> dict[str, Any]:
    """The run's verdict: covered?, which guarantees broke (tube, input, funnel)."""
    broken = []
    if summary["tube"]["exits"]:
        broken.append(f"left the tube in {plural(summary['tube']['exits'], 'rollout')} (min margin "
                      f"{summary['tube']['min_margin']:.4g} m)")
    if summary["input"]["violations"]:
        broken.append(f"|u| > ubar at {plural(summary['input']['violations'], 'step')}")
    if summary["funnel"]["rollouts_outside"]:
        broken.append(f"left the velocity funnel in "
                      f"{plural(summary['funnel']['rollouts_outside'], 'rollout')} (max |e_v|/gamma_v {summary['funnel']['max_abs_e_v_over_gamma']:.3g})")
    cont = summary.get("continuous")
    if cont:
        if cont["tube"]["exits"]:
            broken.append(f"left the float64 tube between samples in "
                          f"{plural(cont['tube']['exits'], 'rollout')} (min margin {cont['tube']['min_margin']:.4g} m)")
        fun = cont.get("funnel")
        if fun and fun["rollouts_outside"]:
            broken.append(f"left the velocity funnel (float64 v_r) between samples in "
                          f"{plural(fun['rollouts_outside'], 'rollout')} (max |e_v|/gamma_v "
                          f"{fun['max_abs_e_v_over_gamma']:.3g})")
        if cont["float32"]["within"] is False:
            broken.append(f"the float32 model's error {cont['float32']['max_cover_error']:.3g} "
                          f"exceeds its proven bound {cont['float32']['proven_bound']:.3g}")
    covered = tracking_proven and not reasons
    checked = cont["how"] if cont else "the control samples only, against the float32 model"
    return {"tracking_proven": tracking_proven, "covered_by_proof": covered,
            "stress_test": bool(reasons), "outside_model_class": reasons, "broken": broken,
            "violated": bool(covered and broken), "checked": checked}
