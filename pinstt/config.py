"""Case settings: ``specs/<case>.yaml`` beside ``specs/<case>.stl``, validated on load.

The file is checked against a JSON Schema (unknown keys, types, ranges) and then for
cross-field rules; every error names the file and the key path. Defaults fill what a case
leaves out, so a case file states only what differs (see docs/case-settings.md).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema
import yaml

from pinstt.errors import ConfigError

_NUM = {"type": "number"}
_POS = {"type": "number", "exclusiveMinimum": 0}
_NONNEG = {"type": "number", "minimum": 0}
_VEC = {"oneOf": [_POS, {"type": "array", "items": _POS, "minItems": 1}]}
_VEC0 = {"oneOf": [_NONNEG, {"type": "array", "items": _NONNEG, "minItems": 1}]}
_POINT = {"type": "array", "items": _NUM, "minItems": 1}


def _obj(props: dict[str, Any], required: tuple[str, ...] = ()) -> dict[str, Any]:
    return {"type": "object", "properties": props, "required": list(required),
            "additionalProperties": False}


SCHEMA: dict[str, Any] = _obj({
    "spec": {"type": "string"},
    "description": {"type": "string"},
    "system": _obj({
        "model": {"enum": ["double_integrator", "multi_agent", "franka"]},
        "dim": {"type": "integer", "minimum": 1},
        "agents": {"type": "integer", "minimum": 1},
        "velocity_limit": _VEC,
        "acceleration_limit": _VEC,
        "torque_limit": _VEC,
        "disturbance_bound": _VEC0,
        "initial_state": _POINT,
        "initial_velocity": _POINT,
        "initial_joints": _POINT,
        "substeps": {"type": "integer", "minimum": 1},
        "integrator": {"enum": ["euler", "rk4"]},
        "armature": _VEC0,
        "workspace": {"type": "array", "items": {"type": "array", "items": _NUM,
                                                  "minItems": 2, "maxItems": 2}},
    }, ("model", "initial_state")),
    "tube": _obj({
        "L_c": _POS, "L_r": _POS, "r_min": _POS, "r_max": _POS,
        "width": {"type": "integer", "minimum": 1}, "depth": {"type": "integer", "minimum": 1},
        "activation": {"enum": ["tanh", "silu"]},
        "robustness": {"enum": ["interval", "sampled"]},
        "grid_spacing": _POS, "delta": _NONNEG, "start_margin": _NONNEG,
        "rate_margin": {"type": "number", "minimum": 0, "exclusiveMaximum": 1},
        "float_tolerance": _NONNEG,
        "eta_hat": {"oneOf": [{"const": "paper"}, _NONNEG]},
        "directions": {"type": "integer", "minimum": 1},
        "fractions": {"type": "integer", "minimum": 1},
    }, ("L_c", "L_r")),
    "training": _obj({
        "optimizer": {"enum": ["adam"]},
        "learning_rate": _POS,
        "max_epochs": {"type": "integer", "minimum": 1},
        "patience": {"type": "integer", "minimum": 1},
        "seed": {"type": "integer"},
        "threads": {"type": "integer", "minimum": 1},
        "dtype": {"enum": ["float32", "float64"]},
        "soft_temperature": _NONNEG,
        "soft_decay": {"type": "number", "exclusiveMinimum": 0, "maximum": 1},
        "weights": _obj({k: _NONNEG for k in ("radius", "robustness", "speed", "radius_rate",
                                               "start")}),
        # the string 'plan' (the planner's path) or timed waypoints; if/else, not oneOf, so that
        # an error in the waypoints is reported as such
        "warm_start": {"if": {"type": "string"}, "then": {"const": "plan"}, "else": _obj({
            "epochs": {"type": "integer", "minimum": 0}, "radius": _POS, "learning_rate": _POS,
            "timescale": _POS,
            "waypoints": {"type": "array", "minItems": 1, "items": _obj({
                "t": _NONNEG, "at": {"type": ["string", "array"]},
                "formation": _obj({"centre": _POINT, "scale": _POS}, ("centre",)),
                "hold": _NONNEG, "stop": {"type": "boolean"}}, ("t",))},
        }, ("waypoints",))},  # pinstt/tube/warm_start.py
    }),
    "controller": _obj({
        "psi": _obj({"kind": {"type": "string"}, "gain": _POS}),
        "p_v": _VEC, "q_v": _VEC, "mu_v": _VEC0, "a_r_bar": _VEC0,
        "velocity_limit": _VEC,
        "agent_radius": {"enum": ["shared", "joint_inner"]},
        # the arm's task-space controller (pinstt/systems/franka_control.py)
        "v_bar": _POS, "speed_fraction": {"type": "number", "exclusiveMinimum": 0, "maximum": 1},
        "dls_damping": _NONNEG, "nullspace_gain": _NONNEG, "nullspace_speed": _NONNEG,
        "q_rest": _POINT,
    }),
    "simulation": _obj({"dt": _POS, "rollouts": {"type": "integer", "minimum": 1}}),
    "scenarios": {"type": "object", "additionalProperties": {"type": "object"}},
    "plan": {"type": "object"},  # checked by pinstt/plan/settings.py
}, ("system", "tube"))

DEFAULTS: dict[str, Any] = {
    "tube": {"r_min": 0.05, "width": 32, "depth": 2, "activation": "tanh",
             "robustness": "interval", "grid_spacing": 0.05, "delta": 0.01, "start_margin": 0.01,
             "rate_margin": 0.1, "float_tolerance": 1e-5, "directions": 8, "fractions": 3},
    "training": {"optimizer": "adam", "learning_rate": 0.03, "max_epochs": 5000, "patience": 400,
                 "seed": 0, "threads": 1, "dtype": "float32",
                 "soft_temperature": 0.25, "soft_decay": 0.98,
                 "weights": {"radius": 1.0, "robustness": 1.0, "speed": 1.0, "radius_rate": 1.0,
                             "start": 1.0}},
    "controller": {"psi": {"kind": "tanh_cubic", "gain": 5.0}, "p_v": 0.4, "q_v": 0.002,
                   "mu_v": 2.0, "a_r_bar": 2.5},
    "simulation": {"dt": 0.01, "rollouts": 1},
    "scenarios": {"nominal": {"disturbance": "none"}},
}


@dataclass(frozen=True)
class CaseConfig:
    """A validated case: the raw (defaults-filled) settings plus where they came from."""

    path: Path
    name: str
    spec_path: Path
    data: dict[str, Any]

    @property
    def system(self) -> dict[str, Any]:
        return self.data["system"]

    @property
    def tube(self) -> dict[str, Any]:
        return self.data["tube"]

    @property
    def training(self) -> dict[str, Any]:
        return self.data["training"]

    @property
    def controller(self) -> dict[str, Any]:
        return self.data["controller"]

    @property
    def simulation(self) -> dict[str, Any]:
        return self.data["simulation"]

    @property
    def scenarios(self) -> dict[str, Any]:
        return self.data["scenarios"]


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _key_path(err: jsonschema.ValidationError) -> str:
    return ".".join(str(p) for p in err.absolute_path) or "(top level)"


def load_case(path: str | Path, *, overrides: dict[str, Any] | None = None) -> CaseConfig:
    """Load and validate a case settings file; ``overrides`` (nested dict) win over the file."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such case settings file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark else str(path)
        raise ConfigError(f"{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping of settings (system:, tube:, ...)")
    if overrides:
        raw = _merge(raw, overrides)
    errors = sorted(jsonschema.Draft202012Validator(SCHEMA).iter_errors(raw),
                    key=lambda e: list(map(str, e.absolute_path)))
    if errors:
        lines = [f"{path}: key '{_key_path(e)}': {e.message}" for e in errors[:10]]
        raise ConfigError("invalid case settings\n" + "\n".join(lines))
    data = _merge(DEFAULTS, raw)
    # sections a case states whole: its own scenario list, its own Psi (whose default gain
    # depends on the kind), and for the arm the controller's own tuned defaults
    if "scenarios" in raw:
        data["scenarios"] = copy.deepcopy(raw["scenarios"])
    psi = raw.get("controller", {}).get("psi")
    if psi is not None:
        data["controller"]["psi"] = {"kind": DEFAULTS["controller"]["psi"]["kind"], **psi}
    if raw["system"].get("model") == "franka":
        data["controller"] = _merge({"psi": DEFAULTS["controller"]["psi"]}, raw.get("controller", {}))
    spec_path = path.parent / data.get("spec", path.with_suffix(".stl").name)
    case = CaseConfig(path=path, name=path.stem, spec_path=spec_path, data=data)
    _cross_checks(case)
    return case


def _cross_checks(case: CaseConfig) -> None:
    tube, path = case.tube, case.path
    if tube.get("r_max") is not None and tube["r_max"] <= tube["r_min"]:
        raise ConfigError(f"{path}: key 'tube.r_max' ({tube['r_max']}) must exceed tube.r_min "
                          f"({tube['r_min']})")
    for name, scenario in case.scenarios.items():
        kind = scenario.get("disturbance", "none")
        if kind not in ("none", "random", "worst_case"):
            raise ConfigError(f"{path}: key 'scenarios.{name}.disturbance': unknown kind {kind!r}; "
                              "expected none, random or worst_case (payloads: mass_ratio for the "
                              "point-mass models, payload_mass for the arm)")


def per_axis(value: Any, n: int, key: str, path: Path) -> list[float]:
    """A scalar or length-n list setting as a list of n floats."""
    if isinstance(value, (int, float)):
        return [float(value)] * n
    if len(value) == 1:
        return [float(value[0])] * n
    if len(value) != n:
        raise ConfigError(f"{path}: key '{key}' has {len(value)} entries, expected 1 or {n}")
    return [float(v) for v in value]
