"""Parse `.stl` text into a checked :class:`~pinstt.stl.ir.Spec`.

The Lark LALR parser gives a tree; :class:`_Builder` walks it top-down (declarations must come
before use) and runs every static check, raising :class:`SpecError` with file, line, column,
the offending line with a caret, and what would be right.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from pinstt.errors import SpecError
from pinstt.stl import ir

GRAMMAR = Path(__file__).resolve().parent / "stl.lark"
#: Names that cannot be declared: the single-letter operators and the language's keywords.
RESERVED = {"F", "G", "U", "true", "false", "not", "and", "or", "implies", "iff", "until",
            "eventually", "always", "signal", "agents", "horizon", "const", "region", "spec",
            "ball", "box", "corners", "cylinder", "halfspace", "in", "rel", "dist", "bearing",
            "pi", "sqrt"}
_OPERATOR_WORDS = {"F": "eventually", "G": "always", "U": "until"}
_TERMINAL_WORDS = {"$END": "end of file", "NAME": "a name", "NUMBER": "a number", "CMP": "a comparison (>=, <=, >, <)"}


#: Lark options of the parser. The basic lexer always lexes `F`, `G`, `U` as operators, so
#: `region G = ...` is refused with a clear message instead of clashing later in the formula.
LARK_OPTIONS: dict[str, Any] = {"parser": "lalr", "lexer": "basic", "propagate_positions": True,
                                "maybe_placeholders": False}


@lru_cache(maxsize=1)
def _lark() -> Lark:
    from pinstt.stl.parser_cache import load_or_build

    return load_or_build(GRAMMAR, LARK_OPTIONS)


def caret_context(text: str, line: int | None, column: int | None) -> str | None:
    """The source line ``line`` with a caret under ``column`` (both 1-based)."""
    if line is None:
        return None
    lines = text.splitlines()
    if not 1 <= line <= len(lines):
        return None
    src = lines[line - 1].replace("\t", " ")
    col = max(1, column or 1)
    if len(src) > 100:  # a very long line: the 100 characters around the column
        start = max(0, min(col - 60, len(src) - 100))
        src = ("..." if start else "") + src[start:start + 100] + ("..." if start + 100 < len(src) else "")
        col = col - start + (3 if start else 0)
    return f"    {src}\n    {' ' * (col - 1)}^"


#: deepest nesting of a formula (operators and parentheses); the checks and the semantics
#: walk formulas recursively, and no task needs more than a few levels
MAX_NESTING = 100
#: longest horizon in seconds (the collocation grid and the verifier's cells scale with it;
#: longer ones overflow the derived defaults)
MAX_HORIZON = 1e7
#: parse-tree levels around a formula (statement, spec, predicate, comparison nodes)
_TREE_SLACK = 10
#: parse-tree nodes of arithmetic (a long flat sum is deep only because each '+' nests once)
_ARITHMETIC = frozenset({"add", "sub", "mul", "div", "neg"})


def decode_source(data: bytes, filename: str) -> str:
    """``data`` as UTF-8 text; a SpecError at the line and column of the first invalid byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        shown = data.decode("utf-8", errors="replace")
        raise SpecError(f"invalid UTF-8 (byte 0x{data[exc.start]:02x}); a spec file is UTF-8 text",
                        file=filename, line=line, column=column,
                        context=caret_context(shown, line, column)) from None


def parse_file(path: str | Path) -> ir.Spec:
    """Read and parse a `.stl` file (a regular file of at most ``TEXT_LIMIT`` bytes)."""
    from pinstt.files.inputs import TEXT_LIMIT, read_input, strip_bom

    data = read_input(path, "spec file", limit=TEXT_LIMIT, error=SpecError)
    return parse(strip_bom(decode_source(data, str(path))), filename=str(path))


def parse(text: str, filename: str = "<spec>") -> ir.Spec:
    """Parse and check spec ``text``; ``filename`` is used in error messages."""
    try:
        tree = _lark().parse(text)
    except UnexpectedInput as exc:
        raise _syntax_error(exc, text, filename) from None
    except RecursionError:  # pragma: no cover - Lark's LALR parser does not recurse
        raise SpecError(f"nested too deeply (more than {MAX_NESTING} levels)",
                        file=filename) from None
    _check_nesting(tree, text, filename)
    return _Builder(text, filename).build(tree)


