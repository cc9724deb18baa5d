"""The corpus of malformed inputs (tests/corpus/) through every stage: a clean refusal each.

Each refusal must exit with code 2, name the offending file, show no traceback and leave no
output (not even the output folder). A settings file states the words its message must hold
on its first line (``# expect: ...``).
"""

from __future__ import annotations

import errno
from pathlib import Path

import numpy as np
import pytest

from pinstt.commands.cli import main
from pinstt.errors import ArtifactError
from pinstt.files.artifacts import check_upstream, make_meta

ROOT = Path(__file__).resolve().parents[1]
CORPUS = ROOT / "tests" / "corpus"
SPEC = ROOT / "specs" / "quadrotor.stl"
CASE = ROOT / "specs" / "quadrotor.yaml"
ART = CORPUS / "artifacts"


def refused(argv: list[str], capsys: pytest.CaptureFixture[str], names: Path, out: Path,
            words: str = "") -> str:
    """Run ``pinstt argv`` in-process; assert a clean refusal naming ``names``; its message."""
    code = main([str(a) for a in argv])
    stdout, err = capsys.readouterr()
    assert code == 2, (code, stdout, err)
    assert str(names) in err, err
    assert words in err, err
    assert "Traceback" not in stdout + err
    assert "weights_only" not in err
    assert not out.exists(), f"{argv[0]} wrote {sorted(out.rglob('*'))}"
    return err


def expectation(path: Path) -> str:
    """The words after ``# expect:`` on a corpus file's first line."""
    first = path.read_bytes().split(b"\n", 1)[0].decode("latin-1")
    assert first.startswith("# expect: "), f"{path}: first line must say '# expect: ...'"
    return first[len("# expect: "):].strip()


SETTINGS = sorted((CORPUS / "settings").glob("*.yaml"))


def stage_argv(stage: str, case: Path, out: Path) -> list[object]:
    """``pinstt <stage>`` on ``case`` with upstream inputs that exist but would be refused later."""
    return {
        "sample": ["sample", "--case", case, "-o", out / "collocation.npz"],
        "train": ["train", "--case", case, "--collocation", ART / "empty.npz", "-o",
                  out / "tube.npz", "--quiet"],
        "verify": ["verify", "--case", case, "--tube", ART / "empty.pt", "-o",
                   out / "certificate.json"],
        "simulate": ["simulate", "--case", case, "--tube", ART / "garbage.onnx", "-o",
                     out / "sim" / "nominal.mcap"],
    }[stage]


