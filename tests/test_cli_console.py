"""The installed `pinstt` script (pinstt.commands.cli.console): a stage that loaded torch ends with
os._exit, so its printed output and exit code must still come out whole."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest


def _script() -> str:
    """The console script installed beside this Python (the one Snakemake's rules run)."""
    script = Path(sys.executable).parent / "pinstt"
    if not script.exists():
        pytest.skip(f"no pinstt script beside {sys.executable} (pip install -e . makes it)")
    return str(script)


def test_the_installed_script_is_console() -> None:
    """The `pinstt` entry point is :func:`pinstt.commands.cli.console` (the fast exit), not main."""
    from importlib.metadata import entry_points

    found = [e.value for e in entry_points(group="console_scripts") if e.name == "pinstt"]
    assert found == ["pinstt.commands.cli:console"]


@pytest.mark.parametrize("command", ["train", "verify"])
def test_exit_code_and_message_survive_the_fast_exit(tmp_path, command):
    """A bad --case is reported on stderr with exit 2 by the torch stage (train, which ends by
    os._exit) exactly as by a torch-free one (verify, which exits normally)."""
    missing = tmp_path / "nowhere.yaml"
    args = {"train": ["--collocation", str(tmp_path / "c.npz")],
            "verify": ["--tube", str(tmp_path / "t.npz")]}
    proc = subprocess.run([_script(), command, "--case", str(missing), *args[command],
                           "-o", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert f"pinstt {command}:" in proc.stderr and "nowhere.yaml" in proc.stderr


def _fake_console(body: str, **run: object) -> subprocess.CompletedProcess:
    """Run :func:`pinstt.commands.cli.console` with torch loaded and ``main`` replaced by a
    function of ``body`` (indented lines), its output buffered as usual (PYTHONUNBUFFERED
    dropped)."""
    code = ("import sys, torch\n"
            "import pinstt.commands.cli as cli\n"
            f"def fake_main():\n{body}"
            "cli.main = fake_main\n"
            "cli.console()\n"
            "print('not reached')\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    return subprocess.run([sys.executable, "-c", code], text=True, timeout=120, env=env, **run)


def test_a_torch_stage_flushes_what_it_printed(tmp_path):
    """Output still in the buffers when the command returns (no newline, a pipe) reaches the
    pipe (Snakemake's `| tee log`), and the command's exit code is the process's."""
    proc = _fake_console("    print('out', end='')\n"
                         "    print('err', end='', file=sys.stderr)\n"
                         "    return 3\n", capture_output=True)
    assert (proc.returncode, proc.stdout, proc.stderr) == (3, "out", "err")


def test_a_failed_last_write_is_not_a_success(tmp_path):
    """If the output cannot be flushed at the end (a full disk), the process does not exit 0:
    120, as Python's own exit reports it."""
    with open("/dev/full", "w") as full:
        proc = _fake_console("    print('out', end='')\n"
                             "    return 0\n", stdout=full, stderr=subprocess.PIPE)
    assert proc.returncode == 120, proc.stderr
