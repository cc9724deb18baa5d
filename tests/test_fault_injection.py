"""Every stage interrupted at every step of every write leaves its previous outputs or its
complete new ones, never a mix and never a temporary file; the message says which.

The interrupts are real signals (SIGINT, SIGTERM) sent to this process at each step the
writers mark (pinstt.files.outputs.FAULT_HOOK: a temporary file created, written, renamed), a full
disk (ENOSPC) as each file is written, and failed renames (EIO) at each rename; the stage runs
in-process, so each case is deterministic.
"""

from __future__ import annotations

import errno
import os
import shutil
import signal
from collections.abc import Callable
from pathlib import Path

import pytest

from pinstt.commands.cli import main
from pinstt.files import outputs
from pinstt.files.artifacts import sha256_file
from pinstt.sim.mcap_log import read_metadata

ROOT = Path(__file__).resolve().parents[1]
CASE = "stlfrag-2"  # 2-D, fast to train
MARK = b"\0previous run"

#: each stage: its arguments (in the built folder) and the outputs it writes
STAGES: dict[str, tuple[list[str], list[str]]] = {
    "sample": (["sample", "--case", f"{CASE}.yaml", "-o", "a/c.npz"], ["a/c.npz", "a/c.mcap"]),
    "plan": (["plan", "--case", f"{CASE}.yaml", "-o", "a/plan.npz", "--quiet"],
             ["a/plan.npz", "a/plan.mcap"]),
    "train": (["train", "--case", f"{CASE}.yaml", "--collocation", "a/c.npz", "-o", "a/tube.npz",
               "--quiet"], ["a/tube.npz", "a/tube.train.mcap"]),
    "verify": (["verify", "--case", f"{CASE}.yaml", "--tube", "a/tube.npz", "-o", "a/cert.json",
                "--quiet"], ["a/cert.json", "a/cert.mcap"]),
    "export": (["export", "--case", f"{CASE}.yaml", "--tube", "a/tube.npz", "--certificate",
                "a/cert.json", "-o", "a/v.onnx"], ["a/v.onnx", "a/v.mcap"]),
    "simulate": (["simulate", "--case", f"{CASE}.yaml", "--tube", "a/v.onnx", "--rollouts", "1",
                  "--quiet", "-o", "a/sim/n.mcap"], ["a/sim/n.mcap", "a/sim/n.json"]),
    "plot": (["plot", "a/sim/n.mcap"], [f"a/sim/n_figures/n_{k}.png"
                                        for k in ("spacetime", "topdown", "signals")]),
    "derive": (["derive", "--case", f"{CASE}.yaml", "--set", "tube.L_c=0.6", "-o", "d/x.yaml"],
               ["d/x.yaml", "d/x.stl"]),
}


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every stage's outputs of one case, made once (the 'previous run')."""
    root = tmp_path_factory.mktemp("faults")
    for ext in ("stl", "yaml"):
        shutil.copy(ROOT / "specs" / f"{CASE}.{ext}", root)
    old = os.getcwd()
    os.chdir(root)
    try:
        for argv, _ in STAGES.values():
            assert main(argv) == 0, argv
    finally:
        os.chdir(old)
    return root


def _previous(built: Path, work: Path, outputs: list[str]) -> dict[str, bytes]:
    """A copy of the built folder whose outputs of this stage are marked as the previous run's."""
    shutil.copytree(built, work)
    before = {}
    for name in outputs:
        data = (work / name).read_bytes() + MARK
        (work / name).write_bytes(data)
        before[name] = data
    return before


def _run(work: Path, argv: list[str], hook: Callable[[str, Path], None] | None) -> int:
    """The stage in ``work`` with the fault hook set."""
    old = os.getcwd()
    os.chdir(work)
    outputs.FAULT_HOOK = hook
    try:
        return main(argv)
    finally:
        outputs.FAULT_HOOK = None
        os.chdir(old)


def _temps(work: Path) -> list[str]:
    """pinstt temporary files anywhere in ``work``."""
    return sorted(str(p.relative_to(work)) for p in work.rglob(".*.pinstt-*"))


def _state(work: Path, outputs: list[str], before: dict[str, bytes]) -> str:
    """'previous' (every output as before), 'new' (every output rewritten, consistent) or a
    description of the mix."""
    same = [n for n in outputs if (work / n).is_file() and (work / n).read_bytes() == before[n]]
    if len(same) == len(outputs):
        return "previous"
    if same:
        return f"mixed: {same} previous, the others not"
    for name in outputs:  # a log records the sha256 of the artifact it came with
        if name.endswith(".mcap"):
            for entry in (read_metadata(work / name).get("inputs") or {}).values():
                if entry["path"] in outputs:
                    assert entry["sha256"] == sha256_file(work / entry["path"]), name
    return "new"


