"""Sweeps: cases x seeds x (L_c, L_r) variants with Monte Carlo batches, and their results table.

A sweep file (config/sweep.yaml) lists what to vary; each variant is a case of its own, with a
settings file derived from the base case (``pinstt derive``) at
``artifacts/sweep/<variant>/<variant>.yaml`` beside a copy of its spec, so that every stage, by
hand or by the workflow, reads one plain settings file and records its exact provenance. The
Monte Carlo campaign is split into ``batches`` scenarios ``mc-<k>`` (one simulation job each,
``rollouts`` rollouts, seed ``seed + k``). `pinstt sweep-report` collects one row per variant.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jsonschema

from pinstt.errors import ConfigError
from pinstt.files.settings import read_yaml

#: where the workflow puts a sweep's variants (artifacts/sweep/<variant>/...)
SWEEP_ROOT = Path("artifacts/sweep")
#: the stages whose benchmark times add up to the synthesis time of a tube
SYNTHESIS_STAGES = ("plan", "sample", "train", "verify", "export")

_NUMBER = {"type": "number", "exclusiveMinimum": 0}
SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "cases": {"type": "array", "minItems": 1, "uniqueItems": True,
                  "items": {"type": "string", "pattern": "^[A-Za-z0-9_.-]+$"}},
        "seeds": {"type": "array", "minItems": 1, "uniqueItems": True,
                  "items": {"type": "integer", "minimum": 0, "maximum": 2**32 - 1}},
        "lipschitz": {"type": "array", "minItems": 1,
                      "items": {"type": "array", "items": _NUMBER, "minItems": 2, "maxItems": 2}},
        "monte_carlo": {"type": "object", "properties": {
            "scenario": {"oneOf": [{"type": "string"},
                                   {"type": "object", "additionalProperties": {"type": "string"}}]},
            "batches": {"type": "integer", "minimum": 1, "maximum": 1000},
            "rollouts": {"type": "integer", "minimum": 1, "maximum": 100000},
        }, "required": ["scenario", "batches", "rollouts"], "additionalProperties": False},
    },
    "required": ["cases", "seeds", "lipschitz"],
    "additionalProperties": False,
}


@dataclass(frozen=True)
class Variant:
    """One case of a sweep: a base case with its own training seed and (L_c, L_r)."""

    base: str
    seed: int
    L_c: float
    L_r: float

    @property
    def name(self) -> str:
        """The variant's case name, e.g. ``quadrotor-s0-Lc1-Lr0.5`` (its folder and file stem)."""
        return f"{self.base}-s{self.seed}-Lc{self.L_c:g}-Lr{self.L_r:g}"

    @property
    def case(self) -> str:
        """The workflow's case id of the variant (artifacts/<case>/...)."""
        return f"sweep/{self.name}"


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: its variants and the Monte Carlo split."""

    path: Path
    variants: tuple[Variant, ...]
    mc_scenarios: dict[str, str]  # base case -> the scenario replicated into batches
    batches: int
    rollouts: int

    def variant(self, name: str) -> Variant:
        """The variant called ``name``; ConfigError naming the sweep file otherwise."""
        for v in self.variants:
            if v.name == name:
                return v
        raise ConfigError(f"{self.path}: no variant '{name}' in this sweep")

    def batch_names(self) -> list[str]:
        """The Monte Carlo scenarios each variant simulates: mc-0, mc-1, ..."""
        return [f"mc-{k}" for k in range(self.batches)]


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file; every error is a ConfigError naming the file and key."""
    path = Path(path)
    raw = read_yaml(path)
    errors = sorted(jsonschema.Draft202012Validator(SCHEMA).iter_errors(raw),
                    key=lambda e: list(map(str, e.absolute_path)))
    if errors:
        where = lambda e: ".".join(map(str, e.absolute_path)) or "(top level)"  # noqa: E731
        raise ConfigError("invalid sweep\n" + "\n".join(
            f"{path}: key '{where(e)}': {e.message}" for e in errors[:10]))
    variants = tuple(Variant(case, int(seed), float(lc), float(lr)) for case in raw["cases"]
                     for seed in raw["seeds"] for lc, lr in raw["lipschitz"])
    names = [v.name for v in variants]
    if len(set(names)) != len(names):
        raise ConfigError(f"{path}: key 'lipschitz': two (L_c, L_r) pairs give the same variant")
    mc = raw.get("monte_carlo") or {"scenario": {}, "batches": 0, "rollouts": 1}
    scenario = mc["scenario"]
    per_case = {c: scenario for c in raw["cases"]} if isinstance(scenario, str) else dict(scenario)
    if mc["batches"] and set(per_case) != set(raw["cases"]):
        missing = sorted(set(raw["cases"]) - set(per_case))
        raise ConfigError(f"{path}: key 'monte_carlo.scenario': no scenario for "
                          f"{', '.join(missing) or 'a case not in cases'}")
    return Sweep(path, variants, per_case, int(mc["batches"]), int(mc["rollouts"]))


def overrides(sweep: Sweep, variant: Variant, base_scenarios: dict[str, Any]) -> list[str]:
    """The ``pinstt derive --set`` assignments that make ``variant`` from its base case."""
    sets = [f"training.seed={variant.seed}", f"tube.L_c={variant.L_c!r}",
            f"tube.L_r={variant.L_r!r}"]
    if sweep.batches:
        name = sweep.mc_scenarios[variant.base]
        if name not in base_scenarios:
            raise ConfigError(f"{sweep.path}: key 'monte_carlo.scenario': case '{variant.base}' "
                              f"has no scenario '{name}' (known: {', '.join(base_scenarios)})")
        scenario = dict(base_scenarios[name])
        seed = int(scenario.get("seed", 0))
        sets.append(f"simulation.rollouts={sweep.rollouts}")
        for k, batch in enumerate(sweep.batch_names()):
            sets.append(f"scenarios.{batch}={json.dumps({**scenario, 'seed': seed + k})}")
    return sets


