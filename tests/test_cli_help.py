"""The command line helps a user: suggestions for typos, examples and exit codes, every
argument explained."""

from __future__ import annotations

import argparse

import pytest

from pinstt.commands.cli import COMMANDS, _command_parser, build_parser, main


def test_a_mistyped_command_gets_a_suggestion_and_exit_2(capsys):
    assert main(["trian"]) == 2
    err = capsys.readouterr().err
    assert "unknown command 'trian'; did you mean 'train'?" in err and "Traceback" not in err


def test_a_command_nothing_like_any_gets_the_list(capsys):
    assert main(["xyzzy"]) == 2
    err = capsys.readouterr().err
    assert "did you mean" not in err and "commands: check, design" in err


def test_the_top_level_help_has_examples_and_exit_codes():
    text = build_parser().format_help()
    assert "examples:" in text and "pinstt check specs/" in text
    assert "exit codes:" in text
    for code in ("0", "2", "3", "4", "5", "6", "7", "130"):
        assert f"\n  {code} " in text


@pytest.mark.parametrize("name", list(COMMANDS))
def test_every_argument_of_every_command_is_explained(name):
    parser, _ = _command_parser(name)
    for action in parser._actions:
        if not isinstance(action, argparse._HelpAction):
            assert action.help, f"pinstt {name} {action.option_strings or action.dest}"
