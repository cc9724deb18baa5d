"""pinstt formulas in rtamt's STL syntax, and rtamt's discrete-time robustness of a signal.

rtamt (optional, ``pip install rtamt``) is the field's reference monitor; this bridge lets a
user cross-check pinstt's semantics, and the test suite and benchmarks use it as an oracle.
Boxes become ``abs`` predicates (same signed distance), interval bounds stay in seconds.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from pinstt.errors import PinsttError
from pinstt.stl import ir


def to_rtamt(f: ir.Formula, layout: ir.SignalLayout) -> str:
    """``f`` in rtamt's STL syntax, fully parenthesised."""
    names = layout.names()

    def text(g: ir.Formula) -> str:
        if isinstance(g, ir.InRegion) and isinstance(g.region, ir.Box) and g.agent is None:
            parts = [f"(abs({names[i]} - {c!r}) <= {h!r})"
                     for i, (c, h) in enumerate(zip(g.region.center, g.region.half))]
            return "(" + " and ".join(parts) + ")"
        if isinstance(g, ir.Linear):
            terms = [repr(g.offset)] + [f"{w!r}*{names[i]}" for i, w in g.weights]
            return f"(({' + '.join(terms)}) >= 0)"
        if isinstance(g, ir.Not):
            return f"(not {text(g.arg)})"
        if isinstance(g, (ir.And, ir.Or)):
            op = " and " if isinstance(g, ir.And) else " or "
            return "(" + op.join(text(a) for a in g.args) + ")"
        if isinstance(g, ir.Implies):
            return f"({text(g.lhs)} implies {text(g.rhs)})"
        if isinstance(g, ir.TEMPORAL):
            iv = f"[{g.interval.a!r},{g.interval.b!r}]"
            if isinstance(g, ir.Eventually):
                return f"(eventually{iv} {text(g.arg)})"
            if isinstance(g, ir.Always):
                return f"(always{iv} {text(g.arg)})"
            return f"({text(g.lhs)} until{iv} {text(g.rhs)})"
        raise PinsttError(f"no rtamt form for {type(g).__name__} (boxes, linear predicates, "
                          "Boolean and temporal operators only)")

    return text(f)


def rtamt_monitor(f: ir.Formula, layout: ir.SignalLayout,
                  dt: float) -> Callable[[np.ndarray], np.ndarray]:
    """rtamt's robustness at every sample, parsed once: signal (N, dim) -> (N,)."""
    try:
        import rtamt
    except ImportError:
        raise PinsttError("rtamt is not installed (pip install rtamt)") from None
    mon = rtamt.StlDiscreteTimeSpecification()
    for name in layout.names():
        mon.declare_var(name, "float")
    mon.unit = "s"
    mon.set_sampling_period(dt, "s", 0.1)
    mon.spec = to_rtamt(f, layout)
    mon.parse()

    def evaluate(x: np.ndarray) -> np.ndarray:
        data: dict[str, Any] = {"time": [k * dt for k in range(x.shape[0])]}
        data.update({n: x[:, j].tolist() for j, n in enumerate(layout.names())})
        return np.array([v for _, v in mon.evaluate(data)], dtype=float)

    return evaluate
