"""The generated C controller, compiled with the system C compiler and loaded with ctypes.

Every shipped case: its controller (from its settings) on a network of its architecture; the
compiled tube lies within the proven float32 bound of the float64 network, and the compiled
input matches the Python controller's within the bound that tube error allows, on random
states and on the states of a closed loop run with the compiled controller.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pinstt.case.robots import robot
from pinstt.ccode import mathlib
from pinstt.ccode.agreement import input_difference_bound
from pinstt.ccode.build import NATIVE_FLAGS, CompiledController, compile_shared, find_compiler
from pinstt.ccode.export import agreement_ratio, case_controller, load_compiled, random_states
from pinstt.ccode.law import ARM_TASK_DIMS
from pinstt.ccode.loop import CompiledLoop
from pinstt.ccode.source import check_sources, read_provenance, write_sources
from pinstt.ccode.source import is_arm as compiled_is_arm
from pinstt.certify.bounds import evaluate
from pinstt.certify.export import check_deployed
from pinstt.certify.float32 import FUNC_ACCURACY, float32_error_bound
from pinstt.certify.params import NetParams
from pinstt.certify.psi import make_psi
from pinstt.control.controller import Funnel, TwoStageController
from pinstt.control.loop import Measurement, TubeSample
from pinstt.errors import ArtifactError, CertificateError
from pinstt.pipeline.preflight import load_case_and_spec
from pinstt.sim.closed_loop import simulate

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"


def _c_law_covers(name: str) -> bool:
    """Whether the generated C law covers the case: a point mass, or an arm with a 2-D or 3-D
    task space (another task dimension is refused, tests/test_two_link.py)."""
    case, spec = load_case_and_spec(SPECS / f"{name}.yaml")
    return robot(case.system["model"]).point_mass or spec.layout.dim in ARM_TASK_DIMS


SHIPPED = sorted(p.stem for p in SPECS.glob("*.yaml") if _c_law_covers(p.stem))
PROVENANCE = {"pinstt_version": "test", "case": "test"}

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler (cc)")


def case_net(name: str, seed: int = 0) -> NetParams:
    """A network of the case's architecture, start and scale, with random weights whose tube
    moves (the head scaled up from training's small start)."""
    import torch

    from pinstt.tube.train import build_network

    case, spec = load_case_and_spec(SPECS / f"{name}.yaml")
    torch.manual_seed(seed)
    net = build_network(spec, case).double()
    with torch.no_grad():
        net.head.weight.mul_(30.0)
    return net.params()


def compile_for(net: NetParams, controller, folder: Path,
                flags: tuple[str, ...] = ()) -> CompiledController:
    """Write, compile (with ``flags`` after the default ones) and load the controller of
    ``net`` in ``folder``."""
    write_sources(folder, net, controller, {**PROVENANCE, "float32_error_bound": "1e-3"})
    if not flags:
        return load_compiled(folder, folder, controller, net.dim)
    lib = compile_shared(folder, folder, flags)
    return CompiledController(lib, arm=compiled_is_arm(controller), m=net.dim,
                              p=int(controller.taubar.shape[0]))


def _native_ok() -> bool:
    """Whether the C compiler builds for this CPU (-march=native)."""
    done = subprocess.run([*find_compiler(), "-march=native", "-x", "c", "-E", "-"], input="",
                          capture_output=True, text=True)
    return done.returncode == 0


#: the other builds a user may make: the fast one for the host CPU (vectors, FMA contraction),
#: and the plain-C blocks a compiler without GNU vector extensions gets
OTHER_BUILDS = {"native-fma": NATIVE_FLAGS, "plain-c": ("-DPINSTT_PLAIN_C",)}


_BUILT: dict[str, tuple] = {}


@pytest.fixture
def shipped(tmp_path_factory):  # noqa: ANN201 - returns a factory
    """(net, plant, controller, compiled, float32 bound) of a shipped case, built once."""

    def get(name: str) -> tuple:
        if name not in _BUILT:
            case, spec = load_case_and_spec(SPECS / f"{name}.yaml")
            net = case_net(name)
            plant, controller = case_controller(case, spec)
            compiled = compile_for(net, controller, tmp_path_factory.mktemp(name))
            _BUILT[name] = (net, plant, controller, compiled, float32_error_bound(net, 256),
                            case)
        return _BUILT[name]

    return get


@pytest.mark.parametrize("name", SHIPPED)
def test_compiled_tube_within_the_proven_float32_bound(shipped, name: str) -> None:
    net, _, _, compiled, bound, _ = shipped(name)
    times = np.concatenate([np.linspace(0.0, net.t_final, 1201),
                            np.random.default_rng(1).uniform(0.0, net.t_final, 300)])
    observed, _ = check_deployed(net, [times], bound, lambda t: list(compiled.tube_many(t)),
                                 "compiled tube", "C tube outside the bound")
    assert 0.0 < observed <= bound.worst  # a float32 evaluation, and within the bound


@pytest.mark.parametrize("name", SHIPPED)
def test_compiled_law_matches_python_on_random_states(shipped, name: str) -> None:
    net, plant, controller, compiled, bound, _ = shipped(name)
    assert agreement_ratio(compiled, controller, plant, net, bound.worst, count=150, seed=3) <= 1.0
    # on the same tube values the two laws are one formula: equal to double rounding
    for t, _, meas in random_states(controller, plant, net, 50, seed=4):
        c, r, dc, dr = compiled.tube(t)
        ref = controller(TubeSample(t, c, r, dc, dr), meas)
        state = ((meas.x[0], meas.extra["q"][0], meas.extra["dq"][0], meas.extra["jacobian"][0])
                 if compiled.arm else (meas.x[0], meas.v[0]))
        status, got = compiled.law(t, c, r, dc, dr, *state)
        assert status == 0
        np.testing.assert_allclose(got[0], ref.u[0], rtol=0, atol=1e-10 * controller.taubar.max())
        np.testing.assert_allclose(got[-1], ref.gamma, rtol=1e-12)


@pytest.mark.parametrize("name", SHIPPED)
def test_compiled_closed_loop_matches_python_at_every_step(shipped, name: str) -> None:
    net, plant, controller, compiled, bound, case = shipped(name)
    dt = float(case.simulation["dt"])
    steps = 40 if compiled.arm else 300
    loop = CompiledLoop(compiled, bound.worst).wrap(controller)
    result = simulate(lambda t: evaluate(net, t), plant, loop, steps * dt, dt, rollouts=2,
                      time_single=False)
    report = loop.report()
    assert report["steps"] == steps + 1 and report["within_bound"], report
    assert report["max_abs_u_difference"] > 0.0  # the float32 tubes do differ
    assert np.all(np.abs(result.u) <= controller.taubar * (1 + 1e-12))


@pytest.mark.parametrize("build", sorted(OTHER_BUILDS))
@pytest.mark.parametrize("name", SHIPPED)
def test_every_build_within_the_proven_bound(shipped, tmp_path: Path, name: str,
                                             build: str) -> None:
    """The fast native build (FMA contraction) and the plain-C one: the same proven bound."""
    if build == "native-fma" and not _native_ok():
        pytest.skip("the C compiler cannot build for this CPU (-march=native)")
    net, plant, controller, _, bound, _ = shipped(name)
    compiled = compile_for(net, controller, tmp_path, OTHER_BUILDS[build])
    times = np.concatenate([np.linspace(0.0, net.t_final, 601),
                            np.random.default_rng(2).uniform(0.0, net.t_final, 200)])
    observed, _ = check_deployed(net, [times], bound, lambda t: list(compiled.tube_many(t)),
                                 "compiled tube", "C tube outside the bound")
    assert 0.0 < observed <= bound.worst
    assert agreement_ratio(compiled, controller, plant, net, bound.worst, count=60, seed=5) <= 1.0


def _net_odd(seed: int = 3) -> NetParams:
    """A 4-axis tanh network whose widths are no whole vectors (21, 37: padded outputs, a
    block of five vectors split 4 + 1, the head's inputs not a multiple of its split)."""
    rng = np.random.default_rng(seed)
    hidden = ((rng.normal(size=(21, 1)), rng.normal(size=21) * 0.3),
              (rng.normal(size=(37, 21)) / 4, rng.normal(size=37) * 0.3))
    return NetParams(4, 9.0, "tanh", hidden, rng.normal(size=(5, 37)) * 0.2,
                     rng.normal(size=5) * 0.1, np.zeros(4), np.ones(4), 0.2, 0.5)


@pytest.mark.parametrize("build", ["default", *sorted(OTHER_BUILDS)])
def test_widths_that_are_no_whole_vectors(tmp_path: Path, build: str) -> None:
    if build == "native-fma" and not _native_ok():
        pytest.skip("the C compiler cannot build for this CPU (-march=native)")
    controller = _point_mass("feedforward", {"kind": "tanh_cubic", "gain": 5}, 2, "shared", 1.0)
    net = _net_odd()
    compiled = compile_for(net, controller, tmp_path, OTHER_BUILDS.get(build, ()))
    bound = float32_error_bound(net, 256)
    observed, _ = check_deployed(net, [np.linspace(0, 9, 401)], bound,
                                 lambda t: list(compiled.tube_many(t)), "compiled tube",
                                 "outside the bound")
    assert 0.0 < observed <= bound.worst
    assert agreement_ratio(compiled, controller, _Plant(), net, bound.worst, count=80) <= 1.0


def _point_mass(law: str, psi: dict, groups: int, agent_radius: str, mu) -> TwoStageController:
    """A controller for a 4-axis signal (groups agents) with the given law and Psi."""
    funnel = Funnel(np.array([0.5, 0.4, 0.6, 0.45]), np.array([0.1, 0.2, 0.1, 0.3]),
                    np.broadcast_to(np.asarray(mu, dtype=float), (4,)).copy())
    return TwoStageController(make_psi(psi), 0.8, np.array([2.0, 1.5, 2.5, 1.0]), funnel,
                              groups=groups, agent_radius=agent_radius, law=law, kappa=1.7)


def _net4(seed: int = 2) -> NetParams:
    """A random 4-axis, 2 x 24 silu network (width not a multiple of the C code's lanes)."""
    rng = np.random.default_rng(seed)
    hidden = ((rng.normal(size=(24, 1)), rng.normal(size=24) * 0.3),
              (rng.normal(size=(24, 24)) / 5, rng.normal(size=24) * 0.3))
    return NetParams(4, 12.0, "silu", hidden, rng.normal(size=(5, 24)) * 0.2,
                     rng.normal(size=5) * 0.1, np.zeros(4), np.ones(4), 0.2, 0.5)


class _Plant:
    velocity_limit = np.full(4, 1.0)


@pytest.mark.parametrize("law", ["feedforward", "paper"])
@pytest.mark.parametrize("psi", [{"kind": "tanh_cubic", "gain": 5}, {"kind": "tanh", "gain": 2},
                                 {"kind": "saturated_linear", "gain": 3},
                                 {"kind": "tanh_cubic", "gain": 0.3}])
@pytest.mark.parametrize("groups, agent_radius, mu", [(1, "shared", 2.0),
                                                      (2, "shared", [1.0, 2.0, 0.5, 0.0]),
                                                      (2, "joint_inner", 0.7)])
def test_every_law_psi_and_agent_layout(tmp_path: Path, law, psi, groups, agent_radius,
                                        mu) -> None:
    controller = _point_mass(law, psi, groups, agent_radius, mu)
    net = _net4()
    compiled = compile_for(net, controller, tmp_path)
    bound = float32_error_bound(net, 256)
    check_deployed(net, [np.linspace(0, 12, 301)], bound, lambda t: list(compiled.tube_many(t)),
                   "compiled tube", "outside the bound")
    assert agreement_ratio(compiled, controller, _Plant(), net, bound.worst, count=120) <= 1.0


def test_state_on_the_centre_and_outside_the_horizon(tmp_path: Path) -> None:
    controller = _point_mass("paper", {"kind": "tanh_cubic", "gain": 5}, 2, "shared", 1.0)
    net = _net4()
    compiled = compile_for(net, controller, tmp_path)
    c, r, dc, dr = compiled.tube(3.0)
    status, got = compiled.control_ex(3.0, c, np.zeros(4))  # x on the centre: v_r = 0
    assert status == 0 and np.all(got[1] == 0.0)
    meas = Measurement(c[None], np.zeros((1, 4)))
    ref = controller(TubeSample(3.0, c, r, dc, dr), meas)
    np.testing.assert_allclose(got[0], ref.u[0], atol=1e-12)
    assert compiled.control_ex(-0.1, c, np.zeros(4))[0] == 1
    assert compiled.control_ex(12.5, c, np.zeros(4))[0] == 1


def test_non_finite_state_gives_zero_input(tmp_path: Path) -> None:
    controller = _point_mass("feedforward", {"kind": "tanh", "gain": 2}, 1, "shared", 1.0)
    compiled = compile_for(_net4(), controller, tmp_path)
    for x, v, t in ((np.array([np.nan, 0, 0, 0]), np.zeros(4), 1.0),
                    (np.zeros(4), np.array([0, np.inf, 0, 0]), 1.0),
                    (np.zeros(4), np.zeros(4), math.nan)):
        status, got = compiled.control_ex(t, x, v)
        assert status == 2 and np.all(got[0] == 0.0)
    u = np.full(8, 7.0)
    x = np.array([0, 0, 0, 0, np.nan, 0, 0, 0], dtype=float)
    status = compiled.lib.pinstt_control_many(1.0, 2, x, np.zeros(8), u)
    assert status == 2 and np.all(u[4:] == 0.0) and np.all(np.isfinite(u[:4]))


def test_input_difference_bound_is_not_vacuous(tmp_path: Path) -> None:
    """A tube error much larger than the proven one shows up as a difference over the bound."""
    controller = _point_mass("feedforward", {"kind": "tanh_cubic", "gain": 5}, 1, "shared", 1.0)
    net = _net4()
    compiled = compile_for(net, controller, tmp_path)
    t, sample, meas = random_states(controller, _Plant(), net, 1, seed=5)[0]
    shifted = TubeSample(t, sample.c + 0.02, sample.r, sample.dc, sample.dr)
    ref = controller(shifted, meas)
    limit = input_difference_bound(controller, shifted, compiled.tube(t), meas, ref, 1e-6)
    diff = np.abs(compiled.control_ex(t, meas.x[0], meas.v[0])[1][0] - ref.u[0])
    assert np.max(diff / limit[0]) > 1.0


def test_edited_controller_is_refused(tmp_path: Path) -> None:
    controller = _point_mass("feedforward", {"kind": "tanh_cubic", "gain": 5}, 1, "shared", 1.0)
    net = _net4()
    write_sources(tmp_path, net, controller, {**PROVENANCE, "float32_error_bound": "1e-3"})
    assert check_sources(tmp_path, net, controller)[0]["case"] == "test"
    source = tmp_path / "controller.c"
    text = source.read_text()
    first = text.index("pinstt_b0[24] PINSTT_ALIGN = {") + len("pinstt_b0[24] PINSTT_ALIGN = {\n    ")
    literal = text[first:text.index("f,", first)]
    source.write_text(text[:first] + repr(float.fromhex(literal) * 1.001) + text[first + len(literal):])
    with pytest.raises(CertificateError, match="not the controller pinstt generates"):
        check_sources(tmp_path, net, controller)
    source.write_text(text)
    other = _point_mass("feedforward", {"kind": "tanh_cubic", "gain": 4}, 1, "shared", 1.0)
    with pytest.raises(CertificateError):
        check_sources(tmp_path, net, other)  # another case's law
    (tmp_path / "controller.h").write_text("/* nothing */\n")
    with pytest.raises(ArtifactError, match="PINSTT_PROVENANCE"):
        read_provenance(tmp_path)


@pytest.mark.parametrize("name", ["franka", "formation"])
def test_shipped_code_compiles_warning_free_in_every_build(shipped, tmp_path: Path,
                                                         name: str) -> None:
    net, _, controller, _, _, _ = shipped(name)
    write_sources(tmp_path, net, controller, {**PROVENANCE, "float32_error_bound": "1e-3"})
    builds = [("-O2",), ("-O2", "-DPINSTT_PLAIN_C")] + ([NATIVE_FLAGS] if _native_ok() else [])
    for flags in builds:
        done = subprocess.run([*find_compiler(), "-std=c99", "-pedantic", "-Wall", "-Wextra",
                               "-Werror", *flags, "-c", str(tmp_path / "controller.c"), "-o",
                               str(tmp_path / "controller.o")], capture_output=True, text=True)
        assert done.returncode == 0, (flags, done.stderr[-3000:])


def test_generated_code_compiles_warning_free_as_c99_and_cxx(tmp_path: Path) -> None:
    controller = _point_mass("paper", {"kind": "saturated_linear", "gain": 3}, 2, "joint_inner",
                             [1.0, 2.0, 0.5, 0.0])
    write_sources(tmp_path, _net4(), controller, {**PROVENANCE, "float32_error_bound": "1e-3"})
    cc = find_compiler()
    done = subprocess.run([*cc, "-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2",
                           "-ffp-contract=off", "-c", str(tmp_path / "controller.c"), "-o",
                           str(tmp_path / "controller.o")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    cxx = shutil.which("c++")
    if cxx:  # the header from C++ (a ros2_control plugin, say)
        (tmp_path / "use.cpp").write_text('#include "controller.h"\nint main() { double x[PINSTT_M]'
                                          ' = {0}, v[PINSTT_M] = {0}, u[PINSTT_P];\n return '
                                          'pinstt_control(0.5, x, v, u); }\n')
        done = subprocess.run([cxx, "-std=c++17", "-Wall", "-Wextra", "-Werror", "-I",
                               str(tmp_path), str(tmp_path / "use.cpp"),
                               str(tmp_path / "controller.o"), "-o", str(tmp_path / "use"),
                               "-lm"], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert subprocess.run([str(tmp_path / "use")]).returncode == 0
    with pytest.raises(ArtifactError, match="does not compile"):
        (tmp_path / "controller.c").write_text("int broken(\n")
        compile_shared(tmp_path, tmp_path)


def test_fast_math_build_is_refused(tmp_path: Path) -> None:
    controller = _point_mass("feedforward", {"kind": "tanh", "gain": 2}, 1, "shared", 1.0)
    write_sources(tmp_path, _net4(), controller, {**PROVENANCE, "float32_error_bound": "1e-3"})
    with pytest.raises(ArtifactError, match="ffast-math"):
        compile_shared(tmp_path, tmp_path, ("-ffast-math",))


MATH_HARNESS = """
#include <math.h>
#include <stdint.h>
#include <string.h>
%s
void run(int n, const double *x, double *e, double *t, double *s, double *l, double *ea,
         double *sa)
{
    int i;
    for (i = 0; i < n; ++i) {
        e[i] = pinstt_m_exp(x[i]);
        t[i] = pinstt_m_tanh(x[i]);
        s[i] = pinstt_m_sigmoid(x[i]);
        l[i] = pinstt_m_log12(1.0 + fabs(x[i]) / 120.0);
        ea[i] = pinstt_m_exp_act(x[i]);
        sa[i] = pinstt_m_sigmoid_act(x[i]);
    }
}
"""


@pytest.mark.parametrize("flags", [("-O2", "-ffp-contract=off"), NATIVE_FLAGS])
def test_math_routines_within_their_stated_accuracy(tmp_path: Path, flags) -> None:
    import ctypes

    if "-march=native" in flags and not _native_ok():
        pytest.skip("the C compiler cannot build for this CPU (-march=native)")
    (tmp_path / "m.c").write_text(MATH_HARNESS % mathlib.C_SOURCE)
    subprocess.run([*find_compiler(), "-std=c99", *flags, "-fPIC", "-shared",
                    str(tmp_path / "m.c"), "-o", str(tmp_path / "m.so"), "-lm"], check=True)
    lib = ctypes.CDLL(str(tmp_path / "m.so"))
    vec = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
    lib.run.argtypes = [ctypes.c_int, vec, vec, vec, vec, vec, vec, vec]
    rng = np.random.default_rng(0)
    x = np.concatenate([np.linspace(-100, 100, 400_001), rng.uniform(-1e-3, 1e-3, 20_000),
                        rng.normal(scale=3.0, size=100_000), [0.0, -0.0, 1e-300, -1e-300]])
    e, t, s, lg, ea, sa = (np.empty_like(x) for _ in range(6))
    lib.run(x.size, x, e, t, s, lg, ea, sa)
    a = 1.0 + np.abs(x) / 120.0
    # numpy's float64 routines are within a few ulp (1e-16): far below the 1e-13 checked here
    assert np.max(np.abs(e / np.exp(x) - 1.0)) <= mathlib.EXP_REL
    assert np.max(np.abs(t - np.tanh(x))) <= mathlib.TANH_ABS
    assert np.max(np.abs(s - 1.0 / (1.0 + np.exp(-x)))) <= mathlib.SIGMOID_ABS
    assert np.max(np.abs(lg[a > 1.0] / np.log(a[a > 1.0]) - 1.0)) <= mathlib.LOG_REL
    assert np.max(np.abs(ea / np.exp(x) - 1.0)) <= mathlib.ACT_EXP_REL
    assert np.max(np.abs(sa - 1.0 / (1.0 + np.exp(-x)))) <= mathlib.SIGMOID_ACT_ABS
    assert np.max(np.abs(ea / np.exp(x) - 1.0)) > 1e-13  # the shorter polynomial is in use
    for name, (abs_c, rel_c) in mathlib.C_FUNC_ACCURACY.items():  # within what the bound assumes
        abs_o, rel_o = FUNC_ACCURACY[name]
        assert abs_c <= abs_o + 1e-12 * mathlib.U and rel_c <= rel_o


TANH32_HARNESS = """
#include <stdint.h>
#include <string.h>
%s
void run(long n, const float *x, float *y)
{
    long i;
    for (i = 0; i < n; ++i) y[i] = pinstt_m_tanh32(x[i]);
}
"""


def _float32_range(lo: float, hi: float) -> np.ndarray:
    """Every float32 in [lo, hi] (0 <= lo <= hi)."""
    a, b = np.array([lo, hi], dtype=np.float32).view(np.uint32)
    return np.arange(a, b + 1, dtype=np.uint32).view(np.float32)


@pytest.mark.parametrize("flags", [("-O2", "-ffp-contract=off"), NATIVE_FLAGS])
def test_float32_tanh_within_its_proven_accuracy(tmp_path: Path, flags) -> None:
    """Every float32 of the ranges where the routine is hardest (k's boundaries, the clamp,
    tiny and subnormal inputs) and a spread over all of them, both signs: within the proven
    ABS + REL |tanh|, which the tube's bound assumes (FUNC_ACCURACY)."""
    import ctypes

    from pinstt.ccode.tanh32 import C_SOURCE, tanh32_accuracy

    if "-march=native" in flags and not _native_ok():
        pytest.skip("the C compiler cannot build for this CPU (-march=native)")
    (tmp_path / "t.c").write_text(TANH32_HARNESS % C_SOURCE)
    subprocess.run([*find_compiler(), "-std=c99", *flags, "-fPIC", "-shared",
                    str(tmp_path / "t.c"), "-o", str(tmp_path / "t.so")], check=True)
    lib = ctypes.CDLL(str(tmp_path / "t.so"))
    vec = np.ctypeslib.ndpointer(dtype=np.float32, flags="C_CONTIGUOUS")
    lib.run.argtypes = [ctypes.c_long, vec, vec]
    rng = np.random.default_rng(0)
    x = np.concatenate([_float32_range(0.17, 0.1767), _float32_range(0.5, 0.53),
                        _float32_range(8.99, 9.01), _float32_range(0.0, 1e-38)[::97],
                        _float32_range(2.0 ** -14, 2.0 ** -12),
                        rng.uniform(0, 12, 1_000_000).astype(np.float32),
                        (2.0 ** rng.uniform(-130, 7, 300_000)).astype(np.float32),
                        np.array([0.0, 1e30, 3e38, np.finfo(np.float32).max], np.float32)])
    x = np.concatenate([x, -x])
    y = np.empty_like(x)
    lib.run(x.size, x, y)
    exact = np.tanh(x.astype(np.float64))  # float64: ~1e-16, far below the float32 units
    abs_p, rel_p = tanh32_accuracy()
    assert np.all(np.abs(y - exact) <= abs_p + rel_p * np.abs(exact) + 1e-15 * np.abs(exact))
    assert np.all(np.signbit(y) == np.signbit(x))
    assert abs_p <= FUNC_ACCURACY["tanh"][0] and rel_p <= FUNC_ACCURACY["tanh"][1]
    worst = np.max((np.abs(y - exact) - abs_p) / (np.abs(exact) + 1e-300))
    assert worst > 0.2 * rel_p  # the proof is not loose beyond a few units


@pytest.mark.slow
def test_cli_export_and_simulate_with_the_compiled_controller(tmp_path: Path) -> None:
    """The quadrotor through the CLI: export --controller, then every scenario's closed loop
    with the compiled controller stays in its tube and matches Python within the bound."""
    from _pipeline import built_case

    from pinstt.commands.cli import main

    with built_case(tmp_path, "quadrotor") as root:
        a = "artifacts/quadrotor"
        assert main(["export", "--case", "specs/quadrotor.yaml", "--tube", f"{a}/tube.npz",
                     "--certificate", f"{a}/certificate.json", "--controller",
                     f"{a}/controller"]) == 0
        record = read_provenance(root / a / "controller")
        onnx_meta = json.loads(json.dumps(record))
        assert onnx_meta["kind"] == "controller" and float(onnx_meta["float32_error_bound"]) > 0
        case, _ = load_case_and_spec(Path("specs/quadrotor.yaml"))
        for scenario in case.scenarios:
            out = f"{a}/sim/c-{scenario}.mcap"
            assert main(["simulate", "--case", "specs/quadrotor.yaml", "--tube",
                         f"{a}/verified.onnx", "--scenario", scenario, "--controller", "c",
                         "-o", out, "--quiet"]) == 0
            summary = json.loads(Path(out).with_suffix(".json").read_text())["summary"]
            assert summary["tube"]["exits"] == 0, scenario
            assert summary["compiled_controller"]["within_bound"], scenario
            assert summary["compiled_controller"]["steps"] == summary["steps"] + 1
        source = root / a / "controller" / "controller.c"
        source.write_text(source.read_text().replace("0x", "0X", 1))
        assert main(["simulate", "--case", "specs/quadrotor.yaml", "--tube",
                     f"{a}/verified.onnx", "--controller", "c", "-o", f"{a}/sim/x.mcap"]) != 0


def _doc_blocks(fence: str) -> list[str]:
    """The code blocks of docs/controller-on-robot.md fenced with ```<fence>."""
    text = (ROOT / "docs" / "controller-on-robot.md").read_text()
    parts = text.split(f"```{fence}\n")[1:]
    return [p.split("```", 1)[0] for p in parts]


def test_the_docs_c_main_and_cxx_loop_compile_and_run(tmp_path: Path) -> None:
    controller = _point_mass("feedforward", {"kind": "tanh_cubic", "gain": 5}, 1, "shared", 1.0)
    net = _net4()
    write_sources(tmp_path, net, controller, {**PROVENANCE, "float32_error_bound": "1e-3"})
    cc = find_compiler()
    subprocess.run([*cc, "-std=c99", "-O2", "-ffp-contract=off", "-c",
                    str(tmp_path / "controller.c"), "-o", str(tmp_path / "controller.o")],
                   check=True)
    (c_main,) = _doc_blocks("c")
    (tmp_path / "main.c").write_text(c_main)
    subprocess.run([*cc, "-std=c99", "-Wall", "-Werror", "-I", str(tmp_path),
                    str(tmp_path / "main.c"), str(tmp_path / "controller.o"), "-o",
                    str(tmp_path / "main"), "-lm"], check=True)
    run = subprocess.run([str(tmp_path / "main")], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.startswith("status 0"), run.stdout
    cxx = shutil.which("c++")
    if cxx is None:
        pytest.skip("no C++ compiler for the C++ example")
    (loop,) = _doc_blocks("cpp")
    (tmp_path / "loop.cpp").write_text(loop)
    subprocess.run([cxx, "-std=c++17", "-Wall", "-Werror", "-I", str(tmp_path),
                    str(tmp_path / "loop.cpp"), str(tmp_path / "controller.o"), "-o",
                    str(tmp_path / "loop"), "-lm"], check=True)
    assert subprocess.run([str(tmp_path / "loop")], timeout=30).returncode == 0


@pytest.mark.parametrize("name", ["franka", "formation"])
def test_many_robots_in_one_call_equal_one_call_each(shipped, name: str) -> None:
    net, plant, controller, compiled, _, _ = shipped(name)
    states = random_states(controller, plant, net, 3, seed=7)
    t = states[0][0]
    single = []
    for _, _, meas in states:
        if compiled.arm:
            ex = meas.extra
            single.append(compiled.control_ex(t, meas.x[0], ex["q"][0], ex["dq"][0],
                                              ex["jacobian"][0])[1][0])
        else:
            single.append(compiled.control_ex(t, meas.x[0], meas.v[0])[1][0])
    x = np.concatenate([m.x[0] for _, _, m in states])
    out = np.zeros(3 * compiled.p)
    if compiled.arm:
        q, dq, jac = (np.concatenate([m.extra[k][0].reshape(-1) for _, _, m in states])
                      for k in ("q", "dq", "jacobian"))
        status = compiled.lib.pinstt_control_many(t, 3, x, q, dq, jac, out)
    else:
        v = np.concatenate([m.v[0] for _, _, m in states])
        status = compiled.lib.pinstt_control_many(t, 3, x, v, out)
    assert status == 0
    np.testing.assert_array_equal(out.reshape(3, -1), np.array(single))
