"""Planner speed on the shipped cases: solve time, segments, robustness of the sampled plan.

    python benchmarks/plan_speed.py [--time-limit 20] [case ...]

One HiGHS thread. Cases the encoding cannot express are listed with the reason.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pinstt.errors import PinsttError  # noqa: E402
from pinstt.pipeline.preflight import load_case_and_spec  # noqa: E402
from pinstt.plan.search import plan  # noqa: E402

CASES = ["stlcg-1", "stlcg-2", "stlfrag-1", "stlfrag-2", "quadrotor", "omnibot", "formation",
         "franka"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cases", nargs="*", default=CASES)
    parser.add_argument("--time-limit", type=float, default=20.0)
    args = parser.parse_args()
    print(f"{'case':<11} {'dim':>3} {'result':<10} {'time s':>7} {'segments':>8} "
          f"{'floor':>7} {'robustness':>10} {'solves':>6}  note")
    for name in args.cases:
        case, spec = load_case_and_spec(ROOT / "specs" / f"{name}.yaml")
        start = time.perf_counter()
        try:
            result = plan(spec, case, overrides={"time_limit": args.time_limit})
        except PinsttError as exc:
            attempts = getattr(exc, "attempts", [])
            kind = {3: "infeasible", 6: "no plan"}.get(exc.exit_code, "refused")
            note = str(exc).splitlines()[0][:90] if kind == "refused" else \
                f"largest tried: {max((a.segments for a in attempts), default=0)} segments"
            print(f"{name:<11} {spec.layout.dim:>3} {kind:<10} {time.perf_counter() - start:>7.2f} "
                  f"{'-':>8} {'-':>7} {'-':>10} {len(attempts):>6}  {note}")
            continue
        print(f"{name:<11} {spec.layout.dim:>3} {'plan':<10} {result.seconds:>7.2f} "
              f"{result.segments:>8} {result.floor:>7.4f} {result.robustness:>+10.4f} "
              f"{len(result.attempts):>6}  peak |v| {result.peak_velocity.max():.3g}, "
              f"|a| {result.peak_acceleration.max():.3g}")


if __name__ == "__main__":
    main()
