"""Nothing from a config value, wildcard or param reaches the workflow's shell unquoted."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pinstt.errors import ConfigError
from pinstt.pipeline.workflow_args import train_arguments

ROOT = Path(__file__).resolve().parents[1]
RULES = sorted((ROOT / "workflow" / "rules").glob("*.smk")) + [ROOT / "workflow" / "Snakefile"]


def shell_strings(path: Path) -> list[str]:
    """The string lines of every ``shell:`` directive in a Snakemake file."""
    out, inside = [], False
    for line in path.read_text().splitlines():
        stripped = line.strip()
        if stripped.startswith("shell:"):
            inside = True
            continue
        if inside and stripped.startswith('"'):
            out.append(stripped)
        else:
            inside = False
    return out


def test_every_placeholder_in_a_shell_command_is_quoted() -> None:
    shells = [s for path in RULES for s in shell_strings(path)]
    assert len(shells) >= 10  # every rule's command was found
    unquoted = [s for s in shells for field in re.findall(r"\{([^{}]*)\}", s)
                if not field.endswith(":q")]
    assert unquoted == []


@pytest.mark.parametrize("text, args", [
    ("", []), ("--quiet", ["--quiet"]), ("--seed 3 --quiet", ["--seed", "3", "--quiet"]),
    ("--seed=12", ["--seed", "12"]), (None, []),
])
def test_train_args_allowed(text: str | None, args: list[str]) -> None:
    assert train_arguments(text) == args


@pytest.mark.parametrize("text, words", [
    ("--log /etc/passwd", "'--log' is not allowed"),
    ("-o elsewhere.npz", "not allowed"),
    ("--quiet; rm -rf ~", "not allowed"),
    ("--seed", "non-negative integer"),
    ("--seed $(id)", "non-negative integer"),
    ("--quiet=1", "takes no value"),
    ("'--quiet", "No closing quotation"),
    (["--quiet"], "must be a string"),
])
def test_train_args_refused(text: object, words: str) -> None:
    with pytest.raises(ConfigError, match=re.escape(words)):
        train_arguments(text)
