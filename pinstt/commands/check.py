"""`pinstt check FILE...`: parse and check `.stl` files; print a summary of each.

Every file is checked; the errors of each failing file go to stderr as
``file:line:col: error: ...`` with the offending line and a caret, and the exit code is 2 if
any file failed.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Iterable
from fractions import Fraction
from pathlib import Path

from pinstt.errors import SpecError
from pinstt.stl import ir
from pinstt.stl.parser import parse_file
from pinstt.stl.printer import format_spec

HELP = "parse and check .stl files; print a summary"

#: largest denominator tried when reading an interval bound as a fraction of seconds
_MAX_DENOMINATOR = 10**6


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `pinstt check`."""
    parser.add_argument("files", nargs="+", type=Path, metavar="FILE", help=".stl spec file(s)")


def grid_spacing(bounds: Iterable[float]) -> float | None:
    """Largest time step ``dt`` that divides every bound (their rational gcd).

    Returns ``math.inf`` when no bound is positive (any step works) and ``None`` when the
    bounds have no common divisor of the form p/q with q <= 10**6 (e.g. an irrational bound).
    """
    gcd: Fraction | None = None
    for b in bounds:
        if b == 0:
            continue
        frac = Fraction(b).limit_denominator(_MAX_DENOMINATOR)
        if abs(float(frac) - b) > 4 * math.ulp(b):  # not a simple fraction, e.g. sqrt(2)
            return None
        if gcd is None:
            gcd = frac
        else:
            num = math.gcd(gcd.numerator * frac.denominator, frac.numerator * gcd.denominator)
            gcd = Fraction(num, gcd.denominator * frac.denominator)
    return math.inf if gcd is None else float(gcd)


def _n(x: float) -> str:
    """A number, short."""
    return f"{x:g}"


def _v(xs: tuple[float, ...]) -> str:
    """A vector, short."""
    return "[" + ", ".join(_n(x) for x in xs) + "]"


def describe_shape(shape: ir.Shape, layout: ir.SignalLayout) -> str:
    """One-line kind and size of a region, e.g. ``ball, radius 0.5 at [1, 1, 1]``."""
    if isinstance(shape, ir.Ball):
        return f"ball, radius {_n(shape.radius)} at {_v(shape.center)}"
    if isinstance(shape, ir.Box):
        size = " x ".join(_n(2 * h) for h in shape.half)
        lo = tuple(c - h for c, h in zip(shape.center, shape.half))
        hi = tuple(c + h for c, h in zip(shape.center, shape.half))
        return f"box, size {size} (half-sizes {_v(shape.half)}), corners {_v(lo)} .. {_v(hi)}"
    if isinstance(shape, ir.Cylinder):
        axis = layout.components[shape.axis]
        return f"cylinder along {axis}, radius {_n(shape.radius)} around {_v(shape.center)}"
    if isinstance(shape, ir.HalfSpace):
        return f"half-space, normal {_v(shape.normal)} . p <= {_n(shape.offset)}"
    if isinstance(shape, ir.Union_):
        parts = ir.shapes_of(shape)
        inner = "; ".join(describe_shape(p, layout) for p in parts)
        return f"union of {len(parts)}: {inner}"
    raise TypeError(f"not a shape: {shape!r}")  # pragma: no cover


def describe_layout(layout: ir.SignalLayout) -> str:
    """The signal layout in words, e.g. ``4 agents a1, a2, a3, a4 with components x, y (dim 8)``."""
    comps = ", ".join(layout.components)
    if layout.agents:
        return (f"{layout.n_agents} agents {', '.join(layout.agents)}, each with components "
                f"{comps} (flat dim {layout.dim}: {', '.join(layout.names())})")
    return f"one agent, components {comps} (dim {layout.dim})"


def summary(spec: ir.Spec, path: str | Path) -> str:
    """The report `pinstt check` prints for a valid spec."""
    needed = ir.formula_horizon(spec.formula)
    bounds = sorted(ir.interval_bounds(spec.formula))
    dt = grid_spacing(bounds)
    lines = [f"{path}: ok", f"  signal:   {describe_layout(spec.layout)}",
             f"  horizon:  {_n(spec.horizon)} s declared; the formula looks {_n(needed)} s ahead"]
    if spec.regions:
        width = max(len(name) for name, _ in spec.regions)
        lines.append("  regions:")
        lines += [f"    {name:<{width}}  {describe_shape(shape, spec.layout)}"
                  for name, shape in spec.regions]
    else:
        lines.append("  regions:  none")
    lines.append("  bounds:   " + (", ".join(_n(b) for b in bounds) + " s" if bounds else "none"))
    if dt is None:
        grid = "no common divisor (an interval bound is not a simple fraction)"
    elif math.isinf(dt):
        grid = "any (no positive interval bound)"
    else:
        grid = f"{_n(dt)} s (largest time step dividing every bound; use dt = {_n(dt)}/k)"
    lines.append(f"  grid:     {grid}")
    lines.append("  canonical:")
    lines += ["    " + line for line in format_spec(spec).splitlines()]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Check every file; 0 if all are valid, 2 otherwise."""
    failed = printed = 0
    for path in args.files:
        try:
            spec = parse_file(path)
        except SpecError as exc:
            failed += 1
            print(exc.render(), file=sys.stderr)
            continue
        if printed:
            print()
        print(summary(spec, path))
        printed += 1
    if failed:
        n = len(args.files)
        print(f"pinstt check: {failed} of {n} file{'s' if n > 1 else ''} failed", file=sys.stderr)
        return 2
    return 0
