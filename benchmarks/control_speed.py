"""Online controller speed per shipped case: Python beside the compiled C controller.

For each case it replays the states of a recorded closed loop (the case's own plant and
controller through its tube, ``--steps`` steps) through:

* the Python controller: onnxruntime for the tube plus the law (what ``pinstt simulate`` runs
  per step), and the law alone on precomputed tube values (the point-mass fast path);
* the compiled controller (``pinstt export --controller``: tube and law in one C call), timed
  in C on one core, warm cache, blocks of consecutive steps, built portable (``-std=c99 -O2``)
  and for this CPU (``-O3 -march=native -ffp-contract=fast``); the arm's task-space law with
  the Jacobian given; and the law alone (``pinstt_law`` on the recorded tube values, native);
  each the minimum over ``--runs`` runs of the harness of its median block (the machine may be
  shared);
* batched throughput: ``--rollouts`` robots per call (``pinstt_control_many``; the tube once).

The tube is the case's certified one (``artifacts/<case>/tube.npz``, its C controller from
``artifacts/<case>/controller/`` when present, else generated from the tube); a case without
artifacts gets a network of its architecture with random weights (labelled so). The paper's
per-step figures are printed beside.

Run: ``.venv/bin/python benchmarks/control_speed.py [--cases quadrotor omnibot formation
franka] [--steps 2000] [--rollouts 1000] [--repeats 5] [--runs 5]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: the paper's online control time per step (Sec. 5; formation from Sec. 7), microseconds
PAPER_US = {"omnibot": 3.17, "quadrotor": 3.41, "formation": 3.17, "franka": 5.42}
CASES = ["quadrotor", "omnibot", "formation", "franka", "narrow-passage", "stlcg-1", "stlcg-2",
         "stlfrag-1", "stlfrag-2", "two-link"]
#: consecutive steps per timed block in C (per-step time = block time / BLOCK)
BLOCK = 32

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "controller.h"

#ifdef PINSTT_ARM
#define STATE (1 + PINSTT_M + 2 * PINSTT_P + PINSTT_M * PINSTT_P)
#else
#define STATE (1 + 2 * PINSTT_M)
#endif
/* each recorded row: the state, then the tube values c, r, dc, dr of its t */
#define ROW (STATE + 2 * PINSTT_M + 2)

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec * 1e9 + ts.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double law(const double *s, double *u)
{
    const double *tv = s + STATE;
    double v_ref[PINSTT_M], e_v[PINSTT_P], gamma[PINSTT_P];
#ifdef PINSTT_ARM
    double qdot_ref[PINSTT_P];
    pinstt_law(s[0], tv, tv[PINSTT_M], tv + PINSTT_M + 1, tv[2 * PINSTT_M + 1], s + 1,
               s + 1 + PINSTT_M, s + 1 + PINSTT_M + PINSTT_P, s + 1 + PINSTT_M + 2 * PINSTT_P, u,
               v_ref, qdot_ref, e_v, gamma);
#else
    pinstt_law(s[0], tv, tv[PINSTT_M], tv + PINSTT_M + 1, tv[2 * PINSTT_M + 1], s + 1,
               s + 1 + PINSTT_M, u, v_ref, e_v, gamma);
#endif
    return u[0];
}

static double step(const double *s, double *u)
{
#ifdef PINSTT_ARM
    pinstt_control(s[0], s + 1, s + 1 + PINSTT_M, s + 1 + PINSTT_M + PINSTT_P,
                   s + 1 + PINSTT_M + 2 * PINSTT_P, u);
#else
    pinstt_control(s[0], s + 1, s + 1 + PINSTT_M, u);
#endif
    return u[0];
}

int main(int argc, char **argv)
{
    FILE *f = fopen(argv[1], "rb");
    int repeats = atoi(argv[2]), robots = atoi(argv[3]);
    long n, k, b, i, blocks, nb = 0;
    double *s, *times, *law_times, u[PINSTT_P], sink = 0.0, t0, best_batch = 1e300;
    if (!f || fread(&n, sizeof n, 1, f) != 1) return 2;
    s = malloc(sizeof(double) * ROW * n);
    if (fread(s, sizeof(double), ROW * n, f) != (size_t)(ROW * n)) return 2;
    fclose(f);
    blocks = n / BLOCK;
    times = malloc(sizeof(double) * blocks * repeats);
    law_times = malloc(sizeof(double) * blocks * repeats);
    for (k = 0; k < n; ++k) sink += step(s + ROW * k, u);  /* warm-up */
    for (i = 0; i < repeats; ++i) {
        for (b = 0; b < blocks; ++b) {
            t0 = now_ns();
            for (k = b * BLOCK; k < (b + 1) * BLOCK; ++k) sink += step(s + ROW * k, u);
            times[nb++] = (now_ns() - t0) / BLOCK;
        }
    }
    qsort(times, nb, sizeof(double), cmp);
    for (k = 0; k < n; ++k) sink += law(s + ROW * k, u);
    for (i = 0, b = 0; i < repeats; ++i) {
        long c;
        for (c = 0; c < blocks; ++c) {
            t0 = now_ns();
            for (k = c * BLOCK; k < (c + 1) * BLOCK; ++k) sink += law(s + ROW * k, u);
            law_times[b++] = (now_ns() - t0) / BLOCK;
        }
    }
    qsort(law_times, b, sizeof(double), cmp);
    {   /* batched: robots at one t, states spread over the recording */
        double *xs, *us;
#ifdef PINSTT_ARM
        double *qs, *dqs, *js;
#else
        double *vs;
#endif
        xs = malloc(sizeof(double) * PINSTT_M * robots);
        us = malloc(sizeof(double) * PINSTT_P * robots);
#ifdef PINSTT_ARM
        qs = malloc(sizeof(double) * PINSTT_P * robots);
        dqs = malloc(sizeof(double) * PINSTT_P * robots);
        js = malloc(sizeof(double) * PINSTT_M * PINSTT_P * robots);
#else
        vs = malloc(sizeof(double) * PINSTT_M * robots);
#endif
        for (k = 0; k < robots; ++k) {
            const double *r = s + ROW * (k % n);
            for (i = 0; i < PINSTT_M; ++i) xs[k * PINSTT_M + i] = r[1 + i];
#ifdef PINSTT_ARM
            for (i = 0; i < PINSTT_P; ++i) {
                qs[k * PINSTT_P + i] = r[1 + PINSTT_M + i];
                dqs[k * PINSTT_P + i] = r[1 + PINSTT_M + PINSTT_P + i];
            }
            for (i = 0; i < PINSTT_M * PINSTT_P; ++i)
                js[k * PINSTT_M * PINSTT_P + i] = r[1 + PINSTT_M + 2 * PINSTT_P + i];
#else
            for (i = 0; i < PINSTT_M; ++i) vs[k * PINSTT_M + i] = r[1 + PINSTT_M + i];
#endif
        }
        for (i = 0; i < repeats + 1; ++i) {
            for (k = 0; k < 8; ++k) {
                double t = s[ROW * ((k * n) / 8)], dt;
                t0 = now_ns();
#ifdef PINSTT_ARM
                pinstt_control_many(t, robots, xs, qs, dqs, js, us);
#else
                pinstt_control_many(t, robots, xs, vs, us);
#endif
                dt = now_ns() - t0;
                if (i > 0 && dt < best_batch) best_batch = dt;
                sink += us[0];
            }
        }
    }
    printf("%.1f %.1f %.1f %.6g %.1f %g\n", times[nb / 2], times[(long)(0.99 * (nb - 1))],
           times[0], robots / best_batch * 1e9, law_times[b / 2], sink);
    return 0;
}
"""


