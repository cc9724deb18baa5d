"""Hostile inputs to every stage: refused cleanly (exit 2, the file named, no traceback, no
hang, no contents quoted), read once and within caps (pinstt.files.inputs)."""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

from pinstt.commands.cli import main
from pinstt.errors import ArtifactError, ConfigError, PinsttError, TrajectoryError
from pinstt.files.inputs import load_npz, read_input, reading, digest
from pinstt.plan.store import plan_found, read_plan

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "corpus"
ART = CORPUS / "artifacts"
SPEC = ROOT / "specs" / "quadrotor.stl"
CASE = ROOT / "specs" / "quadrotor.yaml"


def refused(argv: list[object], capsys: pytest.CaptureFixture[str], names: object,
            words: str = "") -> str:
    """Run ``pinstt argv``; assert exit 2 naming ``names`` (and ``words``), no traceback."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 2, (code, out, err)
    assert str(names) in err and words in err, err
    assert "Traceback" not in out + err
    return err


def _fifo(tmp_path: Path, name: str) -> Path:
    path = tmp_path / name
    os.mkfifo(path)
    return path


def _stage_argv(kind: str, path: Path, out: Path) -> list[object]:
    """A stage that reads ``path`` as the input ``kind``."""
    return {
        "spec": ["check", path],
        "settings": ["sample", "--case", path, "-o", out / "c.npz"],
        "csv": ["robustness", SPEC, path],
        "collocation": ["train", "--case", CASE, "--collocation", path, "-o", out / "t.npz",
                        "--quiet"],
        "tube": ["verify", "--case", CASE, "--tube", path, "-o", out / "cert.json"],
        "certificate": ["export", "--case", CASE, "--tube", ART / "empty.npz",
                        "--certificate", path, "-o", out / "v.onnx"],
        "onnx": ["simulate", "--case", CASE, "--tube", path, "-o", out / "sim.mcap"],
        "inspect": ["inspect", path],
        "log": ["plot", path, "-o", out / "fig"],
    }[kind]


KINDS = ["spec", "settings", "csv", "collocation", "tube", "certificate", "onnx", "inspect", "log"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("special", ["dev-zero", "fifo", "folder"])
def test_non_regular_inputs_are_refused_without_reading(kind: str, special: str,
                                                        tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    suffix = {"spec": ".stl", "settings": ".yaml", "csv": ".csv", "collocation": ".npz",
              "tube": ".npz", "certificate": ".json", "onnx": ".onnx", "inspect": ".npz",
              "log": ".mcap"}[kind]
    if special == "dev-zero":
        path = Path("/dev/zero")
        if not path.exists():
            pytest.skip("no /dev/zero here")
    elif special == "fifo":
        path = _fifo(tmp_path, f"input{suffix}")  # never opened for writing: a read would hang
    else:
        path = tmp_path / f"input{suffix}"
        path.mkdir()
    out = tmp_path / "out"
    words = {"dev-zero": "is a device", "fifo": "is a FIFO", "folder": "folder"}[special]
    if kind == "inspect" and special == "dev-zero":
        words = "unknown artifact type"  # refused by its name before any read
    if kind == "log" and special == "dev-zero":
        words = ""
    refused(_stage_argv(kind, path, out), capsys, path, words)
    assert not out.exists()


def test_a_file_over_its_cap_is_refused_from_its_size(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "big.stl"
    with open(path, "wb") as handle:  # sparse: 8 GiB that take no disk
        handle.truncate(8 << 30)
    read = []
    real = os.read
    monkeypatch.setattr(os, "read", lambda fd, n: read.append(n) or real(fd, n))
    with pytest.raises(PinsttError, match="more than the 4.0 MiB pinstt reads"):
        read_input(path, "spec file", limit=4 << 20)
    assert read == []


def test_a_yaml_alias_bomb_is_refused_before_anything_is_built(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """10^9 values are counted over the ~100 nodes of the document, never constructed."""
    from pinstt.files import settings as settings_file

    def never(*args: object, **kwargs: object) -> None:
        raise AssertionError("the document was constructed")

    monkeypatch.setattr(settings_file._UniqueKeyLoader, "construct_document", never)
    bomb = CORPUS / "settings" / "alias-bomb.yaml"
    refused(["sample", "--case", bomb, "-o", tmp_path / "c.npz"], capsys, bomb,
            "expands to more than")


def test_expansion_is_counted_without_expanding() -> None:
    import yaml

    from pinstt.files.settings import expanded_size

    text = "a: &a [1, 2]\nb: &b [*a, *a, *a]\nc: [*b, *b]\n"
    # 1 mapping + 3 keys + a (1 + 2) + b (1 + 3 * 3) + c (1 + 2 * 10) = 38
    assert expanded_size(yaml.compose(text)) == 38
    assert expanded_size(yaml.compose(text), limit=10) == 11  # stops past the limit


def test_yaml_aliases_within_the_cap_still_load(tmp_path: Path) -> None:
    from pinstt.files.settings import read_yaml

    path = tmp_path / "ok.yaml"
    path.write_text("a: &a [1, 2, 3]\nb: *a\nc: {<<: {x: 1}, y: 2}\n")
    assert read_yaml(path) == {"a": [1, 2, 3], "b": [1, 2, 3], "c": {"x": 1, "y": 2}}


@pytest.mark.parametrize("name", ["header-declares-huge-array.npz", "object-array.npz",
                                  "member-over-the-cap.npz", "complex-values.npz",
                                  "time-step-infinite.npz"])
def test_hostile_trajectories(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    path = CORPUS / "trajectories" / name
    words = {"header-declares-huge-array.npz": "declares shape (1000000, 1000000)",
             "object-array.npz": "Python objects", "member-over-the-cap.npz": "more than the",
             "complex-values.npz": "complex", "time-step-infinite.npz": "not finite"}[name]
    refused(["robustness", SPEC, path], capsys, path, words)


def test_robustness_refuses_more_samples_than_the_cap(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    import pinstt.commands.robustness as robustness

    monkeypatch.setattr(robustness, "MAX_SAMPLES", 50)
    csv = tmp_path / "long.csv"
    csv.write_text("t,x,y,z\n" + "".join(f"{i * 0.1},0,0,0\n" for i in range(51)))
    npz = tmp_path / "long.npz"
    np.savez(npz, t=np.arange(51) * 0.1, x=np.zeros((51, 3)))
    for path in (csv, npz):
        refused(["robustness", SPEC, path], capsys, path, "more than 50")


def test_a_byte_order_mark_is_accepted_everywhere(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "bom.stl"
    spec.write_bytes(b"\xef\xbb\xbf" + b"signal x\nhorizon 1\nspec F[0,1] x > 0\n")
    assert main(["check", str(spec)]) == 0, capsys.readouterr().err
    csv = tmp_path / "bom.csv"
    csv.write_bytes(b"\xef\xbb\xbf" + b"t,x\n" + b"".join(b"%g,1\n" % (i * 0.5) for i in range(4)))
    assert main(["robustness", str(spec), str(csv)]) == 0, capsys.readouterr().err
    settings = tmp_path / "bom.yaml"
    settings.write_bytes(b"\xef\xbb\xbf" + CASE.read_bytes().replace(
        b"spec: quadrotor.stl", f"spec: {SPEC}".encode()))
    from pinstt.case.config import load_case

    assert load_case(settings).name == "bom"


def test_a_long_flat_sum_is_called_too_long(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    spec = CORPUS / "specs" / "flat-sum-300.stl"
    err = refused(["check", spec], capsys, spec, "arithmetic expression too long")
    assert "nested" not in err


def test_a_huge_horizon_is_refused_by_check(capsys: pytest.CaptureFixture[str]) -> None:
    spec = CORPUS / "specs" / "horizon-1.7e308.stl"
    err = refused(["check", spec], capsys, spec, "longer than")
    assert "e+293" not in err


def test_a_spec_named_by_settings_must_be_a_stl_file(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    secret = tmp_path / "secret"
    secret.write_text("root:SECRET-HASH:19000:0:99999:7:::\n" * 3)
    case = tmp_path / "leak.yaml"
    case.write_text(CASE.read_text().replace("spec: quadrotor.stl", f"spec: {secret}"))
    err = refused(["sample", "--case", case, "-o", tmp_path / "c.npz"], capsys, case, "key 'spec'")
    assert "SECRET" not in err


@pytest.mark.parametrize("name", ["plan-robustness-vector.npz", "plan-truncated.npz",
                                  "plan-garbage.npz", "empty.npz", "header-declares-huge-array.npz"])
def test_damaged_plans_are_artifact_errors(name: str) -> None:
    with pytest.raises(ArtifactError, match=str(ART / name)):
        read_plan(ART / name)
    if name != "plan-robustness-vector.npz":
        with pytest.raises(ArtifactError, match=str(ART / name)):
            plan_found(ART / name)


@pytest.mark.parametrize("name", ["header-declares-huge-array.npz", "format-version-string.npz",
                                  "inputs-malformed.npz"])
def test_train_and_verify_refuse_forged_archives(name: str, tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = ART / name
    refused(_stage_argv("collocation", path, tmp_path / "out"), capsys, path)
    refused(_stage_argv("tube", path, tmp_path / "out"), capsys, path)
    assert not (tmp_path / "out").exists()


def test_inspect_refuses_malformed_provenance(capsys: pytest.CaptureFixture[str]) -> None:
    path = ART / "inputs-malformed.npz"
    refused(["inspect", path], capsys, path, "malformed provenance")


def test_inspect_opens_no_recorded_path_unless_named(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    fifo = _fifo(tmp_path, "recorded.stl")  # hashing it would hang
    art = tmp_path / "c.npz"
    np.savez(art, meta=np.array(json.dumps({
        "kind": "collocation", "format_version": 1, "pinstt_version": "0",
        "inputs": {"spec": {"path": str(fifo), "sha256": "0" * 64},
                   "case": {"path": "/dev/zero", "sha256": "0" * 64}}})))
    assert main(["inspect", str(art)]) == 0
    out = capsys.readouterr().out
    assert out.count("not opened") == 2
    assert main(["inspect", str(art), "--inputs", str(tmp_path), "/dev"]) == 0
    out = capsys.readouterr().out
    assert "is a FIFO" in out and "is a device" in out


def test_inspect_survives_a_malformed_tracking_verdict(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    from pinstt.files.artifacts import make_meta

    cert = tmp_path / "certificate.json"
    for failed in ([1, "x", None], "nope", [{"name": "feas1", "margin": "big"}], {"a": 1}):
        cert.write_text(json.dumps({"meta": make_meta("certificate", {}), "passed": True,
                                    "tracking": {"proven": False, "failed": failed}}))
        assert main(["inspect", str(cert)]) == 0
        assert "tracking NOT proven" in capsys.readouterr().out


def test_a_file_changed_between_two_reads_of_one_run_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "a.stl"
    path.write_text("one")
    with reading():
        first = digest(path)
        path.write_text("two")
        assert digest(path) == first  # the hash of the bytes the stage consumed
        with pytest.raises(ArtifactError, match="changed while pinstt was reading it"):
            read_input(path, "spec file")


def test_npz_members_are_checked_before_allocation() -> None:
    data = (CORPUS / "trajectories" / "header-declares-huge-array.npz").read_bytes()
    with pytest.raises(TrajectoryError, match="truncated or forged"):
        load_npz(data, "x.npz", "trajectory", error=TrajectoryError)


def test_npz_arrays_round_trip_through_the_reader(tmp_path: Path) -> None:
    path = tmp_path / "a.npz"
    arrays = {"a": np.arange(12.0).reshape(3, 4), "f": np.asfortranarray(np.arange(6).reshape(2, 3)),
              "s": np.array("text"), "e": np.zeros((0, 3))}
    np.savez(path, **arrays)
    got = load_npz(path.read_bytes(), path, "archive")
    for key, value in arrays.items():
        np.testing.assert_array_equal(got[key], value)
        assert got[key].dtype == value.dtype


@pytest.mark.parametrize("settings", ["mass-ratio-reversed", "waypoint-unknown-region"])
def test_plan_refuses_what_later_stages_refuse(settings: str, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    path = CORPUS / "settings" / f"{settings}.yaml"
    refused(["plan", "--case", path, "-o", tmp_path / "out" / "plan.npz"], capsys, path)
    assert not (tmp_path / "out").exists()


def test_no_command_prints_the_usage_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: pinstt") and "a command is required" in err


def test_an_interrupt_during_a_native_import_arrives_after_it(tmp_path: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGINT inside the import is held: the module loads whole, then KeyboardInterrupt."""
    from pinstt.util.imports import import_held

    if not hasattr(signal, "pthread_sigmask"):
        pytest.skip("signals cannot be held on this platform")
    import threading

    (tmp_path / "slow_native.py").write_text(
        "import os, signal, time\nos.kill(os.getpid(), signal.SIGINT)\ntime.sleep(0.05)\n"
        "LOADED = True\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "slow_native", raising=False)
    done = threading.Event()  # another thread the system may hand the signal to (BLAS pools)
    other = threading.Thread(target=done.wait, daemon=True)
    other.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            import_held("slow_native")
    finally:
        done.set()
    assert sys.modules["slow_native"].LOADED


def test_a_config_key_given_the_wrong_type_is_named(capsys: pytest.CaptureFixture[str],
                                                    tmp_path: Path) -> None:
    path = CORPUS / "settings" / "format-string-in-number.yaml"
    with pytest.raises(ConfigError, match="tube.width"):
        from pinstt.case.config import load_case

        load_case(path)


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real 2-D simulation log (two rollouts, two regions)."""
    from _tubes import planar_tube

    from pinstt.sim.closed_loop import write_simulation_log
    from pinstt.sim.scenario import run_scenario

    system = {"model": "double_integrator", "dim": 2, "velocity_limit": 0.15,
              "acceleration_limit": 0.5, "initial_state": [0.5, 0.5]}
    res = run_scenario(planar_tube(), system, {"p_v": 0.05, "q_v": 0.005, "mu_v": 0.5}, None,
                       dt=0.05, rollouts=2, regions_for_scene={
                           "S": {"shape": "ball", "center": [0.5, 0.5], "radius": 0.15},
                           "O": {"shape": "box", "center": [1.5, 0.2], "half": [0.2, 0.1]}})
    log, _ = write_simulation_log(res, tmp_path_factory.mktemp("log") / "run.mcap")
    return Path(log)


def _rewrite(source: Path, target: Path, meta_edit: dict | None = None,
             message_edit: object = None) -> Path:
    """A copy of the log ``source`` with metadata keys replaced and /state messages edited."""
    from pinstt.sim.mcap_log import McapLog, read_metadata, read_topics

    meta = {**read_metadata(source), **(meta_edit or {})}
    topics = read_topics(source)
    with McapLog(target, metadata=meta) as log:
        for topic, messages in topics.items():
            for k, (t, message) in enumerate(messages):
                if topic == "/state" and message_edit is not None:
                    message = message_edit(k, message)
                log.write(topic, t, message)
    return target


@pytest.mark.parametrize("edit", [
    {"signal_dim": "2"}, {"signal_dim": 0}, {"signal_dim": 10**9}, {"agents": 0},
    {"agents": 10**9}, {"agents": 3}, {"regions": "O"}, {"regions": [1, 2]},
    {"regions": [{"shape": "ball", "center": "here", "radius": 1}]},
    {"regions": [{"shape": "box", "center": [0, 0], "half": [1]}]},
    {"regions": [{"shape": "ball", "center": [0, 0], "radius": float("inf")}]},
    {"regions": [{"shape": "ball", "center": [0, 0], "radius": 1, "color": "red"}]},
    {"input_limit": {"a": 1}},
], ids=lambda e: json.dumps(e, default=str)[:40])
def test_plot_refuses_hostile_metadata(edit: dict, run_log: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    log = _rewrite(run_log, tmp_path / "hostile.mcap", meta_edit=edit)
    refused(["plot", log, "-o", tmp_path / "fig"], capsys, log, "not a pinstt simulation log")
    assert not (tmp_path / "fig").exists()


@pytest.mark.parametrize("kind", ["ragged", "strings", "missing"])
def test_plot_refuses_malformed_messages(kind: str, run_log: Path, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    def edit(k: int, message: dict) -> dict:
        if k != 3:
            return message
        if kind == "ragged":
            return {**message, "x": [message["x"][0]]}  # one rollout fewer at one step
        if kind == "strings":
            return {**message, "v": "fast"}
        return {key: v for key, v in message.items() if key != "x"}

    log = _rewrite(run_log, tmp_path / "hostile.mcap", message_edit=edit)
    refused(["plot", log, "-o", tmp_path / "fig"], capsys, log, "not a pinstt simulation log")


def test_plot_still_draws_a_real_log(run_log: Path, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    log = _rewrite(run_log, tmp_path / "copy.mcap")
    assert main(["plot", str(log), "-o", str(tmp_path / "fig")]) == 0, capsys.readouterr().err
    assert len(list((tmp_path / "fig").glob("*.png"))) == 3


def test_plot_refuses_an_output_that_is_a_file(run_log: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "fig"
    blocker.write_text("keep me")
    refused(["plot", run_log, "-o", blocker], capsys, blocker, "is a file")
    assert blocker.read_text() == "keep me"
