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

from pinstt.case.robots import ROBOTS, robot
from pinstt.errors import ConfigError
from pinstt.files.settings import check_numbers, read_yaml
from pinstt.util.suggest import did_you_mean

_NUM = {"type": "number"}
_POS = {"type": "number", "exclusiveMinimum": 0}
_NONNEG = {"type": "number", "minimum": 0}
_VEC = {"oneOf": [_POS, {"type": "array", "items": _POS, "minItems": 1}]}
_VEC0 = {"oneOf": [_NONNEG, {"type": "array", "items": _NONNEG, "minItems": 1}]}
_POINT = {"type": "array", "items": _NUM, "minItems": 1}


def _count(low: int, high: int) -> dict[str, Any]:
    """An integer setting in [low, high] (the caps keep a typo from allocating without bound)."""
    return {"type": "integer", "minimum": low, "maximum": high}


def _obj(props: dict[str, Any], required: tuple[str, ...] = ()) -> dict[str, Any]:
    return {"type": "object", "properties": props, "required": list(required),
            "additionalProperties": False}


SCHEMA: dict[str, Any] = _obj({
    "spec": {"type": "string"},
    "description": {"type": "string"},
    "system": _obj({
        "model": {"enum": list(ROBOTS)},
        "dim": _count(1, 64),
        "agents": _count(1, 256),
        "velocity_limit": _VEC,
        "acceleration_limit": _VEC,
        "torque_limit": _VEC,
        "disturbance_bound": _VEC0,
        "mass_ratio": {"oneOf": [_POS, {"type": "array", "items": _POS, "minItems": 2,
                                        "maxItems": 2}]},
        "initial_state": _POINT,
        "initial_velocity": _POINT,
        "initial_joints": _POINT,
        "substeps": _count(1, 1000),
        "integrator": {"enum": ["euler", "rk4"]},
        "armature": _VEC0,
        # the arm's model class (pinstt/systems/franka_proof.py)
        "payload_mass": {"oneOf": [_NONNEG, {"type": "array", "items": _NONNEG, "minItems": 2,
                                             "maxItems": 2}]},
        "payload_offset": _POINT,
        "damping": _NONNEG,
        "workspace": {"type": "array", "items": {"type": "array", "items": _NUM,
                                                  "minItems": 2, "maxItems": 2}},
        # the keys only one robot model reads (its declaration in pinstt/case/robots.py)
        **{k: v for r in ROBOTS.values() for k, v in r.schema.items()},
    }, ("model", "initial_state")),
    "tube": _obj({
        "L_c": _POS, "L_r": _POS, "r_min": _POS, "r_max": _POS,
        "width": _count(1, 1024), "depth": _count(1, 16),
        "activation": {"enum": ["tanh", "silu"]},
        "robustness": {"enum": ["interval", "sampled"]},
        "grid_spacing": _POS, "delta": _NONNEG, "start_margin": _NONNEG,
        "rate_margin": {"type": "number", "minimum": 0, "exclusiveMaximum": 1},
        "float_tolerance": _NONNEG,
        "eta_hat": {"oneOf": [{"const": "paper"}, _NONNEG]},
        "directions": _count(1, 4096),
        "fractions": _count(1, 4096),
    }),
    "training": _obj({
        "optimizer": {"enum": ["adam"]},
        "learning_rate": _POS,
        "max_epochs": _count(1, 10**7),
        "patience": _count(1, 10**7),
        "seed": _count(0, 2**32 - 1),
        "threads": _count(1, 256),
        "dtype": {"enum": ["float32", "float64"]},
        "soft_temperature": _NONNEG,
        "soft_decay": {"type": "number", "exclusiveMinimum": 0, "maximum": 1},
        "quick_attempt": {"type": "boolean"},
        "certify_rounds": _count(0, 1000),
        "weights": _obj({k: _NONNEG for k in ("radius", "robustness", "speed", "radius_rate",
                                               "start", "start_velocity", "tracking")}),
        # the string 'plan' (the planner's path) or timed waypoints; if/else, not oneOf, so that
        # an error in the waypoints is reported as such
        "warm_start": {"if": {"type": "string"}, "then": {"const": "plan"}, "else": _obj({
            "epochs": _count(0, 10**6), "radius": _POS, "learning_rate": _POS,
            "timescale": _POS,
            "waypoints": {"type": "array", "minItems": 1, "items": _obj({
                "t": _NONNEG, "at": {"type": ["string", "array"]},
                "formation": _obj({"centre": _POINT, "scale": _POS}, ("centre",)),
                "hold": _NONNEG, "stop": {"type": "boolean"}}, ("t",))},
        }, ("waypoints",))},  # pinstt/tube/warm_start.py
    }),
    "controller": _obj({
        "psi": _obj({"kind": {"type": "string"}, "gain": _POS}),
        "law": {"enum": ["feedforward", "paper"]},
        "kappa": {"type": "number", "exclusiveMinimum": 1},
        "p_v": _VEC, "q_v": _VEC, "mu_v": _VEC0, "a_r_bar": _VEC0,
        "velocity_limit": _VEC,
        "agent_radius": {"enum": ["shared", "joint_inner"]},
        # the arm's task-space controller (pinstt/systems/franka_control.py)
        "v_bar": _POS, "speed_fraction": {"type": "number", "exclusiveMinimum": 0, "maximum": 1},
        "dls_damping": _NONNEG, "nullspace_gain": _NONNEG, "nullspace_speed": _NONNEG,
        "q_rest": _POINT,
    }),
    "simulation": _obj({"dt": _POS, "rollouts": _count(1, 10**5)}),
    "scenarios": {"type": "object", "additionalProperties": {"type": "object"}},
    "plan": {"type": "object"},  # checked by pinstt/plan/settings.py
}, ("system",))

