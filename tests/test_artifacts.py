"""Versioned artifacts: provenance records, format checks, atomic writes, file modes."""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import stat
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from pinstt import __version__
from pinstt.errors import ArtifactError
from pinstt.files.artifacts import (FORMAT_VERSIONS, atomic_path, check_meta, current_umask,
                                    file_mode, input_hash, make_meta, read_json, sha256_bytes,
                                    sha256_file, write_json)


@pytest.fixture
def umask() -> Iterator[Callable[[int], None]]:
    """Set the process umask for one test (restored afterwards)."""
    saved = os.umask(0o022)
    os.umask(saved)

    def set_mask(mask: int) -> None:
        os.umask(mask)

    yield set_mask
    os.umask(saved)


def mode_of(path: Path) -> int:
    """Permission bits of ``path``."""
    return stat.S_IMODE(path.stat().st_mode)


def leftovers(folder: Path) -> list[str]:
    """Temporary files an atomic write would leave behind (hidden ``.name.*.tmp``)."""
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


# ----------------------------------------------------------------------------------------
# hashes and provenance


def test_sha256_of_bytes_and_file(tmp_path: Path) -> None:
    data = b"signal x\nhorizon 1\n" * 100_000  # > one 1 MiB read block
    path = tmp_path / "spec.stl"
    path.write_bytes(data)
    expected = hashlib.sha256(data).hexdigest()
    assert sha256_bytes(data) == expected
    assert sha256_file(path) == expected


def test_sha256_of_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(ArtifactError, match=r"nope\.stl: no such input"):
        sha256_file(tmp_path / "nope.stl")


def test_make_meta_records_provenance(tmp_path: Path) -> None:
    spec = tmp_path / "task.stl"
    case = tmp_path / "task.yaml"
    spec.write_text("signal x\nhorizon 1\nspec x >= 0\n")
    case.write_text("tube: {L_c: 1, L_r: 1}\n")
    before = dt.datetime.now(dt.timezone.utc).replace(microsecond=0)
    meta = make_meta("tube", {"spec": spec, "case": case}, seed=7, epochs=12)
    after = dt.datetime.now(dt.timezone.utc)

    assert meta["kind"] == "tube"
    assert meta["format_version"] == FORMAT_VERSIONS["tube"]
    assert meta["pinstt_version"] == __version__
    assert meta["seed"] == 7
    assert meta["epochs"] == 12
    assert meta["inputs"] == {
        "spec": {"path": str(spec), "sha256": hashlib.sha256(spec.read_bytes()).hexdigest()},
        "case": {"path": str(case), "sha256": hashlib.sha256(case.read_bytes()).hexdigest()},
    }
    created = dt.datetime.fromisoformat(meta["created"])
    assert created.tzinfo is not None and created.utcoffset() == dt.timedelta(0)
    assert before <= created <= after
    json.dumps(meta)  # plain JSON, embeddable in every artifact type


def test_make_meta_hash_follows_the_content(tmp_path: Path) -> None:
    spec = tmp_path / "task.stl"
    spec.write_text("a")
    first = make_meta("collocation", {"spec": spec})
    spec.write_text("b")
    second = make_meta("collocation", {"spec": spec})
    assert input_hash(first, "spec") != input_hash(second, "spec")
    assert input_hash(second, "spec") == sha256_bytes(b"b")
    assert input_hash(second, "case") is None
    assert first["seed"] is None


def test_make_meta_refuses_unknown_kind() -> None:
    with pytest.raises(ValueError, match="unknown artifact kind 'weights'"):
        make_meta("weights", {})


def test_make_meta_of_missing_input(tmp_path: Path) -> None:
    with pytest.raises(ArtifactError, match="missing.yaml"):
        make_meta("tube", {"case": tmp_path / "missing.yaml"})


# ----------------------------------------------------------------------------------------
# check_meta


@pytest.mark.parametrize("kind", sorted(FORMAT_VERSIONS))
def test_check_meta_accepts_current_format(kind: str) -> None:
    meta = make_meta(kind, {})
    assert check_meta(meta, kind, "a/b") is meta


@pytest.mark.parametrize("meta", [None, [], "tube", {}, {"kind": "tube"}])
def test_check_meta_refuses_non_artifacts(meta: object) -> None:
    with pytest.raises(ArtifactError, match=r"^x/tube\.npz: not a pinstt artifact .*tube"):
        check_meta(meta, "tube", "x/tube.npz")


def test_check_meta_refuses_wrong_kind() -> None:
    meta = make_meta("certificate", {})
    with pytest.raises(ArtifactError, match="is a 'certificate' artifact, expected 'tube'"):
        check_meta(meta, "tube", "x/tube.npz")


@pytest.mark.parametrize("kind", sorted(FORMAT_VERSIONS))
@pytest.mark.parametrize("version", [0, 999])
def test_check_meta_refuses_unknown_format_version(kind: str, version: object) -> None:
    meta = {**make_meta(kind, {}), "format_version": version}
    with pytest.raises(ArtifactError) as err:
        check_meta(meta, kind, "x/artifact")
    text = str(err.value)
    assert text.startswith("x/artifact: ")
    assert f"{kind} format version {version} is not supported" in text
    assert f"reads version {FORMAT_VERSIONS[kind]}" in text
    assert "rebuild" in text


