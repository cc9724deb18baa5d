"""Train's own certification: the verifier's checks on a candidate tube, and what to raise.

``pinstt train`` writes a tube only once the verifier's own checks (:func:`verify_tube`, the tube
part first, then :func:`verify_tracking` where the case's controller proof applies) pass on it
with :data:`ACCEPT_SLACK` to spare, so that ``pinstt verify``, an independent re-run of the same
proofs on the stored float64 weights, cannot fail on a margin that differs in the last bits of a
BLAS kernel. A check that falls short names a training target (:data:`CHECK_TARGETS`), which is
moved by the shortfall plus :func:`step` beyond where the tube is now, and training goes on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pinstt.case.robots import robot
from pinstt.certify.checks import CheckResult

if TYPE_CHECKING:
    from pinstt.case.config import CaseConfig
    from pinstt.certify.verify import Verification
    from pinstt.stl import ir

#: the margin every check must keep in training's own run of it (metres, m/s or m/s^2): far
#: above the ~1e-15 relative differences of float64 kernels between machines, far below any
#: margin a task needs
ACCEPT_SLACK = 1e-6

#: each check's training target (a name of TubeObjective.move_target); float32 has none
CHECK_TARGETS: dict[str, str] = {
    "stl": "robustness",
    "speed": "speed",
    "radius_rate": "radius_rate",
    "radius_min": "radius",
    "start": "start",
    "stage1_invariance": "start",
    "initial_velocity": "start_velocity",
    "feas1": "tracking_speed",
    "feas2": "tracking_rate",
    "sampled_data": "tracking_rate",
}


@dataclass
class Shortfall:
    """A check that failed, or passed with less than ACCEPT_SLACK to spare."""

    check: CheckResult
    amount: float  # ACCEPT_SLACK - margin (> 0); inf where the check has no finite margin

    @property
    def name(self) -> str:
        """The check's name."""
        return self.check.name

    def describe(self) -> str:
        """'stl (tube part) proves +0.00179 against the required 0.00246 (short by 0.00067)'."""
        c = self.check
        return (f"{c.name} ({c.part} part) proves {c.proven:+.6g} against the required "
                f"{c.required:.6g} (margin {c.margin:+.3g}; short by {self.amount:.3g} of what "
                "train keeps to spare)")


#: checks whose requirement is the tolerance (the declared one, raised to the proven float32
#: bound): they also keep what that tolerance could rise by on another machine
TOLERANCE_CHECKS = frozenset({"stl", "start"})
#: relative change of the proven float32 bound allowed for between machines
BOUND_WOBBLE = 1e-6


def tolerance_jump(v: Verification) -> float:
    """How much the tolerance could rise if the proven float32 bound came out BOUND_WOBBLE
    higher elsewhere: the verifier raises the declared tolerance to 1.05 times the bound,
    rounded to three digits, a step that a last-bit change of the bound can cross."""
    from pinstt.certify.verify import used_tolerance

    f32 = next((c for c in v.checks if c.name == "float32"), None)
    if f32 is None or not math.isfinite(f32.proven):
        return 0.0
    declared = float(f32.detail["declared"])
    higher = used_tolerance(declared, f32.proven * (1.0 + BOUND_WOBBLE))
    return max(0.0, higher - used_tolerance(declared, f32.proven))


def shortfalls(v: Verification, part: str) -> list[Shortfall]:
    """The checks of ``part`` that failed or keep less than ACCEPT_SLACK (and, for the checks
    against the tolerance, what it could rise by: :func:`tolerance_jump`), worst first. The
    float32 check itself needs only to pass: its tolerance follows the bound it proves."""
    out = []
    jump = tolerance_jump(v)
    for c in v.checks:
        if c.part != part:
            continue
        margin = c.margin if isinstance(c.margin, float) else float(c.margin)
        need = 0.0 if c.name == "float32" else ACCEPT_SLACK + (
            jump if c.name in TOLERANCE_CHECKS else 0.0)
        if c.passed and math.isfinite(margin) and margin >= need:
            continue
        amount = need - margin if math.isfinite(margin) else math.inf
        out.append(Shortfall(c, max(amount, ACCEPT_SLACK)))
    return sorted(out, key=lambda s: -s.amount)


def proof_applies(case: CaseConfig) -> bool:
    """Whether training aims at the tracking part: the feedforward law on a point-mass model
    (the one whose proof training has a loss term for; the arm's and the paper law's are
    reported by verify as they come)."""
    return (robot(case.system["model"]).point_mass
            and case.controller.get("law", "feedforward") == "feedforward")


def candidate_checks(net: Any, spec: ir.Spec, case: CaseConfig
                     ) -> tuple[Verification, list[Shortfall]]:
    """The verifier's sound checks on ``net``: the tube part (without the falsification search,
    which verify runs: it cannot fail where these pass); then, when it holds and the case's
    controller proof applies, the tracking part. The shortfalls of the first part that has any."""
    from pinstt.certify.verify import verify_tracking, verify_tube

    params = net.params() if hasattr(net, "params") else net  # what tube.npz will hold
    v = verify_tube(params, spec, case, tracking=False, cross_checks=False)
    short = shortfalls(v, "tube")
    if short or not proof_applies(case):
        return v, short
    v = verify_tracking(params, spec, case, v)
    return v, shortfalls(v, "tracking")


def target_of(short: Shortfall) -> str | None:
    """The training target a shortfall moves; None where training has none (float32: the proven
    error of the float32 model). The falsification search names what it found worst."""
    if short.name == "falsification":  # its margin is the smallest of the four slacks
        found = " ".join(short.check.detail.get("violations", []))
        for word, target in (("L_c", "speed"), ("L_r", "radius_rate"), ("r_d", "radius")):
            if word in found:
                return target
        return "robustness"
    return CHECK_TARGETS.get(short.name)


def target_factor(short: Shortfall, case: CaseConfig) -> float:
    """Units of the target per unit of the check's margin: 1, except for sampled_data, whose
    margins fall by at least dt for every unit of drift (m/s^2) the tube's reference adds."""
    if short.name == "sampled_data":
        return 1.0 / float(case.simulation["dt"])
    return 1.0


def step(short: Shortfall, case: CaseConfig) -> float:
    """How far to move the check's target beyond the tube as it is: the shortfall, half of it
    again as margin (the sound bound need not move one for one with the training value), and
    the slack."""
    return target_factor(short, case) * (1.5 * short.amount + ACCEPT_SLACK)