DEFAULTS: dict[str, Any] = {
    # L_c, L_r, grid_spacing, width, depth: derived from the limits and the spec on load
    # (pinstt/case/defaults.py)
    "tube": {"r_min": 0.05, "activation": "tanh",
             "robustness": "interval", "delta": 0.01, "start_margin": 0.01,
             "rate_margin": 0.1, "float_tolerance": 1e-3, "directions": 8, "fractions": 3},
    # max_epochs, patience: derived from the horizon on load; learning_rate, soft_temperature:
    # by whether training starts from a warm start (pinstt.case.defaults.schedule)
    "training": {"optimizer": "adam",
                 "seed": 0, "threads": 1, "dtype": "float32",
                 "soft_decay": 0.98, "quick_attempt": True, "certify_rounds": 8,
                 "weights": {"radius": 1.0, "robustness": 1.0, "speed": 1.0, "radius_rate": 1.0,
                             "start": 1.0}},
    "controller": {"psi": {"kind": "tanh_cubic", "gain": 5.0}, "law": "feedforward",
                   "kappa": 1.5},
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


def _messages(path: Path, err: jsonschema.ValidationError) -> list[str]:
    """A schema error as a user reads it: an unknown key gets the closest known one."""
    known = err.schema.get("properties") if isinstance(err.schema, dict) else None
    if err.validator == "additionalProperties" and isinstance(err.instance, dict) and known:
        where = ".".join(str(p) for p in err.absolute_path)
        out = []
        for key in sorted(set(err.instance) - set(known), key=str):
            name = f"{where}.{key}" if where else str(key)
            out.append(f"{path}: key '{name}' is not a setting{did_you_mean(str(key), known)} "
                       f"(the settings {'of ' + repr(where) if where else 'at the top level'}: "
                       f"{', '.join(sorted(known))})")
        return out
    return [f"{path}: key '{_key_path(err)}': {err.message}"]


def load_case(path: str | Path, *, overrides: dict[str, Any] | None = None) -> CaseConfig:
    """Load and validate a case settings file; ``overrides`` (nested dict) win over the file."""
    path = Path(path)
    raw = read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: expected a mapping of settings (system:, tube:, ...)")
    if overrides:
        raw = _merge(raw, overrides)
    check_numbers(raw, path)
    errors = sorted(jsonschema.Draft202012Validator(SCHEMA).iter_errors(raw),
                    key=lambda e: list(map(str, e.absolute_path)))
    if errors:
        lines = [line for e in errors[:10] for line in _messages(path, e)]
        raise ConfigError("invalid case settings\n" + "\n".join(lines))
    data = _merge(DEFAULTS, raw)
    # sections a case states whole: its own scenario list, its own Psi (whose default gain
    # depends on the kind), and for the arm the controller's own tuned defaults
    if "scenarios" in raw:
        data["scenarios"] = copy.deepcopy(raw["scenarios"])
    psi = raw.get("controller", {}).get("psi")
    if psi is not None:
        data["controller"]["psi"] = {"kind": DEFAULTS["controller"]["psi"]["kind"], **psi}
    if not robot(raw["system"].get("model")).point_mass:
        data["controller"] = _merge({"psi": DEFAULTS["controller"]["psi"]}, raw.get("controller", {}))
    _default_funnel(data)
    spec_name = data.get("spec", path.with_suffix(".stl").name)
    if not spec_name.strip() or "\0" in spec_name:
        raise ConfigError(f"{path}: key 'spec': {spec_name!r} names no file; give the .stl "
                          f"file (e.g. spec: {path.with_suffix('.stl').name}) or leave the key "
                          "out for the .stl beside the settings")
    if not spec_name.lower().endswith(".stl"):  # never parse (and quote) another kind of file
        raise ConfigError(f"{path}: key 'spec': {spec_name[:80]!r} is not a .stl spec file; "
                          "give the task's .stl file")
    spec_path = path.parent / spec_name
    from pinstt.case.defaults import derive_defaults

    derive_defaults(data, spec_path, path)
    case = CaseConfig(path=path, name=path.stem, spec_path=spec_path, data=data)
    _cross_checks(case)
    return case


#: the default funnel's width in control steps of the largest velocity change: one zero-order-
#: hold step moves e_v by at most (taubar / m_lo + wbar + abar_r) dt, so a funnel a few such steps
#: wide can be held between samples, and a narrow one keeps the proven |dv_r/dt| small
FUNNEL_STEPS = 3.0


def _default_funnel(data: dict[str, Any]) -> None:
    """Fill controller p_v, q_v, mu_v the case leaves out: a constant funnel of FUNNEL_STEPS
    steps of the largest one-step velocity change (point-mass models only; the arm keeps its own
    controller defaults)."""
    system, ctrl = data["system"], data["controller"]
    if not robot(system.get("model")).point_mass or "acceleration_limit" not in system:
        return
    import numpy as np

    def biggest(value: Any, default: float) -> float:
        arr = np.atleast_1d(np.asarray(value if value is not None else default, dtype=float))
        return float(np.max(arr)) if arr.size else default

    ratio = np.atleast_1d(np.asarray(system.get("mass_ratio", 1.0), dtype=float))
    m_lo = min(1.0, float(np.min(ratio))) if ratio.size else 1.0
    step = (biggest(system["acceleration_limit"], 1.0) / max(m_lo, 1e-12)
            + biggest(system.get("disturbance_bound"), 0.0)) * float(data["simulation"]["dt"])
    width = float(f"{FUNNEL_STEPS * step:.3g}")
    ctrl.setdefault("p_v", width)
    ctrl.setdefault("q_v", min(width, float(np.min(np.atleast_1d(ctrl["p_v"])))))
    ctrl.setdefault("mu_v", 0.0)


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
