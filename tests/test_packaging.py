"""A non-editable install (a wheel) ships the grammar and runs `pinstt check` and a stage."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tracked_copy(dest: Path) -> Path:
    """The checkout's tracked files (links kept as links) copied to ``dest``: a clean build tree."""
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True)
    for name in files.stdout.decode().split("\0"):
        if not name:
            continue
        src, dst = ROOT / name, dest / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_symlink():
            os.symlink(os.readlink(src), dst)
        elif src.exists():
            shutil.copy2(src, dst)
    return dest


@pytest.mark.slow
def test_wheel_ships_grammar_and_runs_outside_the_checkout(tmp_path: Path) -> None:
    src = _tracked_copy(tmp_path / "src")
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "--no-index", "-q", "-w", str(wheels), str(src)], check=True,
                   capture_output=True)
    (wheel,) = wheels.glob("pinstt-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        grammar = zf.read("pinstt/stl/stl.lark")
    assert grammar == (ROOT / "grammar" / "stl.lark").read_bytes()

    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig;print(sysconfig.get_path('purelib'))"],
                               check=True, capture_output=True, text=True).stdout.strip())
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
                    "--no-index", "-q", str(wheel)], check=True, capture_output=True)
    # the dependencies (torch, lark, ...) come from this interpreter's site-packages, added
    # after the wheel's own: a path line in a .pth, so this checkout's editable hook stays off
    (site / "pinstt_test_deps.pth").write_text(sysconfig.get_path("purelib") + "\n")

    work = tmp_path / "elsewhere"
    (work / "specs").mkdir(parents=True)
    for name in ("quadrotor.stl", "quadrotor.yaml"):
        shutil.copy(ROOT / "specs" / name, work / "specs" / name)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    pinstt = str(env_dir / "bin" / "pinstt")
    where = subprocess.run([str(py), "-c", "import pinstt;print(pinstt.__file__)"], cwd=work,
                           env=env, check=True, capture_output=True, text=True).stdout.strip()
    assert Path(where).is_relative_to(env_dir), where
    check = subprocess.run([pinstt, "check", "specs/quadrotor.stl"], cwd=work, env=env,
                           capture_output=True, text=True)
    assert check.returncode == 0, check.stderr
    assert "specs/quadrotor.stl: ok" in check.stdout
    sample = subprocess.run([pinstt, "sample", "--case", "specs/quadrotor.yaml", "-o",
                             "out/collocation.npz"], cwd=work, env=env, capture_output=True,
                            text=True)
    assert sample.returncode == 0, sample.stderr
    assert (work / "out" / "collocation.npz").stat().st_size > 0
