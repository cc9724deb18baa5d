"""Progress: a tqdm bar on a terminal, plain periodic lines in a log, nothing with --quiet."""

from __future__ import annotations

import io
import subprocess
import sys

import pytest

from pinstt.commands.cli import main
from pinstt.util.progress import Progress


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def test_plain_lines_in_a_log_with_count_share_and_eta() -> None:
    log = io.StringIO()
    with Progress(4, "train", unit="epoch", stream=log, every=0.0) as bar:
        bar.update(1, "loss 1")
        bar.set(2)
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("train: 1/4 epochs (25 %), ") and "ETA" in lines[0]
    assert lines[0].endswith("; loss 1")
    assert lines[-1].startswith("train: 2/4 epochs (50 %)")  # the last line, at close
    assert "\r" not in log.getvalue() and "\x1b" not in log.getvalue()


def test_a_log_does_not_import_tqdm() -> None:
    code = ("import io, sys\nfrom pinstt.util.progress import Progress\n"
            "with Progress(3, 'x', stream=io.StringIO(), every=0.0) as bar:\n    bar.update()\n"
            "print('tqdm' in sys.modules)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.stdout.strip() == "False", run.stderr


def test_plain_lines_are_periodic() -> None:
    log = io.StringIO()
    with Progress(1000, "simulate", unit="step", stream=log, every=3600.0) as bar:
        for _ in range(1000):
            bar.update()
    lines = log.getvalue().splitlines()  # the first step, then only the last
    assert len(lines) == 2 and lines[0].startswith("simulate: 1/1000 steps (0 %)")
    assert lines[1].startswith("simulate: 1000/1000 steps (100 %)")


def test_unknown_total_has_no_eta() -> None:
    log = io.StringIO()
    with Progress(None, "verify", unit="check", stream=log, every=0.0) as bar:
        bar.update(1, "tube speed ok")
    assert log.getvalue().splitlines()[0].startswith("verify: 1 check, ")
    assert "ETA" not in log.getvalue()


def test_counts_are_in_the_right_number() -> None:
    log = io.StringIO()
    with Progress(None, "verify", unit="check", stream=log, every=0.0) as bar:
        bar.update(1)
        bar.update(1)
    assert log.getvalue().splitlines()[1].startswith("verify: 2 checks, ")
    assert Progress(1, "x", unit="rollout", enabled=False).line().startswith("x: 0/1 rollout (")


def test_finishing_early_ends_full_and_prints_the_last_line_once() -> None:
    log = io.StringIO()
    with Progress(400, "train", unit="epoch", stream=log, every=0.0) as bar:
        for epoch in range(1, 58):
            bar.set(epoch, "loss 0")
        bar.finish()
    lines = log.getvalue().splitlines()
    assert lines[-1].startswith("train: 57/57 epochs (100 %)")
    assert len(lines) == len(set(lines))


def test_disabled_prints_nothing() -> None:
    out = Terminal()
    with Progress(10, "train", stream=out, enabled=False) as bar:
        bar.update(5)
    assert out.getvalue() == ""


def test_a_terminal_gets_a_tqdm_bar() -> None:
    out = Terminal()
    with Progress(10, "train", unit="epoch", stream=out) as bar:
        bar.update(10, "loss 0")
    text = out.getvalue()
    assert "10/10" in text and "epoch" in text and "loss 0" in text and "\r" in text


@pytest.mark.slow
def test_train_reports_plain_progress_and_quiet_silences_it(case_copy, tmp_path, capsys) -> None:
    yml = case_copy("stlfrag-2")
    coll = tmp_path / "c.npz"
    assert main(["sample", "--case", str(yml), "-o", str(coll)]) == 0
    capsys.readouterr()
    assert main(["train", "--case", str(yml), "--collocation", str(coll), "-o",
                 str(tmp_path / "t.npz")]) == 0
    err = capsys.readouterr().err
    assert "train: " in err and " epochs (" in err and "\r" not in err
    assert main(["train", "--case", str(yml), "--collocation", str(coll), "-o",
                 str(tmp_path / "t2.npz"), "--quiet"]) == 0
    assert "epochs (" not in capsys.readouterr().err
