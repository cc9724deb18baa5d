"""Case settings (specs/<case>.yaml): validation messages name the file and the key."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from pinstt.case.config import DEFAULTS, SCHEMA, load_case, per_axis
from pinstt.commands.cli import main
from pinstt.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
MINIMAL = "system: {model: double_integrator, initial_state: [0, 0]}\ntube: {L_c: 1, L_r: 0.5}\n"


def write(tmp_path: Path, text: str, name: str = "task.yaml") -> Path:
    """A settings file with ``text`` in ``tmp_path``."""
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(path: Path) -> str:
    """The ConfigError message of loading ``path``."""
    with pytest.raises(ConfigError) as err:
        load_case(path)
    return str(err.value)


@pytest.mark.parametrize("path", sorted(SPECS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_case_files_are_valid(path: Path) -> None:
    case = load_case(path)
    assert case.name == path.stem
    assert case.spec_path.exists(), f"{path} names a spec that does not exist"
    assert case.scenarios, "every case has at least one scenario"


def test_defaults_fill_what_the_file_leaves_out(tmp_path: Path) -> None:
    case = load_case(write(tmp_path, MINIMAL))
    assert case.tube["L_c"] == 1 and case.tube["L_r"] == 0.5
    for section in ("training", "controller", "simulation", "scenarios"):
        for key, value in DEFAULTS[section].items():  # plus the derived keys (test_derived.py)
            assert case.data[section][key] == value
    for key, value in DEFAULTS["tube"].items():
        assert case.tube[key] == value
    assert case.spec_path == tmp_path / "task.stl"


def test_file_values_win_over_defaults_and_merge_nested(tmp_path: Path) -> None:
    text = MINIMAL + "training:\n  seed: 3\n  weights: {speed: 4}\ncontroller: {psi: {gain: 2}}\n"
    case = load_case(write(tmp_path, text))
    assert case.training["seed"] == 3
    assert case.training["soft_decay"] == DEFAULTS["training"]["soft_decay"]
    assert case.training["weights"]["speed"] == 4
    assert case.training["weights"]["radius"] == DEFAULTS["training"]["weights"]["radius"]
    assert case.controller["psi"] == {"kind": "tanh_cubic", "gain": 2}


def test_defaults_are_not_shared_between_cases(tmp_path: Path) -> None:
    a = load_case(write(tmp_path, MINIMAL, "a.yaml"))
    a.training["weights"]["speed"] = 99.0
    b = load_case(write(tmp_path, MINIMAL, "b.yaml"))
    assert b.training["weights"]["speed"] == DEFAULTS["training"]["weights"]["speed"]


def test_overrides_win_over_the_file(tmp_path: Path) -> None:
    case = load_case(write(tmp_path, MINIMAL), overrides={"tube": {"L_c": 2.5}})
    assert case.tube["L_c"] == 2.5 and case.tube["L_r"] == 0.5


def test_spec_key_is_relative_to_the_settings_file(tmp_path: Path) -> None:
    case = load_case(write(tmp_path, "spec: other.stl\n" + MINIMAL))
    assert case.spec_path == tmp_path / "other.stl"


def test_defaults_satisfy_the_schema(tmp_path: Path) -> None:
    """Every default is a valid value of its key (a case may state it explicitly)."""
    text = yaml.safe_dump({**yaml.safe_load(MINIMAL),
                           **{k: v for k, v in DEFAULTS.items() if k != "tube"},
                           "tube": {**DEFAULTS["tube"], "L_c": 1, "L_r": 0.5}})
    load_case(write(tmp_path, text))


def test_every_section_refuses_unknown_keys() -> None:
    def walk(schema: dict, where: str) -> None:
        if schema.get("type") == "object" and "properties" in schema:
            assert schema.get("additionalProperties") is False, where
            for key, sub in schema["properties"].items():
                walk(sub, f"{where}.{key}")

    walk(SCHEMA, "(top level)")


# ----------------------------------------------------------------------------------------
# errors name the file and the key


@pytest.mark.parametrize("text, key, words", [
    (MINIMAL + "tubes: {}\n", "tubes", "is not a setting; did you mean 'tube'?"),
    (MINIMAL.replace("L_r: 0.5", "L_r: 0.5, L_cc: 2"), "tube.L_cc", "did you mean 'L_c'?"),
    (MINIMAL + "training: {max_epoch: 10}\n", "training.max_epoch",
     "did you mean 'max_epochs'?"),
    (MINIMAL + "controller: {psi: {kind: tanh, gian: 1}}\n", "controller.psi.gian",
     "did you mean 'gain'?"),
    (MINIMAL + "zzz: 1\n", "zzz", "is not a setting (the settings at the top level: "),
])
def test_unknown_key(tmp_path: Path, text: str, key: str, words: str) -> None:
    path = write(tmp_path, text)
    message = error_of(path)
    assert f"{path}: key '{key}'" in message
    assert words in message


@pytest.mark.parametrize("text, key, words", [
    (MINIMAL.replace("L_c: 1", "L_c: fast"), "tube.L_c", "'fast' is not of type 'number'"),
    (MINIMAL.replace("L_c: 1", "L_c: -1"), "tube.L_c", "less than or equal to the minimum of 0"),
    (MINIMAL + "training: {max_epochs: 2.5}\n", "training.max_epochs", "not of type 'integer'"),
    (MINIMAL.replace("L_r: 0.5}", "L_r: 0.5, width: 2.5}"), "tube.width", "not of type 'integer'"),
    (MINIMAL.replace("L_r: 0.5}", "L_r: 0.5, activation: relu}"), "tube.activation",
     "'relu' is not one of"),
    (MINIMAL.replace("double_integrator", "unicycle"), "system.model", "'unicycle' is not one of"),
    (MINIMAL.replace("initial_state: [0, 0]", "initial_state: 3"), "system.initial_state",
     "not of type 'array'"),
    (MINIMAL + "simulation: {dt: 0}\n", "simulation.dt", "less than or equal to the minimum"),
    ("tube: {L_c: 1, L_r: 1}\n", "(top level)", "'system' is a required property"),
    ("system: {model: double_integrator}\ntube: {L_c: 1, L_r: 1}\n", "system",
     "'initial_state' is a required property"),
])
def test_wrong_type_or_range(tmp_path: Path, text: str, key: str, words: str) -> None:
    path = write(tmp_path, text)
    message = error_of(path)
    assert f"{path}: key '{key}'" in message
    assert words in message


def test_several_errors_are_reported_together(tmp_path: Path) -> None:
    path = write(tmp_path, MINIMAL.replace("L_c: 1", "L_c: fast") + "extra: 1\n")
    message = error_of(path)
    assert "key 'tube.L_c'" in message and "key 'extra' is not a setting" in message


@pytest.mark.parametrize("text, line", [
    ("system:\n  model: double_integrator\ntube:\n  L_c: [1, 2\n  L_r: 1\n", 5),
    ("system:\n  model: double_integrator\n   initial_state: [0]\n", 3),
    ("system:\n\tmodel: double_integrator\n", 2),
])
def test_bad_yaml_names_the_line(tmp_path: Path, text: str, line: int) -> None:
    path = write(tmp_path, text)
    message = error_of(path)
    assert re.match(rf"{re.escape(str(path))}:{line}:\d+: not valid YAML \(", message), message


@pytest.mark.parametrize("text", ["", "- system\n- tube\n", "just words\n"])
def test_not_a_mapping(tmp_path: Path, text: str) -> None:
    path = write(tmp_path, text)
    assert error_of(path).startswith(f"{path}: expected a mapping of settings")


def test_missing_file(tmp_path: Path) -> None:
    assert error_of(tmp_path / "nope.yaml") == f"{tmp_path / 'nope.yaml'}: no such case settings file"


def test_r_max_must_exceed_r_min(tmp_path: Path) -> None:
    path = write(tmp_path, MINIMAL.replace("L_r: 0.5", "L_r: 0.5, r_max: 0.01"))
    message = error_of(path)
    assert message.startswith(f"{path}: key 'tube.r_max' (0.01) must exceed tube.r_min (0.05)")


def test_unknown_disturbance_kind(tmp_path: Path) -> None:
    path = write(tmp_path, MINIMAL + "scenarios: {gusty: {disturbance: tornado}}\n")
    message = error_of(path)
    assert message.startswith(f"{path}: key 'scenarios.gusty.disturbance': unknown kind 'tornado'")


def test_cli_reports_settings_errors_without_traceback(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "task.stl").write_text("signal x, y\nhorizon 1\nspec x >= 0\n")
    path = write(tmp_path, MINIMAL.replace("L_c: 1", "L_c: fast"))
    assert main(["sample", "--case", str(path), "-o", str(tmp_path / "c.npz")]) == 2
    err = capsys.readouterr().err
    assert f"pinstt sample: invalid case settings\n{path}: key 'tube.L_c'" in err
    assert "Traceback" not in err
    assert not (tmp_path / "c.npz").exists()


# ----------------------------------------------------------------------------------------
# per_axis


def test_per_axis_broadcasts_a_scalar() -> None:
    assert per_axis(2, 3, "system.velocity_limit", Path("c.yaml")) == [2.0, 2.0, 2.0]
    assert per_axis(0.5, 1, "k", Path("c.yaml")) == [0.5]


def test_per_axis_takes_a_list_of_n() -> None:
    values = per_axis([1, 2.5, 3], 3, "system.velocity_limit", Path("c.yaml"))
    assert values == [1.0, 2.5, 3.0] and all(isinstance(v, float) for v in values)


@pytest.mark.parametrize("value", [[1, 2], [1, 2, 3, 4]])
def test_per_axis_wrong_length_names_key_and_file(value: list[int]) -> None:
    with pytest.raises(ConfigError) as err:
        per_axis(value, 3, "controller.p_v", Path("specs/quad.yaml"))
    assert str(err.value) == (f"specs/quad.yaml: key 'controller.p_v' has {len(value)} entries, "
                              "expected 1 or 3")


def test_per_axis_one_element_list_broadcasts() -> None:
    assert per_axis([2], 3, "controller.p_v", Path("c.yaml")) == [2.0, 2.0, 2.0]
