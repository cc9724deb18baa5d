"""Sample + train wall time per case, interval vs sampled robustness (issue: tube synthesis).

For each case of the paper (Sec. 5, 6) that has settings in specs/, trains with ``--seeds`` seeds in
both modes and prints the median time of successful runs beside the paper's offline time
(GPU RTX 3080 Ti there; this machine's CPU here), plus how many sampled-mode tubes fail the
sound interval check of the certificate (the STL check of `pinstt verify`).

    python benchmarks/synthesis_speed.py [--seeds 3] [--cases quadrotor,stlcg-1]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import torch

from pinstt.case.config import load_case
from pinstt.certify.collocation import make_collocation
from pinstt.certify.verify import verify_tube
from pinstt.errors import InfeasibleError, NoTubeFoundError
from pinstt.stl import parse_file
from pinstt.tube.train import train

SPECS = Path(__file__).resolve().parents[1] / "specs"
# the paper's offline time (s) and the target (a quarter of it)
PAPER = {"omnibot": 51.41, "quadrotor": 5.284, "franka": 60.0, "formation": 59.5,
         "stlcg-1": 8.068, "stlcg-2": 3.785, "stlfrag-1": 3.716, "stlfrag-2": 2.409}


def run(case_name: str, mode: str, seed: int, sampled_epochs: int) -> tuple[float, bool, bool]:
    """(seconds for sample + train, trained?, passes the sound STL check?)."""
    overrides = {"training": {"seed": seed}, "tube": {"robustness": mode}}
    if mode == "sampled":
        overrides["tube"]["eta_hat"] = 0.0  # the paper's loss without its -L eps margin
        overrides["training"]["max_epochs"] = sampled_epochs
    case = load_case(SPECS / f"{case_name}.yaml", overrides=overrides)
    spec = parse_file(case.spec_path)
    t0 = time.perf_counter()
    coll = make_collocation(spec, case.tube, str(case.path))
    try:
        net, _ = train(spec, case, coll, progress=False)
    except (InfeasibleError, NoTubeFoundError):
        return time.perf_counter() - t0, False, False
    seconds = time.perf_counter() - t0
    stl = next(c for c in verify_tube(net, spec, case).checks if c.name == "stl")
    return seconds, True, stl.passed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--cases", default=",".join(PAPER))
    parser.add_argument("--sampled-epochs", type=int, default=1500,
                        help="epoch budget of a sampled-mode run (it is slow and often stalls)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f"sample + train wall time, median over successful seeds of {args.seeds} "
          f"(1 torch thread, this CPU); paper: RTX 3080 Ti GPU; sampled mode: eta_hat = 0, "
          f"at most {args.sampled_epochs} epochs")
    header = (f"{'case':<10} {'paper s':>8} {'target s':>8} {'interval s':>10} {'ok':>5} "
              f"{'sampled s':>9} {'ok':>5} {'sampled fail sound check':>25}")
    print(header)
    print("-" * len(header))
    for name in args.cases.split(","):
        if not (SPECS / f"{name}.yaml").exists():
            print(f"{name:<10} (no settings file)")
            continue
        cols = []
        for mode in ("interval", "sampled"):
            runs = [run(name, mode, seed, args.sampled_epochs) for seed in range(args.seeds)]
            times = [s for s, ok, _ in runs if ok]
            med = f"{statistics.median(times):.2f}" if times else "-"
            cols.append((med, f"{len(times)}/{len(runs)}", sum(ok and not sound for _, ok, sound in runs)))
        (im, iok, _), (sm, sok, sfail) = cols
        trained = int(sok.split("/")[0])
        print(f"{name:<10} {PAPER[name]:>8.3f} {PAPER[name] / 4:>8.3f} {im:>10} {iok:>5} {sm:>9} "
              f"{sok:>5} {f'{sfail}/{trained}':>25}", flush=True)


if __name__ == "__main__":
    main()
