"""Start-up: a stage imports only what it uses (issue 11, item 5).

Each stage runs in a fresh interpreter (a subprocess), which then reports the heavy modules it
loaded: verify, export, simulate and inspect read the torch-free tube.npz and never import
torch; verify does not import onnx either.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from _pipeline import built_case
from pinstt.commands.cli import main

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
CASE = "stlfrag-2"
HEAVY = ("torch", "onnx", "onnxruntime", "matplotlib", "highspy", "scipy")

#: run ``pinstt ARGV`` in this fresh interpreter, then print the exit code and heavy modules
PROBE = """
import json, sys
from pinstt.commands.cli import main
code = main(sys.argv[1:])
print(json.dumps({"code": code, "loaded": sorted(m for m in %r if m in sys.modules)}))
""" % (HEAVY,)


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """specs/ and every artifact of stlfrag-2, made in this process."""
    with built_case(tmp_path_factory.mktemp("startup"), CASE) as root:
        yield root


def loaded(root: Path, argv: list[str]) -> list[str]:
    """The heavy modules a fresh ``pinstt ARGV`` process imported (it must succeed)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, "-c", PROBE, *argv], cwd=root, env=env,
                         capture_output=True, text=True, timeout=300)
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert report["code"] == 0, run.stdout + run.stderr
    return report["loaded"]


def test_verify_imports_neither_torch_nor_onnx(built: Path) -> None:
    got = loaded(built, ["verify", "--case", f"specs/{CASE}.yaml", "--tube",
                         f"artifacts/{CASE}/tube.npz", "-o", "out/certificate.json"])
    assert not {"torch", "onnx", "onnxruntime", "scipy"} & set(got), got


def test_export_does_not_import_torch(built: Path) -> None:
    a = f"artifacts/{CASE}"
    got = loaded(built, ["export", "--case", f"specs/{CASE}.yaml", "--tube", f"{a}/tube.npz", "--certificate",
                         f"{a}/certificate.json", "-o", "out/verified.onnx"])
    assert "torch" not in got and "onnx" in got, got  # it does build the ONNX graph


def test_simulate_does_not_import_torch(built: Path) -> None:
    got = loaded(built, ["simulate", "--case", f"specs/{CASE}.yaml", "--tube",
                         f"artifacts/{CASE}/verified.onnx", "-o", "out/sim/nominal.mcap"])
    assert "torch" not in got and "onnxruntime" in got, got


def test_inspect_of_a_tube_imports_nothing_heavy(built: Path) -> None:
    assert loaded(built, ["inspect", f"artifacts/{CASE}/tube.npz"]) == []


def test_the_probe_sees_torch_where_it_is_used(built: Path) -> None:
    """The probe itself works: training does import torch."""
    got = loaded(built, ["train", "--case", f"specs/{CASE}.yaml", "--collocation",
                         f"artifacts/{CASE}/collocation.npz", "-o", "out/tube.npz", "--quiet"])
    assert "torch" in got


