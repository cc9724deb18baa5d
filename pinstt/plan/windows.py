"""Windowed planning: a long task whose conjuncts act in separate time windows, planned window
by window.

The planner's encodings grow faster than linearly with the horizon (every witness may fall on
every segment or instant). A formula ``phi_1 & ... & phi_n`` whose conjuncts each read the signal
only within a window ``[lo_i, hi_i]`` of absolute time (``F[20,40] B`` reads [20, 40]; ``G[0,T] !O``
of a predicate can be split into any windows: ``G[a,b] p = G[a,c] p & G[c,b] p``) is planned as a
chain: the windows are the clusters of overlapping supports, and each window's sub-task (its
conjuncts shifted to start at 0, and the split always-conjuncts restricted to it) is planned
from where the previous window's plan ends, at rest (the rest-to-rest encoding, which stops at
every knot, joins at a knot without any condition on velocity). The chained plan is then
checked on the whole formula by the planner's own sampled check, as every plan is; a window
that finds no plan ends the attempt (the whole-horizon encodings follow).
"""

from __future__ import annotations

from dataclasses import dataclass

from pinstt.plan import nnf

#: the task is planned window by window only when it splits into at least this many windows
MIN_WINDOWS = 3


def _state(node: nnf.Node) -> bool:
    """Whether ``node`` reads the signal at its own time only (no temporal operator)."""
    if isinstance(node, (nnf.Atom, nnf.Const)):
        return True
    if isinstance(node, (nnf.AndN, nnf.OrN)):
        return all(_state(a) for a in node.args)
    return False


def reach(node: nnf.Node) -> tuple[float, float]:
    """The times ``node`` reads, relative to the time it is evaluated at: (earliest, latest)."""
    if isinstance(node, (nnf.Atom, nnf.Const)):
        return 0.0, 0.0
    if isinstance(node, (nnf.AndN, nnf.OrN)):
        spans = [reach(a) for a in node.args] or [(0.0, 0.0)]
        return min(s[0] for s in spans), max(s[1] for s in spans)
    if isinstance(node, (nnf.EventuallyN, nnf.AlwaysN)):
        lo, hi = reach(node.arg)
        return node.a + lo, node.b + hi
    if isinstance(node, nnf.UntilN):
        lo = min(reach(node.lhs)[0], reach(node.rhs)[0])
        return min(0.0, lo), node.b + max(reach(node.lhs)[1], reach(node.rhs)[1])
    raise TypeError(f"not a formula node: {node!r}")


def conjuncts(node: nnf.Node) -> list[nnf.Node]:
    """The conjuncts of ``node`` (nested conjunctions flattened)."""
    if isinstance(node, nnf.AndN):
        return [c for a in node.args for c in conjuncts(a)]
    return [node]


def _splittable(node: nnf.Node) -> bool:
    """An always of a state formula, which holds on a union of windows iff on each."""
    return isinstance(node, nnf.AlwaysN) and _state(node.arg)


def _shift(node: nnf.Node, start: float) -> nnf.Node:
    """``node`` evaluated at time ``start`` instead of 0 (its outer windows moved back);
    ValueError where a window would open before ``start``."""
    if start == 0.0:
        return node
    if isinstance(node, (nnf.AndN, nnf.OrN)):
        return type(node)(tuple(_shift(a, start) for a in node.args))
    if isinstance(node, (nnf.EventuallyN, nnf.AlwaysN)) and node.a >= start - 1e-9:
        return type(node)(max(node.a - start, 0.0), node.b - start, node.arg)
    raise ValueError("reads the signal before the window opens")


@dataclass(frozen=True)
class Window:
    """One window of absolute time and the sub-task planned in it (times from its start)."""

    start: float
    end: float
    formula: nnf.Node


def split(formula: nnf.Node, horizon: float) -> list[Window]:
    """The windows of ``formula`` (see the module doc); one window (the whole horizon) when its
    conjuncts' supports overlap into one cluster."""
    parts = conjuncts(formula)
    fixed = [p for p in parts if not _splittable(p)]
    spans = []
    for p in fixed:
        lo, hi = reach(p)
        if isinstance(p, nnf.UntilN) or _state(p) or lo < 0:
            lo = 0.0          # read from t = 0: the first window
        spans.append((lo, hi, p))
    spans.sort(key=lambda s: s[0])
    clusters: list[list] = []
    for lo, hi, p in spans:
        if clusters and lo < clusters[-1][1] - 1e-9:
            clusters[-1][1] = max(clusters[-1][1], hi)
            clusters[-1][2].append(p)
        else:
            clusters.append([lo, hi, [p]])
    if len(clusters) <= 1:
        return [Window(0.0, horizon, formula)]
    bounds = [0.0] + [c[1] for c in clusters[:-1]] + [horizon]
    windows = []
    for k, (_, _, members) in enumerate(clusters):
        start, end = bounds[k], bounds[k + 1]
        if end <= start + 1e-9:
            return [Window(0.0, horizon, formula)]
        try:
            sub = [_shift(p, start) for p in members]
        except ValueError:
            return [Window(0.0, horizon, formula)]
        for p in parts:
            if _splittable(p) and max(p.a, start) <= min(p.b, end):
                sub.append(nnf.AlwaysN(max(p.a, start) - start, min(p.b, end) - start, p.arg))
        windows.append(Window(start, end, sub[0] if len(sub) == 1 else nnf.AndN(tuple(sub))))
    return windows
