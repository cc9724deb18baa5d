"""The speed a task needs: lower bounds read off the formula's regions and time windows.

Every bound holds for any signal that satisfies the task, and so for the centre of any tube that
does (the whole ball must lie in a region, so the centre travels at least as far as the
signal). Only what the formula forces is read: conjuncts (after the simplification of
:func:`pinstt.stl.goals.training_goals`), ``G`` and ``F`` of region predicates:

* ``F[a,b] A`` (or ``phi U[a,b] A``) from x0: the distance from x0 to A within ``b`` s (plus
  enclosing offsets);
* ``F[a1,b1] A & F[a2,b2] B`` (one agent): A and B are visited at most
  ``max(b2 - a1, b1 - a2)`` s apart (less the stay of ``F[a,b] G[0,h] A``);
* ``G[a,b] (F[0,w] A & F[0,w] B)`` with ``b - a >= w``: a round trip A -> B -> A within w s
  (after the last time in A before a visit to B, the window starting there must hold an A
  time again, which the signal reaches only after going to B and back), so 2 d / w.

Distances are between the regions' sets (balls, boxes, cylinders as discs in their plane);
a region of another kind (a half-space) gives no bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinstt.stl import ir


@dataclass(frozen=True)
class SpeedNeed:
    """One lower bound: what it is, the distance (m), the time (s) and the speed (m/s)."""

    what: str
    distance: float
    seconds: float
    trips: int = 1

    @property
    def speed(self) -> float:
        """trips * distance / seconds (inf when no time is left for a positive distance)."""
        if self.distance <= 0:
            return 0.0
        return self.trips * self.distance / self.seconds if self.seconds > 0 else math.inf

    def describe(self) -> str:
        """'reaching B from A within 20 s needs 0.75 m/s (15 m)'."""
        return (f"{self.what} needs at least {self.speed:.3g} m/s "
                f"({self.trips * self.distance:.3g} m in {self.seconds:g} s)")


def _box_gap(center: np.ndarray, half: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Distance between the box ``center +- half`` and the box [lo, hi]."""
    gap = np.maximum(0.0, np.maximum(lo - (center + half), (center - half) - hi))
    return float(np.linalg.norm(gap))


def _as_box_or_ball(s: ir.Shape, dim: int) -> tuple[str, np.ndarray, np.ndarray, float] | None:
    """('ball', centre, -, radius) or ('box', lo, hi, -) for the shapes with a distance, in
    ``dim`` coordinates; a cylinder as its disc with the axis coordinate left free."""
    if isinstance(s, ir.Ball) and len(s.center) == dim:
        return "ball", np.asarray(s.center, float), np.zeros(dim), float(s.radius)
    if isinstance(s, ir.Box) and len(s.center) == dim:
        c, h = np.asarray(s.center, float), np.asarray(s.half, float)
        return "box", c - h, c + h, 0.0
    if isinstance(s, ir.Cylinder) and dim >= 2:
        c = np.zeros(dim)
        others = [i for i in range(dim) if i != s.axis]
        if len(others) < 2:
            return None
        c[others[0]], c[others[1]] = s.center
        lo, hi = c.copy(), c.copy()
        lo[s.axis], hi[s.axis] = -np.inf, np.inf  # any height
        return "cyl", lo, hi, float(s.radius)
    return None


def _distance(a: tuple, b: tuple) -> float:
    """A lower bound of the distance between two converted shapes."""
    # every shape as a box [lo, hi] grown by a radius: a ball is the point box of its centre
    def box(s: tuple) -> tuple[np.ndarray, np.ndarray, float]:
        kind, p, q, rad = s
        if kind == "ball":
            return p, p, rad
        return p, q, rad

    lo1, hi1, r1 = box(a)
    lo2, hi2, r2 = box(b)
    with np.errstate(invalid="ignore"):
        gap = np.maximum(0.0, np.maximum(lo2 - hi1, lo1 - hi2))
    gap = np.nan_to_num(gap, nan=0.0, posinf=0.0)
    return max(0.0, float(np.linalg.norm(gap)) - r1 - r2)


def region_distance(a: ir.Shape, b: ir.Shape, dim: int) -> float | None:
    """Smallest distance between two regions (None when either has a part of another kind)."""
    pa, pb = ir.shapes_of(a), ir.shapes_of(b)
    best = math.inf
    for s in pa:
        for t in pb:
            x, y = _as_box_or_ball(s, dim), _as_box_or_ball(t, dim)
            if x is None or y is None:
                return None
            best = min(best, _distance(x, y))
    return best


