"""Outputs that cannot hurt: devices, folders, inputs and each other refused before the work;
free space reserved first; a stage's outputs land together (pinstt.files.outputs.OutputSet)."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest
import yaml
from test_fault_injection import built  # noqa: F401  (the module fixture: every stage's outputs)

from pinstt.commands.cli import main
from pinstt.errors import OutputError
from pinstt.files import outputs
from pinstt.files.artifacts import write_json
from pinstt.files.outputs import OutputSet, atomic_path
from pinstt.sim.mcap_log import McapLog

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def case(tmp_path: Path) -> Path:
    """A copy of a shipped case in tmp_path."""
    for ext in ("stl", "yaml"):
        shutil.copy(ROOT / "specs" / f"stlfrag-2.{ext}", tmp_path)
    return tmp_path / "stlfrag-2.yaml"


def test_a_device_is_never_replaced(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="character device, not a regular file"):
        OutputSet({"log": Path("/dev/null")})
    assert Path("/dev/null").is_char_device()


def test_a_fifo_or_folder_is_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "out.npz"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="named pipe"):
        OutputSet({"artifact": fifo})
    with pytest.raises(OutputError, match="is a folder"):
        OutputSet({"artifact": tmp_path})
    link = tmp_path / "link.npz"
    link.symlink_to("/dev/null")
    with pytest.raises(OutputError, match="device"):
        OutputSet({"artifact": link})


def test_an_input_is_never_an_output(tmp_path: Path) -> None:
    source = tmp_path / "tube.npz"
    source.write_bytes(b"trained")
    hard = tmp_path / "hard.npz"
    os.link(source, hard)
    soft = tmp_path / "soft.npz"
    soft.symlink_to(source)
    for path in (source, hard, soft, tmp_path / "sub" / ".." / "tube.npz"):
        with pytest.raises(OutputError, match="this run's tube input"):
            OutputSet({"certificate": path}, inputs={"tube": source})
    assert source.read_bytes() == b"trained"


def test_two_outputs_of_one_run_are_refused(tmp_path: Path) -> None:
    with pytest.raises(OutputError, match="both the certificate and the log"):
        OutputSet({"certificate": tmp_path / "c.mcap", "log": tmp_path / "c.mcap"})


def test_full_disk_is_found_before_the_work(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def full(fd: int, offset: int, length: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(os, "posix_fallocate", full)
    with pytest.raises(OutputError, match="disk full"):
        OutputSet({"tube": tmp_path / "tube.npz"}, need={"tube": 1 << 20})
    assert list(tmp_path.iterdir()) == []


def test_full_disk_stops_train_before_training(case: Path, monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    out = case.parent / "a"
    assert main(["sample", "--case", str(case), "-o", str(out / "c.npz")]) == 0
    import pinstt.commands.train

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("training started on a full disk")
    monkeypatch.setattr(pinstt.commands.train, "train", never)
    monkeypatch.setattr(os, "posix_fallocate", lambda fd, offset, length: (_ for _ in ()).throw(
        OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))))
    code = main(["train", "--case", str(case), "--collocation", str(out / "c.npz"),
                 "-o", str(out / "tube.npz"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "disk full" in err and str(out / "tube.npz") in err
    assert not (out / "tube.npz").exists()


@pytest.mark.parametrize("argv, words", [
    (["sample", "--case", "{case}", "-o", "{case}"], "case settings input"),
    (["sample", "--case", "{case}", "-o", "{dir}/stlfrag-2.stl"], "spec input"),
    (["sample", "--case", "{case}", "-o", "{dir}/c.mcap"], "both the collocation and the log"),
    (["sample", "--case", "{case}", "-o", "/dev/null"], "character device"),
    (["sample", "--case", "{case}", "-o", "{dir}/c.npz", "--log", "/dev/null"], "character device"),
    (["derive", "--case", "{case}", "-o", "{case}"], "base settings input"),
])
def test_stages_refuse_outputs_that_would_hurt(argv: list[str], words: str, case: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    before = {p.name: p.read_bytes() for p in case.parent.iterdir()}
    code = main([a.format(case=case, dir=case.parent) for a in argv])
    err = capsys.readouterr().err
    assert code == 2 and words in err and "nothing was written" in err, err
    assert {p.name: p.read_bytes() for p in case.parent.iterdir()} == before
    assert Path("/dev/null").is_char_device()


def test_outputs_land_together_or_not_at_all(tmp_path: Path) -> None:
    art, log = tmp_path / "x.json", tmp_path / "x.mcap"
    write_json(art, {"old": True})
    with pytest.raises(KeyboardInterrupt):
        with OutputSet({"artifact": art, "log": log}):
            write_json(art, {"new": True})
            raise KeyboardInterrupt  # before the log
    assert art.read_text() == '{\n  "old": true\n}\n' and not log.exists()
    with OutputSet({"artifact": art, "log": log}):
        write_json(art, {"new": True})
        assert art.read_text() == '{\n  "old": true\n}\n'  # not yet: lands with the log
        with McapLog(log, metadata={"inputs": {}}) as mcap:
            mcap.write("/x", 0.0, {"x": 1})
    assert '"new"' in art.read_text() and log.is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.json", "x.mcap"]


def test_a_failed_rename_restores_the_previous_files(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    write_json(a, {"v": 1})
    write_json(b, {"v": 1})
    renames = [0]

    def hook(event: str, path: Path) -> None:
        if event == "rename":
            renames[0] += 1
            if renames[0] == 2:
                raise OSError(errno.EIO, os.strerror(errno.EIO))
    monkeypatch.setattr(outputs, "FAULT_HOOK", hook)
    with pytest.raises(OutputError, match="nothing was written"):
        with OutputSet({"a": a, "b": b}):
            write_json(a, {"v": 2})
            write_json(b, {"v": 2})
    assert '"v": 1' in a.read_text() and '"v": 1' in b.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.json"]


def test_a_scratch_file_is_written_at_once(tmp_path: Path) -> None:
    """A file that is not one of the run's outputs (a build folder's) lands when written."""
    scratch = tmp_path / "build" / "b.json"
    with OutputSet({"a": tmp_path / "a.json"}):
        write_json(scratch, {"x": 1})
        assert scratch.is_file() and not (tmp_path / "a.json").exists()


def test_plot_leaves_no_folder_when_it_fails(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "run.mcap"
    with McapLog(bad, metadata={}) as log:
        log.write("/x", 0.0, {"x": 1})
    code = main(["plot", str(bad)])
    capsys.readouterr()
    assert code == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


# ----------------------------------------------------------------------------------------
# the corpus of outputs that would hurt (tests/corpus/outputs/cases.yaml)

OUTPUT_CASES = yaml.safe_load(
    (ROOT / "tests" / "corpus" / "outputs" / "cases.yaml").read_text())


def _files(folder: Path) -> dict[str, bytes]:
    """Every regular file under ``folder`` and its bytes."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file() and not p.is_symlink()}