def test_verify_and_simulate_rollouts_report_progress_in_a_log(built: Path, capsys) -> None:  # noqa: ANN001
    """Plain progress lines on a non-terminal stderr: checks of verify, steps of the rollouts."""
    import re

    a = f"artifacts/{CASE}"
    assert main(["verify", "--case", f"specs/{CASE}.yaml", "--tube", f"{a}/tube.npz",
                 "-o", "out/c.json"]) == 0
    assert re.search(r"^verify: \d+ checks, [\d.]+ s; (tube|tracking) \w+ (ok|FAILED)$",
                     capsys.readouterr().err, re.M)
    assert main(["simulate", "--case", f"specs/{CASE}.yaml", "--tube", f"{a}/verified.onnx",
                 "-o", "out/sim/n.mcap", "--rollouts", "3"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"^simulate 3 rollouts: (\d+)/\1 steps \(100 %\)", err, re.M), err
    assert main(["simulate", "--case", f"specs/{CASE}.yaml", "--tube", f"{a}/verified.onnx",
                 "-o", "out/sim/q.mcap", "--rollouts", "3", "--quiet"]) == 0
    assert "steps (" not in capsys.readouterr().err


#: run ``pinstt ARGV`` with the extras' packages made unimportable, print the exit code
BLOCKED_PROBE = """
import json, sys
for name in %r:
    sys.modules[name] = None  # import name now fails as if it were not installed
from pinstt.commands.cli import main
try:
    code = main(sys.argv[1:])
except SystemExit as exc:  # argparse refusing the arguments
    code = exc.code
print(json.dumps({"code": code}))
"""
EXTRAS_BLOCKED = ("torch", "matplotlib", "snakemake", "highspy", "scipy", "pinocchio")


def blocked(root: Path, argv: list[str]) -> tuple[int, str]:
    """Exit code and stderr of ``pinstt ARGV`` in a fresh process without the extras."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, "-c", BLOCKED_PROBE % (EXTRAS_BLOCKED,), *argv],
                         cwd=root, env=env, capture_output=True, text=True, timeout=300)
    return json.loads(run.stdout.strip().splitlines()[-1])["code"], run.stderr


def test_the_core_install_runs_every_torch_free_stage(built: Path) -> None:
    """check, robustness, design, sample, verify, export, simulate and inspect need no extra."""
    a, case = f"artifacts/{CASE}", f"specs/{CASE}.yaml"
    (built / "run.csv").write_text("t,x,y\n" + "".join(f"{k * 0.5},{-1 + 0.01 * k},-1\n"
                                                      for k in range(61)))
    for argv in (["check", f"specs/{CASE}.stl"],
                 ["robustness", f"specs/{CASE}.stl", "run.csv"],
                 ["design", "--case", case],
                 ["sample", "--case", case, "-o", "core/collocation.npz"],
                 ["verify", "--case", case, "--tube", f"{a}/tube.npz", "-o", "core/cert.json"],
                 ["export", "--case", case, "--tube", f"{a}/tube.npz", "--certificate",
                  f"{a}/certificate.json", "-o", "core/verified.onnx"],
                 ["simulate", "--case", case, "--tube", f"{a}/verified.onnx",
                  "-o", "core/sim/nominal.mcap"],
                 ["inspect", f"{a}/verified.onnx"]):
        code, err = blocked(built, argv)
        assert code == 0, (argv, err)


def test_a_stage_without_its_extra_names_the_extra_to_install(built: Path) -> None:
    code, err = blocked(built, ["train", "--case", f"specs/{CASE}.yaml", "--collocation",
                                f"artifacts/{CASE}/collocation.npz", "-o", "out/tube.npz"])
    assert code == 2 and "pip install 'pinstt[train]'" in err and "Traceback" not in err, err
    code, err = blocked(built, ["plot", f"artifacts/{CASE}/verified.onnx"])
    assert code == 2 and "pip install 'pinstt[plot]'" in err and "Traceback" not in err, err


def test_the_library_evaluates_a_verified_tube_with_the_controller_without_extras(
        built: Path) -> None:
    """A robot's process: TubeModel and the controller, with torch & co. unimportable."""
    code = """
import sys
for name in %r:
    sys.modules[name] = None
import numpy as np
import pinstt
case = pinstt.load_case("specs/%s.yaml")
tube = pinstt.TubeModel("artifacts/%s/verified.onnx", case="specs/%s.yaml")
c, r, dc, dr = tube.evaluate(np.array([0.0]))
x0 = np.asarray(case.system["initial_state"], dtype=float)[None, :]
out = pinstt.controller_for_case(case)(
    pinstt.TubeSample(t=0.0, c=c[0], r=float(r[0]), dc=dc[0], dr=float(dr[0])),
    pinstt.Measurement(x=x0, v=np.zeros_like(x0)))
assert tube.certified and np.all(np.isfinite(out.u))
print("ok")
""" % (EXTRAS_BLOCKED, CASE, CASE, CASE)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, "-c", code], cwd=built, env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.stdout.strip() == "ok", run.stderr
