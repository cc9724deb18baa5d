"""Online controller speed: per-step time for one robot, throughput for batched rollouts.

Replays the states of a recorded quadrotor closed loop (analytic tube, paper limits) through
the controller and prints a table beside the paper's 3.17-5.42 us per step. With ``--tube
verified.onnx`` the per-step tube lookup uses that model; otherwise a random 3x64 tube net is
exported to a temporary ONNX file (needs torch and the tube package; skipped if absent).

Run: ``.venv/bin/python benchmarks/control_speed.py [--tube PATH] [--rollouts 1000]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from pinstt.sim.closed_loop import simulate
from pinstt.sim.scenario import make_plant
from pinstt.systems.base import Measurement, TubeSample

SYSTEM = {"model": "double_integrator", "dim": 3, "velocity_limit": 2.0,
          "acceleration_limit": 4.0, "initial_state": [1, 1, 1]}
CONTROLLER = {"psi": {"kind": "tanh_cubic", "gain": 5}, "p_v": 0.4, "q_v": 0.002, "mu_v": 2.0}


def analytic_tube(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A smooth 3-D tube from [1, 1, 1] (||dc/dt|| <= 0.8, |dr/dt| <= 0.3)."""
    c = np.stack([1 + 0.4 * t + 0.5 * np.sin(0.5 * t), 1 + 0.35 * t,
                  1 + 0.3 * np.sin(0.7 * t) + 0.1 * t], axis=-1)
    dc = np.stack([0.4 + 0.25 * np.cos(0.5 * t), 0.35 + 0 * t, 0.21 * np.cos(0.7 * t) + 0.1],
                  axis=-1)
    return c, 0.45 + 0.15 * np.sin(2 * t), dc, 0.3 * np.cos(2 * t)


def per_step_ns(step: Callable[[int], object], steps: int, repeats: int) -> np.ndarray:
    """Per-call times (ns) of ``step(k)`` for k over the steps, ``repeats`` sweeps (1 warm-up)."""
    perf = time.perf_counter_ns
    for k in range(steps):
        step(k)
    out = np.empty(steps * repeats, dtype=np.int64)
    i = 0
    for _ in range(repeats):
        for k in range(steps):
            t0 = perf()
            step(k)
            out[i] = perf() - t0
            i += 1
    return out


def timer_overhead_ns() -> float:
    """Median cost of an empty timed call (subtracted from nothing; shown for reference)."""
    return float(np.median(per_step_ns(lambda k: None, 2000, 5)))


def random_onnx(tmp: Path) -> Path | None:
    """A random 3x64 tube exported to ONNX, or None if the tube package is unavailable."""
    try:
        import torch

        from pinstt.tube.export import export_onnx
        from pinstt.tube.network import TubeNet
    except Exception:  # noqa: BLE001 - optional: any import failure means "skip this row"
        return None
    torch.set_num_threads(1)
    torch.manual_seed(0)
    net = TubeNet(3, 20.0, 64, 3, "tanh", r_floor=0.05)
    path = tmp / "random_tube.onnx"
    export_onnx(net, path, {}, np.linspace(0.0, 20.0, 21), 1e-5)
    return path


def main() -> None:
    """Time the controller paths and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tube", type=Path, help="a verified.onnx for the per-step ORT row")
    parser.add_argument("--rollouts", type=int, default=1000, help="batched rollouts")
    parser.add_argument("--repeats", type=int, default=5, help="sweeps over the 2001 steps")
    args = parser.parse_args()

    plant = make_plant(SYSTEM, None)
    ctl = plant.make_controller(CONTROLLER)
    rec = simulate(analytic_tube, plant, ctl, 20.0, 0.01, time_single=False)
    steps = rec.t.shape[0]
    ts, xs, vs = rec.t.tolist(), rec.x[:, 0].tolist(), rec.v[:, 0].tolist()
    cs, rs = rec.c.tolist(), rec.r.tolist()
    single = ctl.single
    rows: list[tuple[str, str, str, str]] = []

    def fmt_us(ns: np.ndarray) -> tuple[str, str]:
        return f"{np.median(ns) / 1e3:.2f}", f"{np.percentile(ns, 99) / 1e3:.2f}"

    c0, r0 = cs[0], rs[0]
    ns = per_step_ns(lambda k: single(ts[k], xs[k], vs[k], c0, r0), steps, args.repeats)
    rows.append(("1 rollout, controller only (fast path)", *fmt_us(ns), "-"))
    ns = per_step_ns(lambda k: single(ts[k], xs[k], vs[k], cs[k], rs[k]), steps, args.repeats)
    rows.append(("1 rollout, + tube lookup (precomputed grid)", *fmt_us(ns), "-"))

    model_path = args.tube
    with tempfile.TemporaryDirectory() as tmp:
        if model_path is None:
            model_path = random_onnx(Path(tmp))
        if model_path is not None:
            from pinstt.tube.model import TubeModel

            model = TubeModel(model_path, threads=1, uncertified=True)  # timing only
            t_end = float(model.t_final or 20.0)

            def ort_step(k: int) -> object:
                c, r, _, _ = model.evaluate(np.array([min(ts[k], t_end)]))
                return single(ts[k], xs[k], vs[k], c[0].tolist(), float(r[0]))

            if model.dim == 3:
                ns = per_step_ns(ort_step, steps, 1)
                rows.append((f"1 rollout, + onnxruntime per step ({Path(model_path).name})",
                             *fmt_us(ns), "-"))
            else:
                print(f"note: {model_path} has dim {model.dim}, not 3; ORT row skipped",
                      file=sys.stderr)
        else:
            print("note: no ONNX tube (tube package unavailable); ORT row skipped",
                  file=sys.stderr)

    x1, v1 = rec.x[:, :1], rec.v[:, :1]
    samples = [TubeSample(ts[k], rec.c[k], rs[k], rec.dc[k], float(rec.dr[k]))
               for k in range(steps)]
    ns = per_step_ns(lambda k: ctl(samples[k], Measurement(x1[k], v1[k])), steps, 1)
    rows.append(("1 rollout, vectorised numpy path", *fmt_us(ns), "-"))

    n = args.rollouts
    rng = np.random.default_rng(0)
    xb = rec.x[:, :1] + rng.normal(scale=0.05, size=(steps, n, 3))
    vb = rec.v[:, :1] + rng.normal(scale=0.05, size=(steps, n, 3))
    ns = per_step_ns(lambda k: ctl(samples[k], Measurement(xb[k], vb[k])), steps, 1)
    med = float(np.median(ns))
    rows.append((f"{n} rollouts, controller per step", *fmt_us(ns), f"{n / med * 1e9:.3g}"))
    plant.reset(n)

    def loop_step(k: int) -> None:
        out = ctl(samples[k], plant.measure())
        plant.step(out.u, 0.01, ts[k], samples[k])

    ns = per_step_ns(loop_step, steps, 1)
    med = float(np.median(ns))
    rows.append((f"{n} rollouts, controller + plant step", *fmt_us(ns), f"{n / med * 1e9:.3g}"))

    print(f"controller speed (quadrotor limits, {steps} steps of 0.01 s; timer overhead "
          f"{timer_overhead_ns():.0f} ns per call is included)")
    head = ("path", "median us/step", "p99 us/step", "agent-steps/s")
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print("paper (Sec. 5, per-step online control synthesis): 3.17 us (omnibot, formation), "
          "3.41 us (quadrotor), 5.42 us (Franka). Targets: <= 3 us single, >= 1e7 batched.")


if __name__ == "__main__":
    main()