@pytest.mark.parametrize("kind", sorted(FORMAT_VERSIONS))
@pytest.mark.parametrize("version", [str(v) for v in sorted(set(FORMAT_VERSIONS.values()))]
                         + [2.0, True, None, [2]])
def test_a_format_version_of_the_wrong_type_is_named_as_such(kind: str, version: object) -> None:
    meta = {**make_meta(kind, {}), "format_version": version}
    with pytest.raises(ArtifactError) as err:
        check_meta(meta, kind, "x/artifact")
    text = str(err.value)
    assert f"a {type(version).__name__}, not a whole number" in text, text
    assert "is not supported" not in text


@pytest.mark.parametrize("inputs", [[], "x", {"spec": "a.stl"}, {"spec": {"path": 1}},
                                    {"spec": {"path": "a", "sha256": None}}])
def test_malformed_provenance_is_refused(inputs: object) -> None:
    meta = {**make_meta("tube", {}), "inputs": inputs}
    with pytest.raises(ArtifactError, match="malformed provenance"):
        check_meta(meta, "tube", "x/tube.npz")


# ----------------------------------------------------------------------------------------
# atomic writes


def test_atomic_path_writes_on_success(tmp_path: Path) -> None:
    target = tmp_path / "deep" / "er" / "out.bin"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent and tmp != target
        assert not target.exists()
        tmp.write_bytes(b"done")
    assert target.read_bytes() == b"done"
    assert leftovers(target.parent) == []


@pytest.mark.parametrize("error", [ValueError("boom"), KeyboardInterrupt(), SystemExit(1)])
def test_atomic_path_leaves_nothing_on_exception(tmp_path: Path, error: BaseException) -> None:
    target = tmp_path / "out.bin"
    with pytest.raises(type(error)):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half a")
            raise error
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_atomic_path_keeps_the_old_artifact_on_exception(tmp_path: Path) -> None:
    target = tmp_path / "tube.npz"
    target.write_bytes(b"old, complete")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"new, ha")
            raise RuntimeError("crash mid-write")
    assert target.read_bytes() == b"old, complete"
    assert leftovers(tmp_path) == []


def test_atomic_path_when_the_writer_removed_its_file(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    with pytest.raises(FileNotFoundError):
        with atomic_path(target) as tmp:
            tmp.unlink()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077, 0o002])
def test_atomic_path_honours_the_umask(tmp_path: Path, umask: Callable[[int], None],
                                        mask: int) -> None:
    umask(mask)
    assert current_umask() == mask and current_umask() == mask  # reading does not change it
    assert file_mode() == 0o666 & ~mask
    target = tmp_path / "out.json"
    write_json(target, {"a": 1})
    plain = tmp_path / "plain.json"
    plain.write_text("{}")
    assert mode_of(target) == 0o666 & ~mask == mode_of(plain)


def test_mcap_log_honours_the_umask(tmp_path: Path, umask: Callable[[int], None]) -> None:
    from pinstt.sim.mcap_log import McapLog, read_metadata

    umask(0o022)
    target = tmp_path / "run.mcap"
    with McapLog(target, metadata={"stage": "test"}) as log:
        log.write("/x", 0.0, {"x": 1.0})
    assert mode_of(target) == 0o644
    assert read_metadata(target) == {"stage": "test"}
    assert leftovers(tmp_path) == []


def test_mcap_log_interrupted_is_readable_too(tmp_path: Path,
                                              umask: Callable[[int], None]) -> None:
    from pinstt.sim.mcap_log import McapLog, interrupted_path

    umask(0o027)
    target = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt):
        with McapLog(target, metadata={}) as log:
            log.write("/x", 0.0, {"x": 1.0})
            raise KeyboardInterrupt
    assert not target.exists()
    assert mode_of(interrupted_path(target)) == 0o640
    assert leftovers(tmp_path) == []


# ----------------------------------------------------------------------------------------
# JSON artifacts


def test_json_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "certificate.json"
    data = {"meta": make_meta("certificate", {}), "passed": True}
    write_json(path, data)
    assert read_json(path, "certificate") == data
    assert path.read_text().endswith("\n")


def test_read_json_missing(tmp_path: Path) -> None:
    with pytest.raises(ArtifactError, match=r"certificate\.json: no such certificate artifact"):
        read_json(tmp_path / "certificate.json", "certificate")


def test_read_json_corrupt_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "certificate.json"
    path.write_text('{\n  "meta": {},\n  "passed": tru\n}\n')
    with pytest.raises(ArtifactError, match=r"certificate\.json:3: not valid JSON"):
        read_json(path, "certificate")


@pytest.mark.parametrize("content", ["[1, 2]", '{"passed": true}', '{"meta": 3}'])
def test_read_json_without_provenance(tmp_path: Path, content: str) -> None:
    path = tmp_path / "certificate.json"
    path.write_text(content)
    with pytest.raises(ArtifactError, match="not a pinstt artifact"):
        read_json(path, "certificate")


def test_read_json_refuses_unknown_version(tmp_path: Path) -> None:
    path = tmp_path / "certificate.json"
    write_json(path, {"meta": {**make_meta("certificate", {}), "format_version": 999}})
    with pytest.raises(ArtifactError, match="certificate format version 999 is not supported"):
        read_json(path, "certificate")
