"""Verify time per case beside its training time, and onnxruntime latency of the exported tube.

    python benchmarks/verify_speed.py [--cases quadrotor,stlcg-1]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from pinstt.case.config import load_case
from pinstt.certify.collocation import make_collocation
from pinstt.certify.export import export_onnx
from pinstt.certify.float32 import float32_error_bound
from pinstt.certify.verify import verify_tube
from pinstt.deploy.model import TubeModel
from pinstt.errors import InfeasibleError, NoTubeFoundError
from pinstt.stl import parse_file
from pinstt.tube.train import train

SPECS = Path(__file__).resolve().parents[1] / "specs"
CASES = ("quadrotor", "stlcg-1", "stlcg-2", "stlfrag-1", "stlfrag-2", "omnibot", "franka", "formation")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES))
    args = parser.parse_args()
    torch.set_num_threads(1)
    header = (f"{'case':<10} {'train s':>8} {'verify s':>9} {'certified':>9} {'cells':>7} "
              f"{'ort 1 call us':>13} {'ort 36k batch ms':>16}")
    print(header)
    print("-" * len(header))
    for name in args.cases.split(","):
        if not (SPECS / f"{name}.yaml").exists():
            print(f"{name:<10} (no settings file)")
            continue
        case = load_case(SPECS / f"{name}.yaml")
        spec = parse_file(case.spec_path)
        coll = make_collocation(spec, case.tube, str(case.path))
        t0 = time.perf_counter()
        try:
            net, _ = train(spec, case, coll, progress=False)
        except (InfeasibleError, NoTubeFoundError) as exc:
            what = "proven infeasible" if isinstance(exc, InfeasibleError) else "found no tube"
            print(f"{name:<10} training {what} with the shipped settings")
            continue
        t_train = time.perf_counter() - t0
        t0 = time.perf_counter()
        v = verify_tube(net, spec, case)
        t_verify = time.perf_counter() - t0
        cells = sum(c.detail.get("cells", 0) for c in v.checks)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "tube.onnx"
            bound = float32_error_bound(net, 1024).worst  # timing only: the bound itself
            export_onnx(net, path, {}, coll.t, tolerance=bound)
            model = TubeModel(path, uncertified=True)  # timing the evaluation only
            one = np.array([1.0], dtype=np.float32)
            for _ in range(50):  # warm-up
                model.evaluate(one)
            single = []
            for _ in range(2000):
                s = time.perf_counter()
                model.evaluate(one)
                single.append(time.perf_counter() - s)
            batch = np.linspace(0, spec.horizon, 36000)
            many = []
            for _ in range(20):
                s = time.perf_counter()
                model.evaluate(batch)
                many.append(time.perf_counter() - s)
        print(f"{name:<10} {t_train:>8.2f} {t_verify:>9.2f} {str(v.passed):>9} {cells:>7} "
              f"{statistics.median(single) * 1e6:>13.1f} {statistics.median(many) * 1e3:>16.2f}",
              flush=True)


if __name__ == "__main__":
    main()