def _events(built: Path, tmp_path: Path, argv: list[str], outputs: list[str]) -> list[str]:
    """The write steps of one undisturbed run (and a check that it lands the new state)."""
    work = tmp_path / "dry"
    before = _previous(built, work, outputs)
    seen: list[str] = []
    assert _run(work, argv, lambda event, path: seen.append(event)) == 0
    assert _state(work, outputs, before) == "new" and not _temps(work)
    assert {"created", "written", "rename", "renamed"} <= set(seen), seen
    return seen


def _interrupt_at(index: int, action: Callable[[], None]) -> Callable[[str, Path], None]:
    """A hook doing ``action`` at write step ``index``."""
    count = [0]

    def hook(event: str, path: Path) -> None:
        count[0] += 1
        if count[0] == index + 1:
            action()
    return hook


def _check_stage(stage: str, built: Path, tmp_path: Path,
                 capsys: pytest.CaptureFixture[str]) -> None:
    argv, outputs = STAGES[stage]
    events = _events(built, tmp_path, argv, outputs)
    capsys.readouterr()
    for i, event in enumerate(events):
        sig = (signal.SIGINT, signal.SIGTERM)[i % 2]
        work = tmp_path / f"signal-{i}"
        before = _previous(built, work, outputs)
        code = _run(work, argv, _interrupt_at(i, lambda s=sig: os.kill(os.getpid(), s)))
        err = capsys.readouterr().err
        where = f"{stage}: {sig.name} at step {i} ({event})"
        assert code == (130 if sig == signal.SIGINT else 143), (where, err)
        assert "Traceback" not in err, where
        assert not _temps(work), (where, _temps(work))
        state = _state(work, outputs, before)
        assert state in ("previous", "new"), (where, state)
        said = "already been written, complete" if state == "new" else "no artifact was written"
        assert said in err, (where, state, err)
        # a signal while the outputs are renamed is held until all of them are in place
        assert state == ("new" if event == "renamed" or (event == "rename" and i > events.index(
            "rename")) else state), where
    for i, event in enumerate(events):
        if event != "written":
            continue
        work = tmp_path / f"full-{i}"
        before = _previous(built, work, outputs)

        def full() -> None:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        code = _run(work, argv, _interrupt_at(i, full))
        err = capsys.readouterr().err
        where = f"{stage}: disk full at step {i}"
        assert code == 2 and "disk full" in err and "nothing was written" in err, (where, err)
        assert "Traceback" not in err, where
        assert _state(work, outputs, before) == "previous", where
        assert not _temps(work), (where, _temps(work))
    for i, event in enumerate(events):
        if event != "rename":
            continue
        work = tmp_path / f"rename-{i}"
        before = _previous(built, work, outputs)

        def fail() -> None:
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        code = _run(work, argv, _interrupt_at(i, fail))
        err = capsys.readouterr().err
        where = f"{stage}: a failed rename at step {i}"
        assert code == 2 and "nothing was written" in err and "Traceback" not in err, (where, err)
        assert _state(work, outputs, before) == "previous", where
        assert not _temps(work), (where, _temps(work))


def test_sample_interrupted_at_every_write(built: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    _check_stage("sample", built, tmp_path, capsys)


@pytest.mark.slow
@pytest.mark.parametrize("stage", [s for s in STAGES if s != "sample"])
def test_every_stage_interrupted_at_every_write(stage: str, built: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    _check_stage(stage, built, tmp_path, capsys)


def test_interrupted_first_run_leaves_no_folder(built: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """Without a previous run, an interrupt leaves nothing: no file, no empty folder."""
    argv = ["sample", "--case", f"{CASE}.yaml", "-o", "new/deep/c.npz"]
    shutil.copytree(built, tmp_path / "w")
    for i in range(4):
        work = tmp_path / f"w{i}"
        shutil.copytree(tmp_path / "w", work)
        code = _run(work, argv, _interrupt_at(i, lambda: os.kill(os.getpid(), signal.SIGINT)))
        assert code == 130
        assert not (work / "new").exists() or (work / "new/deep/c.npz").is_file()
        assert not _temps(work)
    capsys.readouterr()


def test_stale_temps_of_a_killed_run_are_removed(built: Path, tmp_path: Path) -> None:
    """A SIGKILLed run's temporary files go at the next run of the stage: only pinstt's own
    pattern, only when the owner is gone (a live owner's file stays)."""
    work = tmp_path / "w"
    shutil.copytree(built, work)
    dead = _dead_pid()
    left = work / "a" / f".c.npz.pinstt-{dead}-abcd1234.tmp"
    left.write_bytes(b"half")
    live = work / "a" / f".c.npz.pinstt-{os.getppid()}-abcd1234.tmp"
    live.write_bytes(b"running")
    other = work / "a" / ".c.npz.mine.tmp"
    other.write_bytes(b"not pinstt's")
    assert _run(work, STAGES["sample"][0], None) == 0
    assert not left.exists() and live.exists() and other.exists()


def _dead_pid() -> int:
    """The pid of a process that has ended."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid
