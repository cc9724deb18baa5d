"""The shipped cases as built: stage times, certificate, tracking verdict and every simulated run.

Reads what ``snakemake --cores 2 all artifacts/narrow-passage/verified.onnx`` left under
``artifacts/<case>/`` (the rules' benchmark files, certificate.json, sim/<scenario>.json) and
prints one Markdown row per case; nothing is rebuilt or rerun.

    python benchmarks/shipped_cases.py [--artifacts artifacts] [case ...]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pinstt.baselines.ours import stage_seconds  # noqa: E402
CASES = ["quadrotor", "stlcg-1", "stlcg-2", "stlfrag-1", "stlfrag-2", "omnibot", "formation",
         "franka", "narrow-passage", "two-link"]
HEADER = ("| case | plan s | train s | verify s | STL margin (m) | tracking | proven max "
          "\\|dv_r/dt\\| | scenarios | tube exits | min tube margin (m) | max \\|u\\|/ū | "
          "funnel exits |")


def _fmt(x: float | None, spec: str = ".2f") -> str:
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def tracking_cell(cert: dict[str, Any]) -> tuple[str, str]:
    """('PROVEN' or 'not proven: <check> by <x>, ...', the proven abar_r or '–')."""
    tracking = cert.get("tracking") or {}
    if tracking.get("proven"):
        a_r = tracking.get("a_r_bar_proven")
        peak = max(a_r) if isinstance(a_r, list) else a_r
        return "PROVEN", _fmt(peak, ".3g")
    short = [f"{c['name']} by {-c['margin']:.3g}" for c in cert.get("checks", [])
             if c.get("part") == "tracking" and not c.get("passed")
             and isinstance(c.get("margin"), (int, float)) and math.isfinite(c["margin"])]
    unproven = [c["name"] for c in cert.get("checks", []) if c.get("part") == "tracking"
                and not c.get("passed") and not (isinstance(c.get("margin"), (int, float))
                                                 and math.isfinite(c["margin"]))]
    return "not proven: " + ", ".join(short + [f"{n} (no bound)" for n in unproven]), "–"


def stl_margin(cert: dict[str, Any]) -> float | None:
    """The STL check's margin (the tube's worst-case robustness minus delta)."""
    for c in cert.get("checks", []):
        if c.get("name") == "stl":
            return float(c["margin"])
    return None


def row(folder: Path) -> str:
    """The case's table row, from its artifacts."""
    name = folder.name
    cert_path = folder / "certificate.json"
    if not cert_path.exists():
        return f"| {name} | (not built: no {cert_path}) |"
    cert = json.loads(cert_path.read_text())
    verdict, a_r = tracking_cell(cert)
    runs = sorted((folder / "sim").glob("*.json")) if (folder / "sim").exists() else []
    scen, exits, margins, u_max, funnel = [], 0, [], [], 0
    for run in runs:
        s = json.loads(run.read_text())["summary"]
        scen.append(run.stem)
        exits += int(s["tube"]["exits"])
        margins.append(float(s["tube"]["min_margin"]))
        u_max.append(float(s["input"]["max_abs_over_limit"]))
        funnel += int(s["funnel"]["rollouts_outside"])
    sims = ((" / ".join(scen), str(exits), _fmt(min(margins), ".3f"),
             " / ".join(f"{u:.2f}" for u in u_max), str(funnel)) if runs
            else ("(not simulated here)", "", "", "", ""))
    seconds = stage_seconds(folder.name, folder.parent)
    times = [_fmt(seconds.get(s)) for s in ("plan", "train", "verify")]
    return "| " + " | ".join([name, *times, _fmt(stl_margin(cert), "+.3f"), verdict, a_r,
                              *sims]) + " |"


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--artifacts", type=Path, default=ROOT / "artifacts")
    parser.add_argument("cases", nargs="*", default=CASES)
    args = parser.parse_args()
    print(HEADER)
    print("|" + "---|" * HEADER.count(" | ") + "---|")
    for case in args.cases:
        print(row(args.artifacts / case))


if __name__ == "__main__":
    main()