@pytest.mark.parametrize("entry", OUTPUT_CASES, ids=[c["name"] for c in OUTPUT_CASES])
def test_output_corpus(entry: dict, built: Path, tmp_path: Path,  # noqa: F811
                       capsys: pytest.CaptureFixture[str]) -> None:
    work = tmp_path / "w"
    shutil.copytree(built, work)
    for name, target in (entry.get("link") or {}).items():
        (work / name).symlink_to(work / target)
    for name, target in (entry.get("hardlink") or {}).items():
        os.link(work / target, work / name)
    if entry.get("fifo"):
        os.mkfifo(work / entry["fifo"])
    before = _files(work)
    old = os.getcwd()
    os.chdir(work)
    try:
        code = main([a.replace("F.", "stlfrag-2.") for a in entry["argv"]])
    finally:
        os.chdir(old)
    err = capsys.readouterr().err
    assert code == 2 and entry["expect"] in err and "Traceback" not in err, err
    assert _files(work) == before
    assert Path("/dev/null").is_char_device()


def test_a_fifo_put_at_the_path_during_the_run_is_not_replaced(tmp_path: Path) -> None:
    art, log = tmp_path / "x.json", tmp_path / "x.log.json"
    with pytest.raises(OutputError, match="is now a named pipe"):
        with OutputSet({"artifact": art, "log": log}):
            write_json(art, {"new": True})
            write_json(log, {"new": True})
            os.mkfifo(log)
    assert not art.exists() and log.is_fifo()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.log.json"]
