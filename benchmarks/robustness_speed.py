"""Robustness speed: pinstt vs rtamt's discrete-time offline monitor on long 2-D signals.

The formula combines always-avoid, eventually-always-reach and a bounded until over the
benchmark boxes of the paper's Sec. 6; the signals are sampled at dt = 0.01 s. Each timing is the
median of ``--repeats`` runs; both monitors' values at t = 0 are compared. rtamt rows whose
estimated time (from a probe run on a shorter signal) exceeds ``--budget`` seconds are skipped.

Run: ``.venv/bin/python benchmarks/robustness_speed.py [--sizes 2000 36000] [--repeats 5]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Sequence

import numpy as np

from pinstt.stl import ir, parse, rtamt_bridge
from pinstt.stl.printer import format_formula
from pinstt.stl.semantics import robustness, robustness_signal

DT = 0.01
SPEC = """\
signal x, y
horizon 15
region Red   = corners([0, -1], [0.9, -0.5])
region Green = corners([0.2, 0.8], [0.7, 1.2])
region Blue  = corners([-0.4, -0.4], [0.4, 0.4])
spec G[0,15] !Blue & F[0,10] G[0,5] Red & (!Blue U[0,0.5] Green)
"""
PROBE_SAMPLES = 3000


def make_signal(n: int, seed: int = 0) -> np.ndarray:
    """A smooth random planar path in [-1.5, 1.5]^2: (n, 2)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    freq, phase = rng.uniform(0.05, 0.4, size=(3, 2)), rng.uniform(0, 2 * np.pi, size=(3, 2))
    amp = np.array([0.8, 0.4, 0.2])[:, None]
    return np.sum(amp[:, None, :] * np.sin(freq[:, None, :] * t[None, :, None] + phase[:, None, :]), axis=0)


def rtamt_monitor(spec: ir.Spec) -> Callable[[np.ndarray], np.ndarray]:
    """A function evaluating ``spec`` at every sample with rtamt (parsed once): (N, dim) -> (N,)."""
    return rtamt_bridge.rtamt_monitor(spec.formula, spec.layout, DT)


def timed(fn: Callable[[], float], repeats: int) -> tuple[float, float]:
    """Median wall time (s) of ``repeats`` calls and the (last) value."""
    times, value = [], float("nan")
    for _ in range(repeats):
        start = time.perf_counter()
        value = fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times), value


def timed_signal(fn: Callable[[], np.ndarray], repeats: int) -> tuple[float, np.ndarray]:
    """Median wall time (s) of ``repeats`` calls and the (last) array returned."""
    out: list[np.ndarray] = []
    seconds, _ = timed(lambda: out.append(fn()) or 0.0, repeats)
    return seconds, out[-1]


def main(argv: Sequence[str] | None = None) -> int:
    """Print the comparison table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[2000, 36000])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--budget", type=float, default=120.0, help="skip rtamt rows estimated over this (s)")
    args = ap.parse_args(argv)

    spec = parse(SPEC, "robustness_speed.stl")
    print(f"formula: {format_formula(spec.formula, spec.layout, dict(spec.regions))}")
    print(f"dt = {DT} s, median of {args.repeats} runs; rtamt skipped where a row would take over "
          f"{args.budget:g} s")
    try:
        rt = rtamt_monitor(spec)
    except ImportError:
        rt = None
        print("rtamt is not installed: pinstt timings only")
    per_sample = None
    if rt is not None:
        probe = make_signal(PROBE_SAMPLES, seed=1)
        start = time.perf_counter()
        theirs = rt(probe)
        per_sample = (time.perf_counter() - start) / PROBE_SAMPLES
        # the probe doubles as a check of the whole robustness signal, not just rho(0)
        ours = robustness_signal(spec.formula, spec.layout, probe, DT)
        valid = PROBE_SAMPLES - round(ir.formula_horizon(spec.formula) / DT)
        diff = float(np.max(np.abs(ours[:valid] - theirs[:valid])))
        print(f"rtamt probe: {PROBE_SAMPLES} samples in {per_sample * PROBE_SAMPLES:.2f} s "
              f"({per_sample * 1e3:.3f} ms/sample); max |pinstt - rtamt| over its {valid} fully "
              f"covered samples: {diff:.1e}")

    rows: list[list[str]] = []
    notes: list[str] = []
    values: list[str] = []
    for n in args.sizes:
        x = make_signal(n)
        ours_s, ours = timed(lambda: float(robustness(spec, x, DT)), args.repeats)
        row = [f"{n}", f"{ours_s * 1e3:.2f}", "-", "-", "-"]
        if rt is not None and per_sample is not None:
            estimate = per_sample * n * args.repeats
            if estimate > args.budget:
                notes.append(f"rtamt skipped at {n} samples: estimated {estimate:.0f} s for "
                             f"{args.repeats} runs (> {args.budget:g} s)")
            else:
                theirs_s, theirs = timed_signal(lambda: rt(x), args.repeats)
                full = robustness_signal(spec.formula, spec.layout, x, DT)
                valid = n - round(ir.formula_horizon(spec.formula) / DT)
                diff = float(np.max(np.abs(full[:valid] - theirs[:valid])))
                row[2:] = [f"{theirs_s * 1e3:.1f}", f"{theirs_s / ours_s:.0f}x", f"{diff:.1e}"]
        rows.append(row)
        values.append(f"rho(0) at {n} samples: {ours:.15g}")

    head = ["samples", "pinstt ms", "rtamt ms", "speed-up", "|difference|"]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    print("  ".join(h.rjust(w) for h, w in zip(head, widths)))
    for r in rows:
        print("  ".join(c.rjust(w) for c, w in zip(r, widths)))
    print("|difference|: max over every fully covered sample of |rho_pinstt - rho_rtamt|")
    for note in values + notes:
        print(note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
