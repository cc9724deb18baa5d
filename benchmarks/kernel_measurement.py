"""Time of the exhaustive kernel measurement (pinstt.certify.kernels) per kernel, cache off.

    python benchmarks/kernel_measurement.py [--range 40]

Each kernel is measured on every float32 of the binades a typical tube needs: Tanh and Sigmoid
on [-R, R], Exp on [-R, 0], Log on [1, 2]. Prints one row per kernel and the total.
"""

from __future__ import annotations

import argparse
import os
import time

from pinstt.certify import kernels


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--range", type=float, default=40.0, help="R (default 40)")
    args = parser.parse_args()
    os.environ["PINSTT_KERNEL_CACHE"] = "off"
    r = args.range
    ranges = {"tanh": (-r, r), "sigmoid": (-r, r), "exp": (-r, 0.0), "log": (1.0, 2.0)}
    print(f"onnxruntime {kernels.ort_version()}, installation {kernels.key_id(kernels.installation_key())}")
    header = f"{'kernel':<8} {'range':>16} {'binades':>8} {'floats':>14} {'max err / model':>16} {'s':>7}"
    print(header)
    print("-" * len(header))
    total = 0.0
    for name, (lo, hi) in ranges.items():
        start = time.perf_counter()
        got = kernels.measure({name: (lo, hi)}, use_cache=False)[name]
        took = time.perf_counter() - start
        total += took
        print(f"{name:<8} {f'[{lo:g}, {hi:g}]':>16} {got.binades:>8} {got.binades * kernels.BINADE:>14,} "
              f"{got.max_ratio:>16.3f} {took:>7.1f}")
    print(f"{'total':<8} {'':>16} {'':>8} {'':>14} {'':>16} {total:>7.1f}")


if __name__ == "__main__":
    main()