@pytest.mark.parametrize("stage", ["sample", "train", "verify", "simulate"])
@pytest.mark.parametrize("settings", SETTINGS, ids=lambda p: p.stem)
def test_malformed_settings_refused_by_every_stage(settings: Path, stage: str, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    words = expectation(settings)
    names = {"missing-spec": settings.parent / "nowhere.stl",  # the file the error is in
             "spec-horizon-huge": settings.parent / "../specs/horizon-1.7e308.stl"}.get(settings.stem,
                                                                               settings)
    refused(stage_argv(stage, settings, out), capsys, names, out, words)


def test_corpus_covers_the_issue() -> None:
    stems = {p.stem for p in SETTINGS}
    assert {"nan-r-min", "inf-grid-spacing", "tiny-grid-spacing", "huge-directions",
            "seed-2-pow-70", "L-c-10-pow-400", "missing-velocity-limit", "duplicate-key",
            "binary-garbage", "scenario-unknown-key", "psi-kind-unknown", "alias-bomb",
            "recursive-alias", "mass-ratio-reversed", "waypoint-unknown-region", "spec-empty",
            "spec-not-stl", "spec-horizon-huge"} <= stems


@pytest.mark.parametrize("name", ["empty.npz", "npy-renamed.npz", "truncated.npz",
                                  "npz-without-meta.npz", "collocation-of-another-kind.npz",
                                  "collocation-wrong-grid.npz",
                                  "random-bytes.bin", "text.pt"])
def test_train_refuses_damaged_collocation(name: str, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    refused(["train", "--case", CASE, "--collocation", ART / name, "-o", out / "tube.npz",
             "--quiet"], capsys, ART / name, out)


@pytest.mark.parametrize("name", ["text.pt", "empty.pt", "pickled-object.pt", "truncated.pt",
                                  "tensors-no-meta.pt", "meta-not-json.pt",
                                  "architecture-mismatch.pt", "random-bytes.bin", "empty.npz",
                                  "npz-without-meta.npz"])
def test_verify_refuses_a_non_tube(name: str, tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    err = refused(["verify", "--case", CASE, "--tube", ART / name, "-o", out / "certificate.json"],
                  capsys, ART / name, out)
    assert "pickle" not in err.lower() or name == "pickled-object.pt"


@pytest.mark.parametrize("tube", ["text.pt", "random-bytes.bin", "pickled-object.pt"])
def test_export_refuses_damaged_inputs(tube: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code = main(["export", "--case", str(CASE), "--tube", str(ART / tube), "--certificate",
                 str(ART / "random-bytes.json"), "-o", str(out / "verified.onnx")])
    _, err = capsys.readouterr()
    assert code == 2 and "Traceback" not in err and "weights_only" not in err
    assert str(ART / tube) in err or str(ART / "random-bytes.json") in err
    assert not out.exists()


@pytest.mark.parametrize("tube", ["garbage.onnx", "text.pt", "empty.pt"])
def test_simulate_refuses_a_non_onnx_tube(tube: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    refused(["simulate", "--case", CASE, "--tube", ART / tube, "-o", out / "nominal.mcap"],
            capsys, ART / tube, out)


TRAJECTORIES = sorted((CORPUS / "trajectories").iterdir()) + [ART / "empty.npz",
                                                               ART / "npy-renamed.npz"]


@pytest.mark.parametrize("trajectory", TRAJECTORIES, ids=lambda p: p.name)
def test_robustness_refuses_malformed_trajectories(trajectory: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    refused(["robustness", SPEC, trajectory], capsys, trajectory, tmp_path / "out")


@pytest.mark.parametrize("spec", sorted((CORPUS / "specs").glob("*.stl")), ids=lambda p: p.name)
def test_malformed_specs_refused_with_their_position(spec: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["check", spec], ["robustness", spec, CORPUS / "trajectories" / "empty.csv"]):
        err = refused(argv, capsys, spec, tmp_path / "out")
        assert f"{spec}:" in err and "RecursionError" not in err
    if spec.stem.startswith("nested") or spec.stem == "invalid-utf8":
        assert f"{spec}:3:" in err  # line:column of the offending byte or level


def test_spec_nested_to_the_limit_still_parses(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "deep.stl"
    spec.write_text("signal x\nhorizon 1\nspec " + "!" * 60 + "(" * 30 + "x > 0" + ")" * 30 + "\n")
    assert main(["check", str(spec)]) == 0, capsys.readouterr().err


def _short_spec(tmp_path: Path) -> Path:
    spec = tmp_path / "short.stl"
    spec.write_text("signal x\nhorizon 0.0001\nspec F[0,0.0001] x > 0\n")
    return spec


@pytest.mark.parametrize("samples,code", [(1000, 2), (1001, 0)])
def test_one_sample_short_is_refused_even_at_a_tiny_step(samples: int, code: int, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    dt = 1e-7  # <= 1e-6 x horizon: the old relative tolerance was wider than a step
    traj = tmp_path / "traj.npz"
    np.savez(traj, t=np.arange(samples) * dt, x=np.ones((samples, 1)))
    assert main(["robustness", str(_short_spec(tmp_path)), str(traj)]) == code
    err = capsys.readouterr().err
    assert ("formula needs" in err) == (code == 2)


def test_simulate_refuses_zero_rollouts(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    for flag in (["--rollouts", "0"], ["--rollouts", "-3"], ["--dt", "0"], ["--dt", "nan"]):
        code = main(["simulate", "--case", str(CASE), "--tube", str(ART / "garbage.onnx"),
                     "-o", str(out / "x.mcap"), *flag])
        err = capsys.readouterr().err
        assert code == 2 and flag[0] in err and "Traceback" not in err
        assert not out.exists()


def test_output_under_a_file_is_refused_before_the_work(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = main(["sample", "--case", str(CASE), "-o", str(blocker / "collocation.npz")])
    err = capsys.readouterr().err
    assert code == 2 and "cannot write the output" in err and "Traceback" not in err


@pytest.mark.parametrize("number,reason", [(errno.EACCES, "permission denied"),
                                           (errno.EROFS, "read-only"),
                                           (errno.ENOSPC, "disk full")])
def test_unwritable_output_folder_is_reported_plainly(number: int, reason: str, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    import pinstt.files.outputs

    def refuse(*args: object, **kwargs: object) -> None:
        raise OSError(number, "refused by the test")

    monkeypatch.setattr(pinstt.files.outputs.tempfile, "mkstemp", refuse)
    out = tmp_path / "out"
    code = main(["train", "--case", str(CASE), "--collocation", str(ART / "empty.npz"), "-o",
                 str(out / "tube.npz"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and reason in err and "Traceback" not in err
    assert str(ART / "empty.npz") not in err  # refused before any input is read
    assert not out.exists()


def test_disk_full_while_writing_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    import pinstt.certify.collocation

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pinstt.certify.collocation.np, "savez", full)
    out = tmp_path / "out"
    out.mkdir()
    code = main(["sample", "--case", str(CASE), "-o", str(out / "collocation.npz")])
    err = capsys.readouterr().err
    assert code == 2 and "disk full" in err and "Traceback" not in err
    assert list(out.iterdir()) == []


def test_a_tube_of_another_case_is_reported_as_such() -> None:
    meta = make_meta("tube", {"spec": ROOT / "specs" / "omnibot.stl",
                              "case": ROOT / "specs" / "omnibot.yaml"})
    with pytest.raises(ArtifactError, match="another case, 'omnibot'"):
        check_upstream(meta, Path("tube.npz"), {"spec": SPEC, "case": CASE})
