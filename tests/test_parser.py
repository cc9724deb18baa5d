"""Every construct of the language parses to the expected IR."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from pinstt.stl import ir, parse, parse_file
from pinstt.stl.printer import format_spec

SPECS = Path(__file__).resolve().parents[1] / "specs"

A = ir.Ball((0.0, 0.0), 1.0)
B = ir.Box((1.0, 1.0), (0.5, 0.5))
C = ir.Ball((2.0, 2.0), 0.5)
HEAD = ("signal x, y\nhorizon 100\nregion A = ball([0, 0], 1)\nregion B = box([1, 1], 0.5)\n"
        "region C = ball([2, 2], 0.5)\n")
a, b, c = (ir.InRegion(n, s) for n, s in (("A", A), ("B", B), ("C", C)))
I01, I05 = ir.Interval(0.0, 1.0), ir.Interval(0.0, 5.0)


def formula(text: str) -> ir.Formula:
    """The formula of ``spec text`` over the regions A, B, C."""
    return parse(HEAD + f"spec {text}\n").formula


# ---- declarations -------------------------------------------------------------------------


def test_signal_and_horizon() -> None:
    s = parse("signal x, y, z\nhorizon 20\nspec true\n")
    assert s.layout == ir.SignalLayout(("x", "y", "z"))
    assert (s.layout.dim, s.layout.n_agents, s.layout.agents) == (3, 1, ())
    assert s.horizon == 20.0 and s.regions == () and s.formula == ir.TrueF()


def test_agents() -> None:
    s = parse("agents a1, a2, a3 : x, y\nhorizon 1\nspec true\n")
    assert s.layout == ir.SignalLayout(("x", "y"), ("a1", "a2", "a3"))
    assert s.layout.dim == 6 and s.layout.names()[:3] == ("a1.x", "a1.y", "a2.x")
    assert s.layout.agent_slice("a2") == slice(2, 4)


def test_constants_and_arithmetic() -> None:
    s = parse("signal x\nconst d = 0.5\nconst e = 2*d + (1 - d)/2\nconst r = sqrt(2)*pi - -1\n"
              "horizon 4*e\nregion A = ball([e], d)\nregion Bx = ball([r], 1e-2)\nspec true\n")
    assert s.horizon == 5.0
    assert s.region("A") == ir.Ball((1.25,), 0.5)
    assert s.region("Bx") == ir.Ball((math.sqrt(2) * math.pi + 1,), 0.01)


def test_declarations_in_any_order_and_comments() -> None:
    s = parse("# a comment\nhorizon 3   # trailing\nsignal\n  x ,\n y\nspec\n  true # end\n")
    assert s.horizon == 3.0 and s.layout.components == ("x", "y")


@pytest.mark.parametrize("text, shape", [
    ("ball([1, -2], 0.5)", ir.Ball((1.0, -2.0), 0.5)),
    ("box([1, 2], [0.5, 0.25])", ir.Box((1.0, 2.0), (0.5, 0.25))),
    ("box([1, 2], 0.5)", ir.Box((1.0, 2.0), (0.5, 0.5))),
    ("box([1, 2], [0.5])", ir.Box((1.0, 2.0), (0.5, 0.5))),
    ("corners([0, -1], [1, 0.5])", ir.Box((0.5, -0.25), (0.5, 0.75))),
    ("halfspace([1, -1], 2)", ir.HalfSpace((1.0, -1.0), 2.0)),
    ("ball([0, 0], 1) | box([3, 3], 1)", ir.Union_((ir.Ball((0.0, 0.0), 1.0), ir.Box((3.0, 3.0), (1.0, 1.0))))),
])
def test_region_constructors(text: str, shape: ir.Shape) -> None:
    s = parse(f"signal x, y\nhorizon 1\nregion R = {text}\nspec R\n")
    assert s.region("R") == shape
    assert s.formula == ir.InRegion("R", shape)


def test_cylinder() -> None:
    s = parse("signal x, y, z\nhorizon 1\nregion O = cylinder(z, [2, 2.5], 0.5) | cylinder(x, [0, 1], 2)\n"
              "spec !O\n")
    assert s.region("O") == ir.Union_((ir.Cylinder(2, (2.0, 2.5), 0.5), ir.Cylinder(0, (0.0, 1.0), 2.0)))


def test_union_of_declared_regions_is_flattened() -> None:
    s = parse(HEAD + "region D = A | B\nregion E = D | C\nspec E\n")
    assert s.region("E") == ir.Union_((A, B, C))
    assert [name for name, _ in s.regions] == ["A", "B", "C", "D", "E"]


# ---- formulas and precedence ---------------------------------------------------------------


@pytest.mark.parametrize("text, expected", [
    ("true", ir.TrueF()),
    ("false", ir.FalseF()),
    ("A", a),
    ("!A", ir.Not(a)),
    ("not A", ir.Not(a)),
    ("A & B", ir.And((a, b))),
    ("A and B and C", ir.And((a, b, c))),
    ("A | B", ir.Or((a, b))),
    ("A or B | C", ir.Or((a, b, c))),
    ("A -> B", ir.Implies(a, b)),
    ("A implies B", ir.Implies(a, b)),
    ("A <-> B", ir.Iff(a, b)),
    ("A iff B", ir.Iff(a, b)),
    ("F[0,5] A", ir.Eventually(I05, a)),
    ("eventually[0,5] A", ir.Eventually(I05, a)),
    ("G[0,5] A", ir.Always(I05, a)),
    ("always[0,5] A", ir.Always(I05, a)),
    ("A U[0,1] B", ir.Until(I01, a, b)),
    ("A until[0,1] B", ir.Until(I01, a, b)),
    ("F[2*0.5, 10/2] A", ir.Eventually(ir.Interval(1.0, 5.0), a)),
    ("((A))", a),
])
def test_operators(text: str, expected: ir.Formula) -> None:
    assert formula(text) == expected


@pytest.mark.parametrize("text, expected", [
    # unary binds tightest
    ("F[0,5] A & B", ir.And((ir.Eventually(I05, a), b))),
    ("!A & B", ir.And((ir.Not(a), b))),
    ("!A U[0,1] B", ir.Until(I01, ir.Not(a), b)),
    ("F[0,1] G[0,5] A", ir.Eventually(I01, ir.Always(I05, a))),
    ("!!A", ir.Not(ir.Not(a))),
    # until binds tighter than and
    ("A U[0,1] B & C", ir.And((ir.Until(I01, a, b), c))),
    ("A & B U[0,1] C", ir.And((a, ir.Until(I01, b, c)))),
    # and tighter than or, or tighter than implies, implies tighter than iff
    ("A | B & C", ir.Or((a, ir.And((b, c))))),
    ("A & B | C", ir.Or((ir.And((a, b)), c))),
    ("A | B -> C", ir.Implies(ir.Or((a, b)), c)),
    ("A -> B <-> C", ir.Iff(ir.Implies(a, b), c)),
    ("A <-> B -> C", ir.Iff(a, ir.Implies(b, c))),
    # implies is right-associative
    ("A -> B -> C", ir.Implies(a, ir.Implies(b, c))),
    ("(A -> B) -> C", ir.Implies(ir.Implies(a, b), c)),
    # parentheses group
    ("A & (B | C)", ir.And((a, ir.Or((b, c))))),
    ("(A & B) & C", ir.And((ir.And((a, b)), c))),
    ("F[0,5] (A & B)", ir.Eventually(I05, ir.And((a, b)))),
    ("(A U[0,1] B) U[0,5] C", ir.Until(I05, ir.Until(I01, a, b), c)),
    ("A -> (F[0,1] B & G[0,5] !C)", ir.Implies(a, ir.And((ir.Eventually(I01, b), ir.Always(I05, ir.Not(c)))))),
])
def test_precedence(text: str, expected: ir.Formula) -> None:
    assert formula(text) == expected


# ---- predicates ---------------------------------------------------------------------------


@pytest.mark.parametrize("text, weights, offset", [
    ("x >= 1", ((0, 1.0),), -1.0),
    ("x > 1", ((0, 1.0),), -1.0),
    ("x <= 3", ((0, -1.0),), 3.0),
    ("x < 3", ((0, -1.0),), 3.0),
    ("x - 2*y >= 1", ((0, 1.0), (1, -2.0)), -1.0),
    ("2*x >= y/2 + 3", ((0, 2.0), (1, -0.5)), -3.0),
    ("-x + 4 >= x*3", ((0, -4.0),), 4.0),
    ("y*-1 <= pi", ((1, 1.0),), math.pi),
    ("sqrt(4)*x >= 0", ((0, 2.0),), 0.0),
])
def test_linear(text: str, weights: tuple, offset: float) -> None:
    assert formula(text) == ir.Linear(weights, offset)


def test_linear_with_constants() -> None:
    s = parse("signal x, y\nconst k = 2\nhorizon 1\nspec k*x - y >= k + 1\n")
    assert s.formula == ir.Linear(((0, 2.0), (1, -1.0)), -3.0)


AG = "agents a1, a2 : x, y\nhorizon 1\nregion R = ball([0, 0], 1)\n"


def agent_formula(text: str) -> ir.Formula:
    """The formula of ``spec text`` over two planar agents and region R."""
    return parse(AG + f"spec {text}\n").formula


def test_agent_in_region() -> None:
    R = ir.Ball((0.0, 0.0), 1.0)
    assert agent_formula("a2 in R") == ir.InRegion("R", R, "a2")
    inline = agent_formula("a1 in box([1, 2], 0.5)")
    assert inline == ir.InRegion("box([1, 2], [0.5, 0.5])", ir.Box((1.0, 2.0), (0.5, 0.5)), "a1")


def test_relative_distance_bearing() -> None:
    assert agent_formula("rel(a2, a1) in box([-2, 0], 0.25)") == \
        ir.Relative("a2", "a1", ir.Box((-2.0, 0.0), (0.25, 0.25)))
    assert agent_formula("rel(a1, a2) in R") == ir.Relative("a1", "a2", ir.Ball((0.0, 0.0), 1.0))
    near = ir.Relative("a1", "a2", ir.Ball((0.0, 0.0), 0.2))
    assert agent_formula("dist(a1, a2) <= 0.2") == near
    assert agent_formula("dist(a1, a2) < 0.2") == near
    assert agent_formula("dist(a1, a2) >= 0.2") == ir.Not(near)
    assert agent_formula("dist(a1, a2) > 0.1 + 0.1") == ir.Not(ir.Relative("a1", "a2", ir.Ball((0.0, 0.0), 0.1 + 0.1)))
    assert agent_formula("bearing(a2, a1) in [3*pi/4 - 0.1, 3*pi/4 + 0.1]") == \
        ir.Bearing("a2", "a1", 3 * math.pi / 4 - 0.1, 3 * math.pi / 4 + 0.1)


def test_agent_components_in_linear() -> None:
    assert agent_formula("a2.x - a1.x >= 1") == ir.Linear(((0, -1.0), (2, 1.0)), -1.0)


# ---- positions, equality, files -----------------------------------------------------------


def test_positions_recorded_but_not_compared() -> None:
    f = parse("signal x\nhorizon 9\nregion A = ball([0], 1)\nspec\n  F[0,1]  A &\n   !A\n").formula
    assert isinstance(f, ir.And)
    assert f.args[0].pos == ir.Pos(5, 3) and f.args[0].arg.pos == ir.Pos(5, 11)
    assert f.args[1].pos == ir.Pos(6, 4)
    assert f == ir.And((ir.Eventually(I01, ir.InRegion("A", ir.Ball((0.0,), 1.0))),
                        ir.Not(ir.InRegion("A", ir.Ball((0.0,), 1.0)))))


def test_horizon_may_exceed_the_formula() -> None:
    s = parse("signal x\nhorizon 50\nspec F[0,10] x >= 0\n")
    assert s.horizon == 50.0 and ir.formula_horizon(s.formula) == 10.0


def test_formula_horizon_and_bounds() -> None:
    f = formula("G[0,20] (A -> F[5,10] B) & C U[1,3] F[0,2] A")
    assert ir.formula_horizon(f) == 30.0
    assert ir.interval_bounds(f) == {0.0, 1.0, 2.0, 3.0, 5.0, 10.0, 20.0}


@pytest.mark.parametrize("path", sorted(SPECS.glob("*.stl")), ids=lambda p: p.stem)
def test_spec_files_parse_and_round_trip(path: Path) -> None:
    spec = parse_file(path)
    assert spec.horizon >= ir.formula_horizon(spec.formula)
    assert parse(format_spec(spec)) == spec


def test_case_spec_files_exist() -> None:
    ids = {p.stem for p in SPECS.glob("*.stl")}
    assert ids >= {"omnibot", "quadrotor", "franka", "formation",
                   "stlcg-1", "stlcg-2", "stlfrag-1", "stlfrag-2"}


def test_quadrotor_spec_structure() -> None:
    s = parse_file(SPECS / "quadrotor.stl")
    f = s.formula
    assert isinstance(f, ir.Implies) and f.lhs == ir.InRegion("S", ir.Ball((1.0, 1.0, 1.0), 0.5))
    assert isinstance(f.rhs, ir.And) and len(f.rhs.args) == 3
    assert len(ir.shapes_of(s.region("O"))) == 4


def test_doc_examples_parse() -> None:
    doc = (SPECS.parent / "docs" / "spec-language.md").read_text()
    blocks = [b.split("```", 1)[0] for b in doc.split("```\n")[1::2]]
    complete = [b for b in blocks if b.lstrip().startswith(("signal", "agents", "#"))
                and b.count("spec ") == 1 and "..." not in b]
    assert len(complete) >= 3
    for block in complete:
        parse(block, "<doc>")
    # the documented examples are the spec files
    by_text = {format_spec(parse(b)) for b in complete}
    for case in ("quadrotor", "omnibot", "franka"):
        assert format_spec(parse_file(SPECS / f"{case}.stl")) in by_text


def test_the_built_parser_is_cached_privately_and_refused_otherwise(tmp_path, monkeypatch) -> None:  # noqa: ANN001
    """The LALR tables are saved once and loaded by later processes, only from a private file."""
    import os

    from lark import Lark

    from pinstt.stl import parser_cache
    from pinstt.stl.parser import GRAMMAR, LARK_OPTIONS

    grammar = tmp_path / "stl.lark"
    grammar.write_text(GRAMMAR.read_text())
    loads: list[str] = []
    real_load = Lark.load
    monkeypatch.setattr(parser_cache.Lark, "load",
                        classmethod(lambda cls, f: (loads.append(f.name), real_load(f))[1]))
    built = parser_cache.load_or_build(grammar, LARK_OPTIONS)
    cached = parser_cache.cache_file(grammar, grammar.read_text(), LARK_OPTIONS)
    assert cached.is_file() and not loads and not list(cached.parent.glob(".*.tmp"))
    again = parser_cache.load_or_build(grammar, LARK_OPTIONS)
    assert loads == [str(cached)]
    text = (Path(__file__).parents[1] / "specs" / "quadrotor.stl").read_text()
    assert again.parse(text) == built.parse(text)
    os.chmod(cached, 0o666)  # anyone may write it: never unpickled
    parser_cache.load_or_build(grammar, LARK_OPTIONS)
    assert loads == [str(cached)]
    os.chmod(cached, 0o600)
    cached.write_bytes(b"not a parser")  # damaged: built again, silently
    assert parser_cache.load_or_build(grammar, LARK_OPTIONS).parse(text) == built.parse(text)
    grammar.write_text(grammar.read_text() + "\n// changed\n")  # a new grammar: a new file
    assert parser_cache.cache_file(grammar, grammar.read_text(), LARK_OPTIONS) != cached