def _check_nesting(tree: Tree, text: str, filename: str) -> None:
    """Refuse a parse tree deeper than MAX_NESTING, at the first node too deep (no recursion)."""
    stack: list[tuple[Tree, int]] = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING + _TREE_SLACK:
            line = getattr(node.meta, "line", None)
            column = getattr(node.meta, "column", None)
            if node.data in _ARITHMETIC:  # a + b + c ... chains one level per term
                message = (f"arithmetic expression too long: more than {MAX_NESTING} terms or "
                           "levels (each +, -, * and / of a chain counts one); a task needs a "
                           "few, so compute the number outside and write it out")
            else:
                message = (f"formula nested more than {MAX_NESTING} levels deep (operators and "
                           "parentheses); simplify it (e.g. '!!f' is 'f')")
            raise SpecError(message, file=filename, line=line, column=column,
                            context=caret_context(text, line, column))
        stack.extend((child, depth + 1) for child in reversed(node.children)
                     if isinstance(child, Tree))


def _describe_expected(expected: set[str]) -> str:
    lark = _lark()
    words = []
    for name in sorted(expected):
        if name in _TERMINAL_WORDS:
            words.append(_TERMINAL_WORDS[name])
            continue
        try:
            pattern = lark.get_terminal(name).pattern
            words.append(f"'{pattern.value}'")
        except KeyError:
            words.append(name)
    words = sorted(set(words))
    statement_words = {f"'{w}'" for w in ("signal", "agents", "horizon", "const", "region", "spec")}
    if set(words) - statement_words - {"end of file"}:
        words = [w for w in words if w not in statement_words and w != "end of file"]
    elif set(words) & statement_words:
        words = ["the end of the statement (a new declaration or the end of file)"]
    if len(words) > 12:
        words = words[:12] + ["..."]
    return ", ".join(words)


def _acceptable(exc: UnexpectedInput) -> set[str]:
    """Terminals the parser would accept at the error (exact, from the interactive parser)."""
    accepts = getattr(exc, "accepts", None)
    if accepts:
        return set(accepts)
    parser = getattr(exc, "interactive_parser", None)
    if parser is not None:
        try:
            return set(parser.accepts())
        except Exception:  # pragma: no cover - fall back to the parse table's guess
            pass
    return set(getattr(exc, "expected", None) or getattr(exc, "allowed", None) or ())


def _previous_token(exc: UnexpectedInput) -> Token | None:
    """The last token the parser shifted before the error, if known."""
    state = getattr(exc, "state", None)
    stack = getattr(state, "value_stack", None) or []
    return stack[-1] if stack and isinstance(stack[-1], Token) else None


def _hint(exc: UnexpectedInput, token: str | None, expected: set[str]) -> str:
    """A short explanation for the common mistakes the bare expected-set does not make clear."""
    prev = _previous_token(exc)
    if expected == {"LSQB"} and prev is not None and str(prev) in _OPERATOR_WORDS:
        op = str(prev)
        return (f" ('{op}' is the {_OPERATOR_WORDS[op]} operator and needs an interval, e.g. "
                f"{op}[0,5]; a region cannot be named '{op}')")
    if expected == {"LSQB"} and prev is not None and str(prev) in ("eventually", "always", "until"):
        return f" ('{prev}' needs an interval, e.g. {prev}[0,5])"
    if token == "[" and prev is not None and prev.type == "NAME":
        return (f" ('{prev}' is not an operator; the temporal operators are F/eventually, "
                "G/always and U/until)")
    if token in ("<->", "iff"):
        return " ('<->' does not chain; add parentheses, e.g. (a <-> b) <-> c)"
    if token in ("U", "until"):
        return " ('U' does not chain; add parentheses, e.g. (a U[0,1] b) U[0,1] c)"
    return ""


