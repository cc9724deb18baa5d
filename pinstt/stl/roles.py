"""What each named region is for in a formula: reached, avoided, a condition, or the start.

Read from the formula's polarity, never from the region's name: a region under an odd number of
negations is *avoided*; one under an even number inside a temporal operator is a *target*
(reached, visited or stayed in); one that must hold at t = 0 (outside every temporal operator,
``a1 in S1 & ...``) or that conditions the whole task there (``S -> ...``) is the *start*; the
left side of an implication inside a temporal operator (``G (S -> F T)``) is a *condition*. A
region with several roles takes the first of target, start, condition, avoid; a declared region
the formula never names is *unused*.
"""

from __future__ import annotations

from pinstt.stl import ir

#: the roles, in the order a legend lists them
ROLES = ("start", "target", "condition", "avoid", "unused")


def region_roles(spec: ir.Spec) -> dict[str, str]:
    """``{region name: role}`` for every region declared in ``spec`` (one of :data:`ROLES`)."""
    seen: dict[str, set[str]] = {}

    def visit(f: ir.Formula, positive: bool, temporal: bool, antecedent: bool) -> None:
        if isinstance(f, ir.InRegion):
            if antecedent:
                kind = "condition" if temporal else "start"
            elif positive:
                kind = "target" if temporal else "start"
            else:
                kind = "avoid"
            seen.setdefault(f.name, set()).add(kind)
        elif isinstance(f, ir.Not):
            visit(f.arg, not positive, temporal, False)
        elif isinstance(f, ir.Implies):
            visit(f.lhs, positive, temporal, True)
            visit(f.rhs, positive, temporal, antecedent)
        elif isinstance(f, ir.Iff):
            for side in (f.lhs, f.rhs):
                visit(side, positive, temporal, antecedent)
                visit(side, not positive, temporal, antecedent)
        else:
            below = temporal or isinstance(f, ir.TEMPORAL)
            for child in ir.children(f):
                visit(child, positive, below, antecedent)

    visit(spec.formula, True, False, False)
    roles: dict[str, str] = {}
    for name, _ in spec.regions:
        kinds = seen.get(name, set())
        roles[name] = next((r for r in ("target", "start", "condition", "avoid") if r in kinds),
                           "unused")
    return roles
