"""Canonical text of the IR: ``parse(format_spec(s)) == s`` for every spec."""

from __future__ import annotations

from pinstt.stl import ir

# Binding levels, loosest first (see grammar/stl.lark).
_IFF, _IMPLIES, _OR, _AND, _UNTIL, _UNARY, _ATOM = range(7)


def num(x: float) -> str:
    """Shortest text that reads back as exactly ``x`` (``20`` for 20.0)."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


def _vec(v: tuple[float, ...]) -> str:
    return "[" + ", ".join(num(x) for x in v) + "]"


def format_shape(shape: ir.Shape, layout: ir.SignalLayout) -> str:
    """A region constructor (unions joined by ``|``)."""
    if isinstance(shape, ir.Ball):
        return f"ball({_vec(shape.center)}, {num(shape.radius)})"
    if isinstance(shape, ir.Box):
        return f"box({_vec(shape.center)}, {_vec(shape.half)})"
    if isinstance(shape, ir.Cylinder):
        return f"cylinder({layout.components[shape.axis]}, {_vec(shape.center)}, {num(shape.radius)})"
    if isinstance(shape, ir.HalfSpace):
        return f"halfspace({_vec(shape.normal)}, {num(shape.offset)})"
    if isinstance(shape, ir.Union_):
        return " | ".join(format_shape(p, layout) for p in shape.parts)
    raise TypeError(f"not a shape: {shape!r}")


def _level(f: ir.Formula) -> int:
    if isinstance(f, ir.Iff):
        return _IFF
    if isinstance(f, ir.Implies):
        return _IMPLIES
    if isinstance(f, ir.Or):
        return _OR
    if isinstance(f, ir.And):
        return _AND
    if isinstance(f, ir.Until):
        return _UNTIL
    if isinstance(f, (ir.Not, ir.Eventually, ir.Always)):
        return _UNARY
    return _ATOM


def _is_distance(f: ir.Relative) -> bool:
    """A relative position in a ball at the origin is a distance bound (``dist(a, b) <= r``)."""
    return isinstance(f.region, ir.Ball) and not any(f.region.center)


class _Printer:
    def __init__(self, layout: ir.SignalLayout, regions: dict[str, ir.Shape]) -> None:
        self.layout, self.regions = layout, regions

    def at(self, f: ir.Formula, level: int) -> str:
        text = self.fmt(f)
        return f"({text})" if _level(f) < level else text

    def shape_ref(self, name: str | None, shape: ir.Shape) -> str:
        if name is not None:
            # a membership keeps its own spelling: the declared name, else the inline shape
            return name if self.regions.get(name) == shape else format_shape(shape, self.layout)
        for declared, s in self.regions.items():
            if s == shape:
                return declared
        return format_shape(shape, self.layout)

    def linear(self, f: ir.Linear) -> str:
        names = self.layout.names()
        parts: list[str] = []
        for idx, w in f.weights:
            sign = "-" if w < 0 else "+"
            term = names[idx] if abs(w) == 1.0 else f"{num(abs(w))}*{names[idx]}"
            parts.append(term if not parts and sign == "+" else f"{sign} {term}" if parts else f"-{term}")
        if f.offset:
            parts.append(f"{'-' if f.offset < 0 else '+'} {num(abs(f.offset))}")
        return " ".join(parts) + " >= 0"

    def fmt(self, f: ir.Formula) -> str:
        if isinstance(f, ir.TrueF):
            return "true"
        if isinstance(f, ir.FalseF):
            return "false"
        if isinstance(f, ir.InRegion):
            ref = self.shape_ref(f.name, f.region)
            return ref if f.agent is None else f"{f.agent} in {ref}"
        if isinstance(f, ir.Relative) and _is_distance(f):
            return f"dist({f.agent}, {f.other}) <= {num(f.region.radius)}"
        if isinstance(f, ir.Not) and isinstance(f.arg, ir.Relative) and _is_distance(f.arg):
            return f"dist({f.arg.agent}, {f.arg.other}) >= {num(f.arg.region.radius)}"
        if isinstance(f, ir.Relative):
            return f"rel({f.agent}, {f.other}) in {self.shape_ref(None, f.region)}"
        if isinstance(f, ir.Bearing):
            return f"bearing({f.agent}, {f.other}) in [{num(f.lo)}, {num(f.hi)}]"
        if isinstance(f, ir.Linear):
            return self.linear(f)
        if isinstance(f, ir.Not):
            if isinstance(f.arg, ir.Relative) or (isinstance(f.arg, ir.InRegion) and f.arg.agent):
                return f"!({self.fmt(f.arg)})"  # `!a1 in O` parses the same but reads badly
            return "!" + self.at(f.arg, _UNARY)
        if isinstance(f, ir.And):
            return " & ".join(self.at(a, _UNTIL) for a in f.args)
        if isinstance(f, ir.Or):
            return " | ".join(self.at(a, _AND) for a in f.args)
        if isinstance(f, ir.Implies):
            return f"{self.at(f.lhs, _OR)} -> {self.at(f.rhs, _IMPLIES)}"
        if isinstance(f, ir.Iff):
            return f"{self.at(f.lhs, _IMPLIES)} <-> {self.at(f.rhs, _IMPLIES)}"
        if isinstance(f, (ir.Eventually, ir.Always)):
            op = "F" if isinstance(f, ir.Eventually) else "G"
            return f"{op}[{num(f.interval.a)}, {num(f.interval.b)}] {self.at(f.arg, _UNARY)}"
        if isinstance(f, ir.Until):
            return (f"{self.at(f.lhs, _UNARY)} U[{num(f.interval.a)}, {num(f.interval.b)}] "
                    f"{self.at(f.rhs, _UNARY)}")
        raise TypeError(f"not a formula: {f!r}")


def format_formula(f: ir.Formula, layout: ir.SignalLayout,
                   regions: dict[str, ir.Shape] | None = None) -> str:
    """Canonical text of formula ``f`` (regions by name where declared)."""
    return _Printer(layout, regions or {}).fmt(f)


def format_spec(spec: ir.Spec) -> str:
    """Canonical text of a whole spec; parses back to an equal :class:`~pinstt.stl.ir.Spec`."""
    layout = spec.layout
    lines = []
    if layout.agents:
        lines.append(f"agents {', '.join(layout.agents)} : {', '.join(layout.components)}")
    else:
        lines.append(f"signal {', '.join(layout.components)}")
    lines.append(f"horizon {num(spec.horizon)}")
    regions = dict(spec.regions)
    for name, shape in spec.regions:
        lines.append(f"region {name} = {format_shape(shape, layout)}")
    lines.append(f"spec {format_formula(spec.formula, layout, regions)}")
    return "\n".join(lines) + "\n"