def _clip(token: str) -> str:
    """A token for a message: at most 40 characters of the offending line."""
    return token if len(token) <= 40 else token[:37] + "..."


def _syntax_error(exc: UnexpectedInput, text: str, filename: str) -> SpecError:
    line, column = getattr(exc, "line", None), getattr(exc, "column", None)
    expected_set = _acceptable(exc)
    if isinstance(exc, UnexpectedEOF) or (isinstance(exc, UnexpectedToken) and exc.token.type == "$END"):
        lines = text.splitlines() or [""]
        line = len(lines)
        column = len(lines[-1]) + 1
        msg = (f"unexpected end of file; expected {_describe_expected(expected_set)}"
               + _hint(exc, None, expected_set))
    elif isinstance(exc, UnexpectedToken):
        tok = exc.token
        if expected_set == {"NAME"} and str(tok) in RESERVED:
            hint = (f" (it is the {_OPERATOR_WORDS[str(tok)]} operator; e.g. 'Green' instead of 'G')"
                    if str(tok) in _OPERATOR_WORDS else "")
            msg = f"'{_clip(str(tok))}' is a reserved word and cannot be used as a name here{hint}"
        else:
            msg = (f"unexpected '{_clip(str(tok))}'; expected {_describe_expected(expected_set)}"
                   + _hint(exc, str(tok), expected_set))
    elif isinstance(exc, UnexpectedCharacters):
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else "?"
        msg = f"unexpected character '{ch}'"
        if expected_set:
            msg += f"; expected {_describe_expected(expected_set)}"
    else:  # pragma: no cover - other Lark errors
        msg = str(exc).splitlines()[0]
    return SpecError(msg, file=filename, line=line, column=column,
                     context=caret_context(text, line, column))