def point_distance(x: np.ndarray, region: ir.Shape, dim: int) -> float | None:
    """Distance from the point x to a region (None for a region without a distance)."""
    point = ir.Ball(tuple(float(v) for v in x), 0.0)
    return region_distance(point, region, dim)


@dataclass(frozen=True)
class _Visit:
    """``F[a,b]`` of a region predicate of one agent, at an absolute offset."""

    name: str
    region: ir.Shape
    agent: str | None
    a: float  # the stay in the region starts within [a, b] ...
    b: float
    hold: float = 0.0  # ... and lasts this long


def _visits(f: ir.Formula) -> list[tuple[str, ir.Shape, str | None, float, float]]:
    """Region predicates that ``f`` forces, as (name, region, agent, shift, hold): inside the
    region from ``shift`` after f's own time for ``hold`` s (a predicate, ``G`` of one, or a
    conjunct of those)."""
    if isinstance(f, ir.InRegion):
        return [(f.name, f.region, f.agent, 0.0, 0.0)]
    if isinstance(f, ir.Always):
        return [(n, r, a, shift + f.interval.a, hold + f.interval.b - f.interval.a)
                for n, r, a, shift, hold in _visits(f.arg) if hold == 0.0 and shift == 0.0]
    if isinstance(f, ir.And):
        return [v for g in f.args for v in _visits(g)]
    return []


def _conjuncts(f: ir.Formula) -> tuple[ir.Formula, ...]:
    return f.args if isinstance(f, ir.And) else (f,)


def speed_needs(spec: ir.Spec, x0: np.ndarray) -> list[SpeedNeed]:
    """Every lower bound above, largest speed first."""
    from pinstt.stl.goals import training_goals

    layout = spec.layout
    dim = layout.agent_dim
    needs: list[SpeedNeed] = []

    def start_of(agent: str | None) -> np.ndarray:
        return np.asarray(x0, float)[layout.agent_slice(agent)]

    def walk(f: ir.Formula, offset: float, always: ir.Interval | None) -> None:
        parts = _conjuncts(f)
        visits = []
        for g in parts:
            if isinstance(g, (ir.Eventually, ir.Until)):  # until: its right operand, once
                for name, region, agent, shift, hold in _visits(
                        g.arg if isinstance(g, ir.Eventually) else g.rhs):
                    visits.append(_Visit(name, region, agent, g.interval.a + shift,
                                         g.interval.b + shift, hold))
            elif isinstance(g, ir.Always):
                walk(g.arg, offset + g.interval.a, g.interval)
        for v in visits:  # from x0 (only where nothing before is forced: the first G instance)
            d = point_distance(start_of(v.agent), v.region, dim)
            if d is not None and d > 0:
                who = f"{v.agent} " if v.agent else ""
                needs.append(SpeedNeed(f"{who}reaching {v.name} from the start by t = "
                                       f"{offset + v.b:g} s", d, offset + v.b))
        for i, v in enumerate(visits):
            for w in visits[i + 1:]:
                if v.agent != w.agent or v.name == w.name:
                    continue
                d = region_distance(v.region, w.region, dim)
                if d is None or d <= 0:
                    continue
                who = f" ({v.agent})" if v.agent else ""
                same = (v.a, v.b, v.hold, w.hold) == (w.a, w.b, 0.0, 0.0)
                # between leaving the first region and entering the second
                gap = max(w.b - v.a - v.hold, v.b - w.a - w.hold)
                if always is not None and same and always.b - always.a >= v.b - v.a:
                    needs.append(SpeedNeed(
                        f"going from {v.name} to {w.name} and back within {v.b - v.a:g} s{who} "
                        f"(every window of G[{always.a:g},{always.b:g}] asks for both)",
                        d, v.b - v.a, trips=2))
                else:
                    needs.append(SpeedNeed(f"going between {v.name} and {w.name} within "
                                           f"{gap:g} s{who}", d, gap))

    goals = training_goals(spec.formula, layout, np.asarray(x0, float))
    walk(ir.And(tuple(goals)) if len(goals) > 1 else goals[0], 0.0, None)
    unique = {n.what: n for n in needs}  # the same visit read twice (x0 to A by the same time)
    return sorted(unique.values(), key=lambda n: -n.speed)