def benchmark_seconds(path: Path) -> float | None:
    """Wall seconds of one Snakemake benchmark file (its ``s`` column), None if absent."""
    from pinstt.errors import PinsttError
    from pinstt.files.inputs import JSON_LIMIT, read_text

    try:
        text = read_text(path, "benchmark file", limit=JSON_LIMIT)
        rows = list(csv.DictReader(io.StringIO(text), delimiter="\t"))
        return float(rows[-1]["s"]) if rows else None
    except (PinsttError, KeyError, ValueError, TypeError, csv.Error):
        return None


def _read_json(path: Path) -> dict[str, Any] | None:
    from pinstt.errors import PinsttError
    from pinstt.files.inputs import JSON_LIMIT, read_text

    try:
        data = json.loads(read_text(path, "JSON file", limit=JSON_LIMIT))
    except (PinsttError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) else None


def _failed_stage(folder: Path) -> str:
    """Which stage stopped a variant (its log is kept on failure), or where it was not built yet."""
    for stage, artifact in (("sample", "collocation.npz"), ("train", "tube.npz"),
                            ("verify", "certificate.json"), ("export", "verified.onnx")):
        if not (folder / artifact).exists():
            ran = (folder / "logs" / f"{stage}.log").exists()
            return f"failed at {stage}" if ran else f"not built from {stage} on"
    return "failed at simulate"


def variant_row(sweep: Sweep, variant: Variant, root: Path = SWEEP_ROOT) -> dict[str, Any]:
    """One results row: certified?, tracking proven?, synthesis time, margins, Monte Carlo."""
    folder = root / variant.name
    row: dict[str, Any] = {"variant": variant.name, "case": variant.base, "seed": variant.seed,
                           "L_c": variant.L_c, "L_r": variant.L_r}
    cert = _read_json(folder / "certificate.json")
    times = {s: benchmark_seconds(folder / "logs" / f"{s}.benchmark.tsv") for s in SYNTHESIS_STAGES}
    row["synthesis_s"] = round(sum(t for t in times.values() if t is not None), 2)
    row["train_s"] = times["train"]
    if cert is None:
        row.update(status=_failed_stage(folder), certified=False,
                   tracking_proven=False)
    else:
        checks = [c for c in cert.get("checks", []) if isinstance(c, dict)]
        tube = [c for c in checks if c.get("part") == "tube"]
        stl = next((c for c in tube if c.get("name") == "stl"), {})
        worst = min(tube, key=lambda c: c.get("margin", 0.0), default={})
        row.update(status="ok", certified=bool(cert.get("passed")),
                   tracking_proven=bool((cert.get("tracking") or {}).get("proven")),
                   stl_margin=stl.get("margin"), worst_tube_check=worst.get("name"),
                   worst_tube_margin=worst.get("margin"))
    runs = [_read_json(folder / "sim" / f"{b}.json") for b in sweep.batch_names()]
    summaries = [r["summary"] for r in runs if r and isinstance(r.get("summary"), dict)]
    if sweep.batches:
        row["mc_batches"] = f"{len(summaries)}/{sweep.batches}"
        if summaries:
            row.update(
                mc_rollouts=sum(s["rollouts"] for s in summaries),
                mc_satisfied=sum(s["stl"]["satisfied_count"] for s in summaries),
                mc_tube_exits=sum(s["tube"]["exits"] for s in summaries),
                mc_min_tube_margin=min(s["tube"]["min_margin"] for s in summaries),
                mc_max_u_ratio=max(s["input"]["max_abs_over_limit"] for s in summaries),
                mc_broken=sum(bool((s.get("guarantee") or {}).get("violated")) for s in summaries))
        elif row["status"] == "ok":
            row["status"] = "failed at simulate"
    return row


COLUMNS = ("variant", "case", "seed", "L_c", "L_r", "status", "certified", "tracking_proven",
           "synthesis_s", "train_s", "stl_margin", "worst_tube_check", "worst_tube_margin",
           "mc_batches", "mc_rollouts", "mc_satisfied", "mc_tube_exits", "mc_min_tube_margin",
           "mc_max_u_ratio", "mc_broken")


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def table_rows(rows: list[dict[str, Any]]) -> list[list[str]]:
    """Header and one line per variant, as strings (the columns any row has, in COLUMNS order)."""
    columns = [c for c in COLUMNS if any(c in r for r in rows)]
    return [columns] + [[_cell(r.get(c)) for c in columns] for r in rows]


def to_tsv(rows: list[dict[str, Any]]) -> str:
    """The results table as tab-separated text (one header line)."""
    return "".join("\t".join(line) + "\n" for line in table_rows(rows))


def to_text(rows: list[dict[str, Any]]) -> str:
    """The results table aligned for a terminal, with a one-line tally."""
    lines = table_rows(rows)
    widths = [max(len(line[i]) for line in lines) for i in range(len(lines[0]))]
    text = "\n".join("  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip()
                     for line in lines)
    certified = sum(bool(r.get("certified")) for r in rows)
    proven = sum(bool(r.get("tracking_proven")) for r in rows)
    return (f"{text}\n{len(rows)} variants: {certified} certified, {proven} with tracking "
            f"proven, {sum(r['status'] != 'ok' for r in rows)} failed or not built")
