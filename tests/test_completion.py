"""`pinstt completion SHELL` prints a completion script that knows every sub-command, and
bash completes with it."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from pinstt.commands.cli import COMMANDS, main


@pytest.mark.parametrize("shell", ["bash", "zsh"])
def test_the_script_names_every_sub_command(shell, capsys):
    assert main(["completion", shell]) == 0
    script = capsys.readouterr().out
    for name in COMMANDS:
        assert name in script, name
    assert "--require-tracking" in script  # a sub-command's own option, not only its name


def test_an_unknown_shell_is_refused_with_the_choices(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["completion", "tcsh"])
    assert stop.value.code == 2
    assert "choose from 'bash', 'zsh'" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("bash") is None, reason="no bash on this machine")
def test_bash_completes_a_sub_command_and_its_options_and_paths(tmp_path):
    script = subprocess.run([sys.executable, "-m", "pinstt.commands.cli", "completion", "bash"],
                            check=True, capture_output=True, text=True).stdout
    (tmp_path / "pinstt.bash").write_text(script)
    (tmp_path / "door.yaml").write_text("")

    def complete(*words: str) -> list[str]:
        line = " ".join(("pinstt",) + words)
        probe = (f"source pinstt.bash; COMP_WORDS=(pinstt {' '.join(words)}); "
                 f"COMP_CWORD={len(words)}; COMP_LINE='{line}'; COMP_POINT={len(line)}; "
                 "_shtab_pinstt; printf '%s\\n' \"${COMPREPLY[@]}\"")
        out = subprocess.run(["bash", "-c", probe], cwd=tmp_path, check=True,
                             capture_output=True, text=True).stdout
        return out.split()

    assert complete("sim") == ["simulate"]
    assert complete("simulate", "--sc") == ["--scenario"]
    assert "door.yaml" in complete("design", "--case", "do")
