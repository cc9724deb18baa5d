"""Failure behaviour of the stages: interrupts, unknown format versions, file modes.

The stages run in this process through ``pinstt.commands.cli.main`` (except the interrupt tests,
which need a real process to signal) on the fast benchmark case stlfrag-2, built once per module.
"""

from __future__ import annotations

import json
import shutil
import signal
import stat
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from pinstt.files.artifacts import file_mode
from _pipeline import built_case
from pinstt.commands.cli import main

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
CASE = "stlfrag-2"


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``pinstt ARGS`` in this process: (exit code, stdout, stderr)."""
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A folder with specs/ and every artifact of stlfrag-2 (cwd while the tests run)."""
    with built_case(tmp_path_factory.mktemp("failures"), CASE, simulate=True) as root:
        yield root


# ----------------------------------------------------------------------------------------
# rewriting an artifact's provenance record


def rewrite_npz(src: Path, dst: Path, **changes: object) -> None:
    with np.load(src, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = {**json.loads(str(arrays["meta"])), **changes}
    arrays["meta"] = np.array(json.dumps(meta))
    dst.parent.mkdir(parents=True, exist_ok=True)
    with open(dst, "wb") as handle:
        np.savez(handle, **arrays)


def rewrite_json(src: Path, dst: Path, **changes: object) -> None:
    data = json.loads(src.read_text())
    data["meta"] = {**data["meta"], **changes}
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(json.dumps(data))


def rewrite_onnx(src: Path, dst: Path, **changes: object) -> None:
    import onnx

    model = onnx.load(str(src))
    for prop in model.metadata_props:
        if prop.key == "pinstt_meta":
            prop.value = json.dumps({**json.loads(prop.value), **changes})
    dst.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(model, str(dst))


def rewrite_mcap(src: Path, dst: Path, **changes: object) -> None:
    from pinstt.sim.mcap_log import McapLog, read_metadata, read_topics

    meta = {**read_metadata(src), **changes}
    with McapLog(dst, metadata=meta) as log:
        for topic, messages in read_topics(src).items():
            for t, message in messages:
                log.write(topic, t, message)


REWRITE = {".npz": rewrite_npz, ".json": rewrite_json,
           ".onnx": rewrite_onnx, ".mcap": rewrite_mcap}


def future(built: Path, name: str, **changes: object) -> Path:
    """A copy of artifact ``name`` in ``future/`` whose provenance says format_version 999."""
    src = built / "artifacts" / CASE / name
    dst = built / "future" / name
    REWRITE[src.suffix](src, dst, **({"format_version": 999} | changes))
    return dst.relative_to(built)


def assert_refused(code: int, err: str, stage: str, path: Path, kind: str) -> None:
    assert code == 2, err
    assert f"pinstt {stage}: {path}: {kind} format version 999 is not supported" in err, err
    assert "rebuild it" in err
    assert "Traceback" not in err


def test_train_refuses_collocation_of_unknown_version(built: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    coll = future(built, "collocation.npz")
    code, _, err = run_cli(["train", "--case", f"specs/{CASE}.yaml", "--collocation", str(coll),
                            "-o", "out/tube.npz", "--quiet"], capsys)
    assert_refused(code, err, "train", coll, "collocation")
    assert not Path("out").exists()


def test_verify_refuses_tube_of_unknown_version(built: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    tube = future(built, "tube.npz")
    code, _, err = run_cli(["verify", "--case", f"specs/{CASE}.yaml", "--tube", str(tube),
                            "-o", "out/certificate.json"], capsys)
    assert_refused(code, err, "verify", tube, "tube")
    assert not Path("out").exists()


def test_export_refuses_tube_of_unknown_version(built: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    tube = future(built, "tube.npz")
    code, _, err = run_cli(["export", "--case", f"specs/{CASE}.yaml", "--tube", str(tube), "--certificate",
                            f"artifacts/{CASE}/certificate.json", "-o", "out/v.onnx"], capsys)
    assert_refused(code, err, "export", tube, "tube")
    assert not Path("out").exists()


def test_export_refuses_certificate_of_unknown_version(built: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    cert = future(built, "certificate.json")
    code, _, err = run_cli(["export", "--case", f"specs/{CASE}.yaml", "--tube", f"artifacts/{CASE}/tube.npz", "--certificate",
                            str(cert), "-o", "out/v.onnx"], capsys)
    assert_refused(code, err, "export", cert, "certificate")
    assert not Path("out").exists()


def test_simulate_refuses_onnx_of_unknown_version(built: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    onnx_path = future(built, "verified.onnx")
    code, _, err = run_cli(["simulate", "--case", f"specs/{CASE}.yaml", "--tube", str(onnx_path),
                            "-o", "out/nominal.mcap"], capsys)
    assert_refused(code, err, "simulate", onnx_path, "onnx")
    assert not Path("out").exists()


def test_plot_refuses_log_of_unknown_version(built: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    log = future(built, "sim/nominal.mcap")
    code, _, err = run_cli(["plot", str(log), "-o", "out/figures"], capsys)
    assert_refused(code, err, "plot", log, "log")
    assert not Path("out").exists()


@pytest.mark.parametrize("name, kind", [
    ("collocation.npz", "collocation"), ("tube.npz", "tube"), ("certificate.json", "certificate"),
    ("verified.onnx", "onnx"), ("sim/nominal.mcap", "log"), ("sim/nominal.json", "simulation"),
])
def test_inspect_refuses_unknown_version(built: Path, capsys: pytest.CaptureFixture[str],
                                         name: str, kind: str) -> None:
    path = future(built, name)
    code, _, err = run_cli(["inspect", str(path)], capsys)
    assert_refused(code, err, "inspect", path, kind)


def test_inspect_refuses_unknown_kind(built: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = future(built, "tube.npz", kind="hologram", format_version=1)
    code, _, err = run_cli(["inspect", str(path)], capsys)
    assert code == 2
    assert f"{path}: unknown artifact kind 'hologram'" in err


def test_inspect_marks_an_unreadable_upstream_artifact(built: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """An upstream file in an unknown format is flagged in the chain, not fatal."""
    a = built / "artifacts" / CASE
    coll = built / "future" / "coll999.npz"
    rewrite_npz(a / "collocation.npz", coll, format_version=999)
    with np.load(a / "tube.npz", allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
    rewrite_npz(a / "tube.npz", built / "future" / "tube-up.npz",
                inputs={**meta["inputs"], "collocation": {"path": "future/coll999.npz",
                                                          "sha256": _sha(coll)}})
    code, out, err = run_cli(["inspect", "future/tube-up.npz", "--json", "--inputs", "future",
                             "specs"], capsys)
    assert code == 0, err
    rows = {r["path"]: r for r in json.loads(out) if "status" in r}
    status = rows["future/coll999.npz"]["status"]
    assert status.startswith("matches, but unreadable") and "format version 999" in status
    assert rows[f"specs/{CASE}.stl"]["status"] == "matches"


def _sha(path: Path) -> str:
    from pinstt.files.artifacts import sha256_file

    return sha256_file(path)


# ----------------------------------------------------------------------------------------
# file modes


def test_artifacts_are_as_readable_as_normal_files(built: Path) -> None:
    """Every file the stages wrote has the umask's mode, not mkstemp's 0600."""
    files = [p for p in (built / "artifacts" / CASE).rglob("*") if p.is_file()]
    names = {p.relative_to(built / "artifacts" / CASE).as_posix() for p in files}
    assert {"collocation.npz", "tube.npz", "certificate.json", "verified.onnx",
            "logs/train.mcap", "logs/verify.mcap", "sim/nominal.mcap", "sim/nominal.json"} <= names
    modes = {p.name: oct(stat.S_IMODE(p.stat().st_mode)) for p in files}
    assert set(modes.values()) == {oct(file_mode())}, modes


# ----------------------------------------------------------------------------------------
# interrupts


class PipeReader:
    """Collects a child's binary pipe in a thread, so waiting on it can time out."""

    def __init__(self, stream) -> None:  # noqa: ANN001 - a binary pipe
        self._chunks: list[bytes] = []
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream) -> None:  # noqa: ANN001
        for chunk in iter(lambda: stream.read1(4096), b""):
            with self._lock:
                self._chunks.append(chunk)

    def text(self) -> str:
        """Everything read so far."""
        with self._lock:
            return b"".join(self._chunks).decode(errors="replace")

    def wait_for(self, needle: str, timeout: float) -> bool:
        """True once ``needle`` was read; False after ``timeout`` s or at end of stream."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in self.text():
                return True
            if not self._thread.is_alive():
                return needle in self.text()
            time.sleep(0.02)
        return False

    def finish(self, timeout: float = 10) -> str:
        """Everything, after the stream ended."""
        self._thread.join(timeout)
        return self.text()


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"),
                                             (signal.SIGTERM, 143, "terminated")],
                         ids=["SIGINT", "SIGTERM"])
def test_signal_mid_training_leaves_no_artifact(tmp_path: Path, sig: signal.Signals, code: int,
                                                word: str) -> None:
    shutil.copy(ROOT / "specs" / "quadrotor.stl", tmp_path)
    # a learning rate so small that training is still running when the signal comes (at its
    # default the cold quadrotor trains in about a second, and the signal could come too late)
    (tmp_path / "quadrotor.yaml").write_text(
        (ROOT / "specs" / "quadrotor.yaml").read_text()
        + "training:\n  learning_rate: 1.0e-7\n  patience: 5000\n")
    out = tmp_path / "artifacts"
    assert main(["sample", "--case", str(tmp_path / "quadrotor.yaml"),
                 "-o", str(out / "collocation.npz")]) == 0
    before = sorted(p.name for p in out.iterdir())
    # a shell without job control starts background jobs with SIGINT ignored, and the child
    # would inherit that (Python then installs no handler): it gets Python's own, as in a
    # terminal, before pinstt.commands.cli runs as `python -m pinstt.commands.cli` would run it
    start_cli = ("import runpy, signal, sys; signal.signal(signal.SIGINT, "
                 "signal.default_int_handler); sys.argv[0] = 'pinstt'; "
                 "runpy.run_module('pinstt.commands.cli', run_name='__main__', alter_sys=True)")
    proc = subprocess.Popen(
        [sys.executable, "-c", start_cli, "train", "--case", str(tmp_path / "quadrotor.yaml"),
         "--collocation", str(out / "collocation.npz"), "-o", str(out / "tube.npz")],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    stderr = PipeReader(proc.stderr)
    try:
        assert stderr.wait_for("epoch", timeout=60), f"training never started: {stderr.text()}"
        time.sleep(0.5)  # well inside the optimisation loop
        start = time.monotonic()
        proc.send_signal(sig)
        returncode = proc.wait(timeout=30)
        assert time.monotonic() - start < 10, "the stage took long to stop"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    rest = stderr.finish()
    assert returncode == code, rest
    assert f"pinstt train: {word}; no artifact was written" in rest
    assert "Traceback" not in rest
    assert sorted(p.name for p in out.iterdir()) == before  # no tube.npz, no temporary file
