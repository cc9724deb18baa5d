"""Region roles come from the formula's polarity, never from the region's name."""

from __future__ import annotations

from pinstt.sim.regions import region_primitives, role_name
from pinstt.stl.parser import parse
from pinstt.stl.roles import region_roles

HEAD = """signal x, y
horizon 20
region Goal = ball([0, 0], 1)
region Green = ball([3, 3], 1)
region Start = ball([5, 5], 1)
region Obs = ball([-3, -3], 1)
"""


def roles(formula: str) -> dict[str, str]:
    return region_roles(parse(HEAD + f"spec {formula}\n"))


def test_a_negated_region_is_avoided_whatever_its_name():
    got = roles("G[0,10] !Goal & F[0,10] Obs & G[0,10] !Green")
    assert got["Goal"] == "avoid" and got["Green"] == "avoid" and got["Obs"] == "target"


def test_the_left_of_an_implication_is_the_start_at_t0_and_a_condition_inside_time():
    got = roles("Start -> (F[0,10] Goal & G[0,10] (Green -> F[0,5] Obs))")
    assert got == {"Goal": "target", "Green": "condition", "Start": "start", "Obs": "target"}


def test_double_negation_and_until_keep_the_polarity():
    got = roles("!(!(F[0,10] Goal)) & (!Obs U[0,10] Green)")
    assert got == {"Goal": "target", "Green": "target", "Start": "unused", "Obs": "avoid"}


def test_a_region_that_must_hold_at_t0_is_the_start():
    assert roles("Start & F[0,10] Goal")["Start"] == "start"


def test_primitives_carry_the_role_and_its_colour():
    spec = parse(HEAD + "spec G[0,10] !Goal & F[0,10] Obs\n")
    prims = {p["name"]: p for p in region_primitives(dict(spec.regions), region_roles(spec))}
    assert prims["Goal"]["role"] == "avoid" and prims["Obs"]["role"] == "target"
    assert prims["Goal"]["color"] != prims["Obs"]["color"]
    assert role_name({"role": "obstacle"}) == "avoid"  # a log written before roles
