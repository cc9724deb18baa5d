"""onnxruntime latency of the exported tube: one call (the controller's per-step cost) and a
36,000-point batch (a 1 kHz, 36 s simulation evaluated at once), for 2x64 and 3x64 nets.

Run: ``.venv/bin/python benchmarks/onnx_latency.py [--calls 2000] [--threads 1]``.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from pinstt.certify.export import export_onnx
from pinstt.certify.float32 import float32_error_bound
from pinstt.deploy.model import TubeModel
from pinstt.tube.network import TubeNet


def _median_seconds(fn, repeats: int) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls (after a few warm-up calls)."""
    for _ in range(min(10, repeats)):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    """Export random tube nets, time onnxruntime, print a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000, help="repeats of the single call")
    parser.add_argument("--batch-calls", type=int, default=30, help="repeats of the batch call")
    parser.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads")
    parser.add_argument("--dim", type=int, default=3, help="signal dimension")
    args = parser.parse_args()
    torch.set_num_threads(1)
    t_final, batch = 36.0, 36_000
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for depth in (2, 3):
            torch.manual_seed(depth)
            net = TubeNet(args.dim, t_final, 64, depth, "tanh", r_floor=0.05)
            path = Path(tmp) / f"tube_{depth}x64.onnx"
            bound = float32_error_bound(net, 1024).worst  # timing only: the bound itself
            export_onnx(net, path, {}, np.linspace(0.0, t_final, 101), bound)
            model = TubeModel(path, threads=args.threads, uncertified=True)  # a random net
            sess = model._session  # raw session: the runtime's own cost, no numpy wrapping
            one = np.array([12.3], dtype=np.float32)
            many = np.linspace(0.0, t_final, batch, dtype=np.float32)
            names = ["c", "r", "dc", "dr"]
            raw_one = _median_seconds(lambda: sess.run(names, {"t": one}), args.calls)
            api_one = _median_seconds(lambda: model.evaluate(12.3), args.calls)
            raw_many = _median_seconds(lambda: sess.run(names, {"t": many}), args.batch_calls)
            api_many = _median_seconds(lambda: model.evaluate(many), args.batch_calls)
            rows.append((f"{depth}x64", path.stat().st_size, raw_one, api_one, raw_many, api_many))
    print(f"onnxruntime, {args.threads} intra-op thread(s), dim={args.dim}; medians")
    head = ("net", "file", "1 pt (ORT)", "1 pt (TubeModel)", f"{batch} pts (ORT)",
            f"{batch} pts (TubeModel)", "per pt")
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for name, size, r1, a1, rb, ab in rows:
        print(f"| {name} | {size / 1024:.0f} KiB | {r1 * 1e6:.1f} us | {a1 * 1e6:.1f} us | "
              f"{rb * 1e3:.2f} ms | {ab * 1e3:.2f} ms | {rb / batch * 1e9:.0f} ns |")


if __name__ == "__main__":
    main()