CALIBRATION = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}
int main(void)
{
    struct timespec a, b;
    static double rate[1000];
    long i, k, x = 0;
    for (k = 0; k < 1000; ++k) {  /* short blocks, as the controller is timed */
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (i = 0; i < 20000L; ++i) {
            __asm__ volatile("" : "+r"(x));
            x += i;
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        rate[k] = 2e-5 / ((b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec));
    }
    qsort(rate, 1000, sizeof(double), cmp);
    printf("%.2f\n", rate[500]);
    return (int)(x & 1) * 0;
}
"""


def core_speed(tmp: Path) -> str:
    """G iterations/s of a one-cycle dependent add chain in short blocks (median): the core's
    speed while the process runs (a free core runs it at its clock rate, 2.5-3.5 G/s on current
    x86_64; less means a shared or throttled core)."""
    from pinstt.ccode.build import find_compiler

    (tmp / "cal.c").write_text(CALIBRATION)
    subprocess.run([*find_compiler(), "-O2", str(tmp / "cal.c"), "-o", str(tmp / "cal")],
                   check=True, capture_output=True)
    return subprocess.run([str(tmp / "cal")], check=True, capture_output=True,
                          text=True).stdout.strip()


def per_call_ns(step: Callable[[int], object], steps: int, repeats: int) -> np.ndarray:
    """Per-call times (ns) of ``step(k)`` over the steps, ``repeats`` sweeps after a warm-up."""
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


def case_tube(name: str, artifacts: Path) -> tuple[Any, str]:
    """(NetParams, label): the case's trained tube, else a random network of its architecture."""
    from pinstt.certify.params import net_params
    from pinstt.tube.store import load_tube

    path = artifacts / name / "tube.npz"
    if path.is_file():
        net, _ = load_tube(path)
        return net_params(net), "certified tube" if (artifacts / name / "certificate.json"
                                                      ).is_file() else "trained tube"
    import torch

    from pinstt.pipeline.preflight import load_case_and_spec
    from pinstt.tube.train import build_network

    case, spec = load_case_and_spec(ROOT / "specs" / f"{name}.yaml")
    torch.manual_seed(0)
    net = build_network(spec, case).double()
    with torch.no_grad():
        net.head.weight.mul_(30.0)
    return net.params(), "random weights (no artifacts)"


def record(name: str, net: Any, steps: int) -> dict[str, Any]:
    """A closed loop of ``steps`` steps (the case's plant and Python controller, float64 tube):
    the states, and for the arm the joints and Jacobians."""
    from pinstt.ccode.export import case_controller
    from pinstt.ccode.source import is_arm
    from pinstt.certify.bounds import evaluate
    from pinstt.pipeline.preflight import load_case_and_spec
    from pinstt.sim.closed_loop import simulate

    case, spec = load_case_and_spec(ROOT / "specs" / f"{name}.yaml")
    plant, ctl = case_controller(case, spec)
    dt = float(case.simulation["dt"])
    steps = min(steps, int(round(net.t_final / dt)))
    jacs: list[np.ndarray] = []
    qs: list[np.ndarray] = []
    if is_arm(ctl):
        measure = plant.measure

        def logged() -> Any:
            meas = measure()
            jacs.append(meas.extra["jacobian"][0].copy())
            qs.append(meas.extra["q"][0].copy())
            return meas

        plant.measure = logged
    rec = simulate(lambda t: evaluate(net, t), plant, ctl, steps * dt, dt, time_single=False)
    out = {"case": case, "spec": spec, "plant": plant, "ctl": ctl, "t": rec.t, "x": rec.x[:, 0],
           "v": rec.v[:, 0], "c": rec.c, "r": rec.r, "dc": rec.dc, "dr": rec.dr}
    if jacs:
        out.update(q=np.array(qs), dq=rec.extra["dq"][:, 0], jac=np.array(jacs))
    return out


def python_rows(rec: dict[str, Any], net: Any, tmp: Path, repeats: int,
                rollouts: int) -> dict[str, str]:
    """Per-step Python times: onnxruntime + law, the law alone, and batched per rollout."""
    from pinstt.certify.export import export_onnx
    from pinstt.certify.float32 import float32_error_bound
    from pinstt.deploy.model import TubeModel
    from pinstt.control.loop import Measurement, TubeSample

    bound = float32_error_bound(net, 256).worst
    onnx = tmp / "tube.onnx"
    export_onnx(net, onnx, {}, np.linspace(0.0, net.t_final, 9), tolerance=bound)
    model = TubeModel(onnx, uncertified=True)
    ctl, t, n = rec["ctl"], rec["t"], rec["t"].size
    out: dict[str, str] = {}
    arm = "jac" in rec
    if arm:
        extra = [{"q": rec["q"][k][None], "dq": rec["dq"][k][None], "jacobian": rec["jac"][k][None]}
                 for k in range(n)]
        meas = [Measurement(rec["x"][k][None], rec["v"][k][None], extra[k]) for k in range(n)]
    else:
        meas = [Measurement(rec["x"][k][None], rec["v"][k][None]) for k in range(n)]

    def ort_step(k: int) -> object:
        c, r, dc, dr = model.evaluate(np.array([t[k]]))
        if arm:
            return ctl(TubeSample(float(t[k]), c[0], float(r[0]), dc[0], float(dr[0])), meas[k])
        return ctl.single(float(t[k]), rec["x"][k].tolist(), rec["v"][k].tolist(),
                          c[0].tolist(), float(r[0]), dc[0].tolist(), float(dr[0]))

    ns = per_call_ns(ort_step, n, 1)
    out["py_ort"] = f"{np.median(ns) / 1e3:.1f}"
    if not arm:
        xs, vs, cs = rec["x"].tolist(), rec["v"].tolist(), rec["c"].tolist()
        dcs, rs, drs = rec["dc"].tolist(), rec["r"].tolist(), rec["dr"].tolist()
        ns = per_call_ns(lambda k: ctl.single(t[k], xs[k], vs[k], cs[k], rs[k], dcs[k], drs[k]),
                         n, repeats)
        out["py_law"] = f"{np.median(ns) / 1e3:.2f}"
        rng = np.random.default_rng(0)
        xb = rec["x"][:, None] + rng.normal(scale=0.01, size=(n, rollouts, net.dim))
        vb = rec["v"][:, None] + rng.normal(scale=0.01, size=(n, rollouts, net.dim))
        samples = [TubeSample(float(t[k]), rec["c"][k], float(rec["r"][k]), rec["dc"][k],
                              float(rec["dr"][k])) for k in range(n)]
        ns = per_call_ns(lambda k: ctl(samples[k], Measurement(xb[k], vb[k])), n, 1)
        out["py_batch"] = f"{rollouts / np.median(ns) * 1e9:.3g}"
    else:
        out["py_law"], out["py_batch"] = "-", "-"
    return out


def c_rows(name: str, rec: dict[str, Any], net: Any, artifacts: Path, tmp: Path, repeats: int,
           rollouts: int, runs: int) -> tuple[dict[str, str], str]:
    """Per-step and batched times of the compiled controller, built portable (-O2) and for
    this CPU (NATIVE_FLAGS), each the least of ``runs`` runs' median blocks; the law alone."""
    from pinstt.ccode.build import NATIVE_FLAGS, find_compiler
    from pinstt.ccode.source import is_arm, write_sources

    folder = artifacts / name / "controller"
    source = "artifacts controller/"
    if not (folder / "controller.c").is_file():
        folder = tmp / "controller"
        write_sources(folder, net, rec["ctl"], {"pinstt_version": "benchmark",
                                               "float32_error_bound": "0"})
        source = "generated from the tube"
    arm = is_arm(rec["ctl"])
    rows = [np.concatenate([[rec["t"][k]], rec["x"][k],
                            *((rec["q"][k], rec["dq"][k], rec["jac"][k].reshape(-1)) if arm
                              else (rec["v"][k],)),
                            rec["c"][k], [rec["r"][k]], rec["dc"][k], [rec["dr"][k]]])
            for k in range(rec["t"].size)]
    states = tmp / "states.bin"
    with open(states, "wb") as handle:
        handle.write(np.int64(len(rows)).tobytes())
        handle.write(np.ascontiguousarray(np.array(rows), dtype=np.float64).tobytes())
    (tmp / "harness.c").write_text(HARNESS.replace("BLOCK", str(BLOCK)))
    out: dict[str, str] = {}
    for key, extra in (("c_o2", ("-std=c99", "-O2")), ("c_native", ("-std=c99", *NATIVE_FLAGS))):
        exe = tmp / f"harness_{key}"
        cmd = [*find_compiler(), *extra, *(("-DPINSTT_ARM",) if arm else ()), "-I",
               str(folder), str(folder / "controller.c"), str(tmp / "harness.c"), "-o", str(exe),
               "-lm"]
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        results = []
        for _ in range(runs):
            done = subprocess.run([str(exe), str(states), str(repeats), str(rollouts)],
                                  check=True, capture_output=True, text=True)
            results.append([float(v) for v in done.stdout.split()[:5]])
        med, p99, _, _, _ = min(results, key=lambda r: r[0])
        per_s = max(r[3] for r in results)
        out[key] = f"{med / 1e3:.3f} (p99 {p99 / 1e3:.2f})"
        out[key + "_batch"] = f"{per_s:.3g}"
        out[key + "_law"] = f"{min(r[4] for r in results) / 1e3:.3f}"
    return out, source


def main() -> None:
    """Measure every requested case and print the table."""
    from pinstt.ccode.build import NATIVE_FLAGS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="*", default=CASES, choices=CASES)
    parser.add_argument("--artifacts", type=Path, default=ROOT / "artifacts")
    parser.add_argument("--steps", type=int, default=2000, help="recorded closed-loop steps")
    parser.add_argument("--rollouts", type=int, default=1000, help="robots per batched call")
    parser.add_argument("--repeats", type=int, default=5, help="sweeps over the steps")
    parser.add_argument("--runs", type=int, default=5,
                        help="runs of the C harness (the least median block is reported)")
    args = parser.parse_args()
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows = []
    with tempfile.TemporaryDirectory() as tmp_name:
        speed_before = core_speed(Path(tmp_name))
    for name in args.cases:
        net, label = case_tube(name, args.artifacts)
        rec = record(name, net, args.steps)
        with tempfile.TemporaryDirectory() as tmp_name:
            tmp = Path(tmp_name)
            py = python_rows(rec, net, tmp, args.repeats, args.rollouts)
            cc, source = c_rows(name, rec, net, args.artifacts, tmp, args.repeats, args.rollouts,
                                args.runs)
        width = net.head_w.shape[1]
        rows.append((name, f"{len(net.hidden)}x{width} {net.activation}, {label}",
                     str(rec["t"].size), py["py_ort"], py["py_law"], cc["c_o2"], cc["c_native"],
                     cc["c_native_law"], cc["c_native_batch"], py["py_batch"],
                     str(PAPER_US.get(name, "-"))))
        print(f"{name}: done ({source})", file=sys.stderr)
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp_name:
        speed_after = core_speed(Path(tmp_name))
    print(f"controller speed, {platform.machine()} {os.cpu_count()} CPUs, load average "
          f"{load[0]:.1f}; one-cycle add chain {speed_before} / {speed_after} G/s before / after "
          f"(a free core: its clock rate; timings under load are noisy); C: one core, warm cache, blocks of "
          f"{BLOCK} consecutive recorded steps (median block / {BLOCK}, the least of {args.runs} "
          "runs); Python: median per call")
    head = ("case", "tube network", "steps", "Python: ORT + law µs/step",
            "Python: law only µs/step", "C -O2 µs/step", "C native µs/step",
            "C native: law alone µs/step", f"C batched robots/s ({args.rollouts} per call, native)",
            f"Python batched rollouts/s ({args.rollouts})", "paper µs/step")
    print("| " + " | ".join(head) + " |")
    print("|" + "|".join("---" for _ in head) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print("C per step: the whole step (tube c, r, c', r' at t and the two-stage law); the arm: "
          "the task-space law with J given. C -O2: -std=c99 -O2 (portable); C native: -std=c99 "
          f"{' '.join(NATIVE_FLAGS)}. Paper: Sec. 5 / 7 online control per step.")


if __name__ == "__main__":
    main()