class _Builder:
    """Walks a parse tree into IR, checking names, dimensions, sizes and bounds."""

    def __init__(self, text: str, filename: str) -> None:
        self.text, self.filename = text, filename
        self.layout: ir.SignalLayout | None = None
        self.horizon: float | None = None
        self.horizon_at: Any = None
        self.consts: dict[str, float] = {}
        self.regions: dict[str, ir.Shape] = {}
        self.formula: ir.Formula | None = None

    # -- errors ------------------------------------------------------------------------
    def error(self, node: Any, message: str) -> SpecError:
        line = column = None
        if isinstance(node, Token):
            line, column = node.line, node.column
        elif isinstance(node, Tree) and getattr(node.meta, "line", None) is not None:
            line, column = node.meta.line, node.meta.column
        elif isinstance(node, tuple):
            line, column = node
        return SpecError(message, file=self.filename, line=line, column=column,
                         context=caret_context(self.text, line, column))

    def pos(self, node: Any) -> ir.Pos | None:
        if isinstance(node, Token):
            return ir.Pos(node.line, node.column)
        if isinstance(node, Tree) and getattr(node.meta, "line", None) is not None:
            return ir.Pos(node.meta.line, node.meta.column)
        return None

    def end_pos(self) -> tuple[int, int]:
        lines = self.text.splitlines() or [""]
        return (len(lines), len(lines[-1]) + 1)

    # -- top level ---------------------------------------------------------------------
    def build(self, tree: Tree) -> ir.Spec:
        for stmt in tree.children:
            getattr(self, f"stmt_{stmt.data}")(stmt)
        if self.layout is None:
            raise self.error(self.end_pos(), "missing signal declaration; add e.g. 'signal x, y'")
        if self.horizon is None:
            raise self.error(self.end_pos(), "missing horizon declaration; add e.g. 'horizon 20'")
        if self.formula is None:
            raise self.error(self.end_pos(), "missing spec; add e.g. 'spec F[0,10] Goal'")
        needed = ir.formula_horizon(self.formula)
        if needed > self.horizon + 1e-9:
            raise self.error(self.horizon_at,
                             f"declared horizon {_fmt(self.horizon)} s is shorter than the formula's "
                             f"horizon {_fmt(needed)} s; declare 'horizon {_fmt(needed)}' or more")
        return ir.Spec(self.layout, self.horizon, tuple(self.regions.items()), self.formula,
                       source=self.text)

    def declare(self, tok: Token, kind: str) -> str:
        name = str(tok)
        if name in RESERVED:
            hint = (f" (it is the {_OPERATOR_WORDS[name]} operator; e.g. 'Green' instead of 'G')"
                    if name in _OPERATOR_WORDS else "")
            raise self.error(tok, f"'{name}' is a reserved word and cannot name a {kind}{hint}")
        taken = None
        if name in self.consts:
            taken = "constant"
        elif name in self.regions:
            taken = "region"
        elif self.layout and (name in self.layout.components or name in self.layout.agents):
            taken = "signal component" if name in self.layout.components else "agent"
        if taken:
            raise self.error(tok, f"duplicate name '{name}': already declared as a {taken}")
        return name

    def need_layout(self, node: Any) -> ir.SignalLayout:
        if self.layout is None:
            raise self.error(node, "the signal must be declared first ('signal x, y' or "
                                   "'agents a1, a2 : x, y')")
        return self.layout

    def stmt_signal_decl(self, node: Tree) -> None:
        self._set_layout(node, node.children[0].children, ())

    def stmt_agents_decl(self, node: Tree) -> None:
        agents, comps = node.children
        self._set_layout(node, comps.children, agents.children)

    def _set_layout(self, node: Tree, comps: list[Token], agents: list[Token]) -> None:
        if self.layout is not None:
            raise self.error(node, "the signal is declared twice; keep one 'signal' or 'agents' line")
        seen: set[str] = set()
        for tok in [*agents, *comps]:
            name = str(tok)
            if name in RESERVED:
                raise self.error(tok, f"'{name}' is a reserved word and cannot name a signal component or agent")
            if name in seen:
                raise self.error(tok, f"duplicate name '{name}' in the signal declaration")
            if name in self.consts or name in self.regions:
                raise self.error(tok, f"duplicate name '{name}': already declared")
            seen.add(name)
        self.layout = ir.SignalLayout(tuple(map(str, comps)), tuple(map(str, agents)))

    def stmt_horizon_decl(self, node: Tree) -> None:
        if self.horizon is not None:
            raise self.error(node, "horizon declared twice; keep one 'horizon' line")
        value = self.number(node.children[0])
        if not value > 0:
            raise self.error(node.children[0], f"horizon must be positive, got {_fmt(value)}")
        if not value <= MAX_HORIZON:
            raise self.error(node.children[0], f"horizon {_fmt(value)} s is longer than "
                             f"{MAX_HORIZON:g} s (about {MAX_HORIZON / 86400:.0f} days), which "
                             "no tube could be trained or verified over; split the task")
        self.horizon, self.horizon_at = value, node

    def stmt_const_decl(self, node: Tree) -> None:
        tok, expr = node.children
        name = self.declare(tok, "constant")
        self.consts[name] = self.number(expr)

    def stmt_region_decl(self, node: Tree) -> None:
        layout = self.need_layout(node)
        tok, union = node.children
        name = self.declare(tok, "region")
        self.regions[name] = self.region_union(union, layout.agent_dim)

    def stmt_spec_decl(self, node: Tree) -> None:
        self.need_layout(node)
        if self.formula is not None:
            raise self.error(node, "a file has exactly one spec; combine the tasks with '&'")
        self.formula = self.formula_of(node.children[0])

    # -- numbers -----------------------------------------------------------------------
    def number(self, node: Any) -> float:
        value = self.affine(node, allow_signal=False)[1]
        if not math.isfinite(value):
            raise self.error(node, "number is not finite")
        return value

    def affine(self, node: Any, allow_signal: bool) -> tuple[dict[int, float], float]:
        """Evaluate an arithmetic node as an affine form ``(weights by flat index, offset)``."""
        kind = node.data if isinstance(node, Tree) else None
        ch = node.children if isinstance(node, Tree) else []
        if kind == "number":
            return {}, float(ch[0])
        if kind == "pi":
            return {}, math.pi
        if kind == "sqrt":
            w, v = self.affine(ch[0], allow_signal=False)
            if v < 0:
                raise self.error(node, f"sqrt of a negative number ({_fmt(v)})")
            return {}, math.sqrt(v)
        if kind == "neg":
            w, v = self.affine(ch[0], allow_signal)
            return {k: -x for k, x in w.items()}, -v
        if kind in ("add", "sub"):
            wa, va = self.affine(ch[0], allow_signal)
            wb, vb = self.affine(ch[1], allow_signal)
            sign = 1.0 if kind == "add" else -1.0
            out = dict(wa)
            for k, x in wb.items():
                out[k] = out.get(k, 0.0) + sign * x
            return out, va + sign * vb
        if kind in ("mul", "div"):
            wa, va = self.affine(ch[0], allow_signal)
            wb, vb = self.affine(ch[1], allow_signal)
            if kind == "div":
                if wb:
                    raise self.error(node, "cannot divide by a signal component (predicates must be linear)")
                if vb == 0:
                    raise self.error(node, "division by zero")
                return {k: x / vb for k, x in wa.items()}, va / vb
            if wa and wb:
                raise self.error(node, "product of two signal components; predicates must be linear")
            if wa:
                return {k: x * vb for k, x in wa.items()}, va * vb
            return {k: x * va for k, x in wb.items()}, va * vb
        if kind == "name":
            tok = ch[0]
            name = str(tok)
            if name in self.consts:
                return {}, self.consts[name]
            if self.layout and name in self.layout.components:
                if not allow_signal:
                    raise self.error(tok, f"'{name}' is a signal component; a number is needed here")
                if self.layout.agents:
                    raise self.error(tok, f"'{name}' is ambiguous with several agents; write "
                                          f"'{self.layout.agents[0]}.{name}'")
                return {self.layout.components.index(name): 1.0}, 0.0
            if name in self.regions:
                raise self.error(tok, f"'{name}' is a region; a number is needed here")
            if allow_signal and self.layout and not self.layout.agents:
                raise self.error(tok, f"unknown name '{name}'"
                                 + self._known("components", self.layout.components)
                                 + self._known("constants", self.consts))
            raise self.error(tok, f"unknown name '{name}'" + self._known("constants", self.consts))
        if kind == "component":
            agent, comp = map(str, ch)
            layout = self.layout
            if not allow_signal:
                raise self.error(ch[0], f"'{agent}.{comp}' is a signal component; a number is needed here")
            if layout is None or agent not in layout.agents:
                raise self.error(ch[0], f"unknown agent '{agent}'" + self._known("agents", layout.agents if layout else ()))
            if comp not in layout.components:
                raise self.error(ch[1], f"unknown component '{comp}'" + self._known("components", layout.components))
            return {layout.agents.index(agent) * layout.agent_dim + layout.components.index(comp): 1.0}, 0.0
        raise self.error(node, f"unsupported expression {kind}")  # pragma: no cover

    def _known(self, what: str, names: Any) -> str:
        names = list(names)
        return f"; known {what}: {', '.join(names)}" if names else ""

    def vector(self, node: Tree) -> tuple[float, ...]:
        return tuple(self.number(c) for c in node.children)

    # -- regions -----------------------------------------------------------------------
    def region_union(self, node: Tree, dim: int) -> ir.Shape:
        parts = tuple(s for c in node.children for s in ir.shapes_of(self.region_atom(c, dim)))
        return parts[0] if len(parts) == 1 else ir.Union_(parts)

    def positive(self, node: Any, value: float, what: str) -> float:
        if not value > 0:
            raise self.error(node, f"{what} must be positive, got {_fmt(value)}")
        return value

    def region_atom(self, node: Tree, dim: int) -> ir.Shape:
        kind, ch = node.data, node.children
        if kind == "region_ref":
            name = str(ch[0])
            if name not in self.regions:
                raise self.error(ch[0], f"unknown region '{name}'" + self._known("regions", self.regions))
            return self.regions[name]
        if kind == "ball":
            center = self.check_dim(ch[0], self.vector(ch[0]), dim, "ball centre")
            return ir.Ball(center, self.positive(ch[1], self.number(ch[1]), "ball radius"))
        if kind in ("box", "box_cube"):
            center = self.check_dim(ch[0], self.vector(ch[0]), dim, "box centre")
            if kind == "box_cube":
                half = (self.number(ch[1]),) * dim
            else:
                half = self.vector(ch[1])
                if len(half) == 1:
                    half = half * dim
                self.check_dim(ch[1], half, dim, "box half-sizes")
            for h in half:
                self.positive(ch[1], h, "box half-size")
            return ir.Box(center, half)
        if kind == "corners":
            lo = self.check_dim(ch[0], self.vector(ch[0]), dim, "lower corner")
            hi = self.check_dim(ch[1], self.vector(ch[1]), dim, "upper corner")
            for a, b in zip(lo, hi):
                if not b > a:
                    raise self.error(ch[1], f"upper corner must exceed the lower corner on every axis "
                                            f"({_fmt(b)} <= {_fmt(a)})")
            return ir.Box(tuple((a + b) / 2 for a, b in zip(lo, hi)),
                          tuple((b - a) / 2 for a, b in zip(lo, hi)))
        if kind == "cylinder":
            layout = self.need_layout(node)
            if dim != 3:
                raise self.error(node, f"a cylinder needs a 3-D signal; this signal has {dim} components")
            axis = str(ch[0])
            if axis not in layout.components:
                raise self.error(ch[0], f"cylinder axis '{axis}' is not a signal component"
                                 + self._known("components", layout.components))
            center = self.check_dim(ch[1], self.vector(ch[1]), 2, "cylinder centre (the two other axes)")
            return ir.Cylinder(layout.components.index(axis), center,
                               self.positive(ch[2], self.number(ch[2]), "cylinder radius"))
        if kind == "halfspace":
            normal = self.check_dim(ch[0], self.vector(ch[0]), dim, "half-space normal")
            if not any(normal):
                raise self.error(ch[0], "half-space normal must not be zero")
            return ir.HalfSpace(normal, self.number(ch[1]))
        raise self.error(node, f"unsupported region {kind}")  # pragma: no cover

    def check_dim(self, node: Any, vec: tuple[float, ...], dim: int, what: str) -> tuple[float, ...]:
        if len(vec) != dim:
            raise self.error(node, f"{what} has {len(vec)} components but the signal has {dim}; "
                                   f"give {dim} numbers")
        return vec

    # -- formulas ----------------------------------------------------------------------
    def interval(self, node: Tree) -> ir.Interval:
        a, b = (self.number(c) for c in node.children)
        if a < 0:
            raise self.error(node.children[0], f"interval bound must be non-negative, got {_fmt(a)}")
        if a > b:
            raise self.error(node, f"empty interval [{_fmt(a)}, {_fmt(b)}]: the lower bound exceeds "
                                   f"the upper; write [{_fmt(b)}, {_fmt(a)}]?")
        return ir.Interval(a, b)

    def agent(self, tok: Token) -> str:
        layout = self.need_layout(tok)
        name = str(tok)
        if not layout.agents:
            raise self.error(tok, f"'{name}' is not an agent: this signal has a single agent "
                                  "(declare 'agents a1, a2 : x, y' for multi-agent tasks)")
        if name not in layout.agents:
            raise self.error(tok, f"unknown agent '{name}'" + self._known("agents", layout.agents))
        return name

    def formula_of(self, node: Tree) -> ir.Formula:
        kind, ch, p = node.data, node.children, self.pos(node)
        if kind == "paren":
            return self.formula_of(ch[0])
        if kind == "true_":
            return ir.TrueF(pos=p)
        if kind == "false_":
            return ir.FalseF(pos=p)
        if kind == "not_":
            return ir.Not(self.formula_of(ch[0]), pos=p)
        if kind == "and_chain":
            return ir.And(tuple(self.formula_of(c) for c in ch), pos=p)
        if kind == "or_chain":
            return ir.Or(tuple(self.formula_of(c) for c in ch), pos=p)
        if kind == "implies":
            return ir.Implies(self.formula_of(ch[0]), self.formula_of(ch[1]), pos=p)
        if kind == "iff":
            return ir.Iff(self.formula_of(ch[0]), self.formula_of(ch[1]), pos=p)
        if kind == "eventually":
            return ir.Eventually(self.interval(ch[0]), self.formula_of(ch[1]), pos=p)
        if kind == "always":
            return ir.Always(self.interval(ch[0]), self.formula_of(ch[1]), pos=p)
        if kind == "until":
            return ir.Until(self.interval(ch[1]), self.formula_of(ch[0]), self.formula_of(ch[2]), pos=p)
        return self.predicate(node)

    def predicate(self, node: Tree) -> ir.Formula:
        layout = self.need_layout(node)
        kind, ch, p = node.data, node.children, self.pos(node)
        if kind == "region_pred":
            tok = ch[0]
            name = str(tok)
            if name in self.regions:
                if layout.agents:
                    raise self.error(tok, f"which agent must be in '{name}'? write "
                                          f"'{layout.agents[0]} in {name}'")
                return ir.InRegion(name, self.regions[name], None, pos=p)
            if name in layout.components or name in self.consts:
                what = "a signal component" if name in layout.components else "a constant"
                raise self.error(tok, f"'{name}' is {what}, not a predicate; compare it, "
                                      f"e.g. '{name} >= 1'")
            raise self.error(tok, f"unknown region '{name}'" + self._known("regions", self.regions))
        if kind == "agent_in":
            agent = self.agent(ch[0])
            shape = self.region_atom(ch[1], layout.agent_dim)
            name = str(ch[1].children[0]) if ch[1].data == "region_ref" else _print_shape_inline(shape, layout)
            return ir.InRegion(name, shape, agent, pos=p)
        if kind == "relative":
            a, b = self.agent(ch[0]), self.agent(ch[1])
            if a == b:
                raise self.error(ch[1], f"rel({a}, {b}) compares an agent with itself; name two agents")
            return ir.Relative(a, b, self.region_atom(ch[2], layout.agent_dim), pos=p)
        if kind == "distance":
            a, b = self.agent(ch[0]), self.agent(ch[1])
            if a == b:
                raise self.error(ch[1], f"dist({a}, {b}) compares an agent with itself; name two agents")
            weights, d = self.affine(ch[3], allow_signal=False)
            self.positive(ch[3], d, "distance bound")
            near = ir.Relative(a, b, ir.Ball((0.0,) * layout.agent_dim, d), pos=p)
            return near if str(ch[2]) in ("<=", "<") else ir.Not(near, pos=p)
        if kind == "bearing":
            a, b = self.agent(ch[0]), self.agent(ch[1])
            if a == b:
                raise self.error(ch[1], f"bearing({a}, {b}) compares an agent with itself; name two agents")
            if layout.agent_dim < 2:
                raise self.error(node, "bearing needs at least 2 components per agent")
            lo, hi = self.number(ch[2]), self.number(ch[3])
            if not lo < hi or hi - lo >= 2 * math.pi:
                raise self.error(node, f"bearing interval [{_fmt(lo)}, {_fmt(hi)}] must have lo < hi "
                                       "and span less than 2*pi")
            return ir.Bearing(a, b, lo, hi, pos=p)
        if kind == "linear":
            lhs, op, rhs = ch
            wl, vl = self.affine(lhs, allow_signal=True)
            wr, vr = self.affine(rhs, allow_signal=True)
            sign = 1.0 if str(op) in (">=", ">") else -1.0
            weights = dict(wl)
            for k, x in wr.items():
                weights[k] = weights.get(k, 0.0) - x
            weights = {k: sign * x for k, x in weights.items() if x != 0.0}
            if not weights:
                raise self.error(node, "comparison does not involve the signal; use 'true' or 'false'")
            return ir.Linear(tuple(sorted(weights.items())), sign * (vl - vr), pos=p)
        raise self.error(node, f"unsupported predicate {kind}")  # pragma: no cover


def _fmt(x: float) -> str:
    return f"{x:g}"


def _print_shape_inline(shape: ir.Shape, layout: ir.SignalLayout) -> str:
    from pinstt.stl.printer import format_shape

    return format_shape(shape, layout)
