"""New tasks, first try: seeded 2-D tasks nobody tuned for, run through the real CLI stages.

    python benchmarks/new_tasks.py [--tasks 10] [--seed 0] [--jobs 1] [--keep DIR]

Each task is a random box workspace with one of five templates (reach-avoid, sequence,
either-or, key-before-door until, K agents with separation), a horizon of 20-100 s and the
limits of a small ground robot (double integrator, |v_i| <= 1 m/s, |a_i| <= 0.5 m/s^2 per axis,
disturbance 0.02 m/s^2). Its .stl and .yaml (only what a user must state: the limits, x0 and
the formula) are written to a temporary folder, then `pinstt plan`, `sample`, `train` (with
`--plan` when the planner found one) and `verify` run as separate processes, one thread each.
Printed per task: the planner's result and time, whether the tube part is certified and the
tracking proven, the stage times (wall, and the CPU time of plan + train + verify: on a shared machine that is
what the work costs one core), and the failing check or training's message.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TEMPLATES = ("reach_avoid", "sequence", "either_or", "key_door", "agents")
LIMITS = {"velocity_limit": 1.0, "acceleration_limit": 0.5, "disturbance_bound": 0.02}
#: the speed a plan may use on average (well below the limit: rest-to-rest segments, margins)
TRAVEL_SPEED = 0.25


@dataclass
class Task:
    """A generated task: its name, template, horizon, .stl text and settings."""

    name: str
    template: str
    horizon: int
    stl: str
    settings: dict


@dataclass
class Result:
    """What the stages said about one task."""

    task: Task
    plan: str = "-"
    plan_s: float = 0.0
    train_s: float = 0.0
    verify_s: float = 0.0
    cpu_s: float = 0.0
    certified: bool = False
    tracking: bool = False
    note: str = ""
    stage_s: dict[str, float] = field(default_factory=dict)

    @property
    def total_s(self) -> float:
        """plan + train + verify, wall time of the processes."""
        return self.plan_s + self.train_s + self.verify_s

    def add(self, stage: str, wall: float, cpu: float) -> None:
        """Record a stage's wall time; plan, train and verify also add their CPU time."""
        self.stage_s[stage] = wall
        if stage != "sample":
            setattr(self, f"{stage}_s", wall)
            self.cpu_s += cpu


def box(lo: np.ndarray, hi: np.ndarray) -> str:
    """A `corners(...)` region literal."""
    f = lambda v: ", ".join(f"{x:.2f}" for x in v)  # noqa: E731
    return f"corners([{f(lo)}], [{f(hi)}])"


class Sampler:
    """Random boxes in a workspace that keep clear of each other and of chosen points."""

    def __init__(self, rng: np.random.Generator, size: np.ndarray) -> None:
        self.rng, self.size = rng, size
        self.taken: list[tuple[np.ndarray, np.ndarray]] = []

    def point(self, margin: float = 0.5) -> np.ndarray:
        """A point at least ``margin`` inside the workspace."""
        return self.rng.uniform(margin, self.size - margin)

    def free(self, lo: np.ndarray, hi: np.ndarray, gap: float) -> bool:
        """Whether [lo, hi] keeps ``gap`` from every box taken."""
        return all(np.any(lo > h + gap) or np.any(hi < l - gap) for l, h in self.taken)

    def region(self, half: tuple[float, float], gap: float = 0.6, near: np.ndarray | None = None,
               reach: float = np.inf, tries: int = 400) -> tuple[np.ndarray, np.ndarray]:
        """A free box with half-sizes drawn from ``half``, its centre within ``reach`` of
        ``near``; raises RuntimeError when none fits."""
        for _ in range(tries):
            h = self.rng.uniform(*half, size=2)
            c = self.rng.uniform(h + 0.2, self.size - h - 0.2)
            if near is not None and np.linalg.norm(c - near) > reach:
                continue
            lo, hi = c - h, c + h
            if self.free(lo, hi, gap):
                self.taken.append((lo, hi))
                return lo, hi
        raise RuntimeError("no room")

    def mark(self, p: np.ndarray, radius: float = 0.4) -> None:
        """Keep boxes ``radius`` away from point p (a start)."""
        self.taken.append((p - radius, p + radius))


def _settings(x0: list[float]) -> dict:
    """What a user must state: the robot's limits and its start."""
    model = "multi_agent" if len(x0) > 2 else "double_integrator"
    return {"system": {"model": model, **LIMITS, "initial_state": [round(v, 2) for v in x0]}}


def make_task(index: int, template: str, rng: np.random.Generator) -> Task:
    """One task of ``template``: geometry and timing drawn from ``rng``."""
    horizon = int(rng.choice(np.arange(20, 101, 10)))
    reach = TRAVEL_SPEED * horizon
    side = float(np.clip(reach * 0.9, 4.0, 10.0))
    size = rng.uniform(0.7, 1.0, 2) * side
    size = np.maximum(size, 3.5)
    s = Sampler(rng, size)
    T = horizon
    if template == "agents":
        k = int(rng.integers(2, 5))
        starts, regions, goals = [], [], []
        for _ in range(k):
            for _ in range(200):
                p = s.point(0.6)
                if all(np.linalg.norm(p - q) > 1.0 for q in starts):
                    break
            starts.append(p)
            s.mark(p, 0.5)
        obstacle = s.region((0.4, 0.9), gap=0.8)
        regions.append(f"region O = {box(*obstacle)}")
        for i, p in enumerate(starts):
            lo, hi = s.region((0.35, 0.5), gap=0.5, near=p, reach=0.6 * reach)
            regions.append(f"region G{i + 1} = {box(lo, hi)}")
            goals.append(f"F[0,{T}] a{i + 1} in G{i + 1}")
        avoid = " & ".join(f"!(a{i + 1} in O)" for i in range(k))
        pairs = " & ".join(f"dist(a{i + 1}, a{j + 1}) >= 0.3"
                           for i, j in itertools.combinations(range(k), 2))
        names = ", ".join(f"a{i + 1}" for i in range(k))
        body = " & ".join(goals) + f"\n   & G[0,{T}] ({avoid})\n   & G[0,{T}] ({pairs})"
        stl = f"agents {names} : x, y\nhorizon {T}\n\n" + "\n".join(regions) + f"\n\nspec {body}\n"
        x0 = [float(v) for p in starts for v in p]
        return Task(f"t{index:02d}-{template}", template, T, stl, _settings(x0))
    x0 = s.point(0.5)
    s.mark(x0, 0.6)
    regions: list[str] = []
    if template == "reach_avoid":
        goal = s.region((0.3, 0.6), near=x0, reach=reach * 0.8)
        obs = s.region((0.4, 1.2))
        regions += [f"region Goal = {box(*goal)}", f"region O = {box(*obs)}"]
        body = f"F[0,{T}] Goal & G[0,{T}] !O"
    elif template == "sequence":
        a = s.region((0.3, 0.6), near=x0, reach=reach * 0.4)
        b = s.region((0.3, 0.6), near=(a[0] + a[1]) / 2, reach=reach * 0.4)
        obs = s.region((0.4, 1.0))
        mid = int(round(T / 2 / 5) * 5)
        regions += [f"region A = {box(*a)}", f"region B = {box(*b)}", f"region O = {box(*obs)}"]
        body = f"F[0,{mid}] A & F[{mid},{T}] B & G[0,{T}] !O"
    elif template == "either_or":
        a = s.region((0.3, 0.6), near=x0, reach=reach * 0.7)
        b = s.region((0.3, 0.6), near=x0, reach=reach * 0.7)
        obs = s.region((0.4, 1.0))
        hold = int(rng.choice([2, 3, 5]))
        regions += [f"region A = {box(*a)}", f"region B = {box(*b)}", f"region O = {box(*obs)}"]
        body = f"F[0,{T - hold}] G[0,{hold}] (A | B) & G[0,{T}] !O"
    elif template == "key_door":
        key = s.region((0.3, 0.5), near=x0, reach=reach * 0.35)
        door = s.region((0.4, 0.7), near=x0, reach=reach * 0.4)
        goal = s.region((0.3, 0.6), near=(door[0] + door[1]) / 2, reach=reach * 0.35)
        regions += [f"region Key = {box(*key)}", f"region Door = {box(*door)}",
                    f"region Goal = {box(*goal)}"]
        body = f"(!Door U[0,{T}] Key) & F[0,{T}] Goal"
    else:
        raise ValueError(template)
    stl = f"signal x, y\nhorizon {T}\n\n" + "\n".join(regions) + f"\n\nspec {body}\n"
    return Task(f"t{index:02d}-{template}", template, T, stl, _settings([float(v) for v in x0]))


def generate(count: int, seed: int) -> list[Task]:
    """``count`` tasks, templates in turn, from one seed."""
    rng = np.random.default_rng(seed)
    tasks = []
    for i in range(count):
        template = TEMPLATES[i % len(TEMPLATES)]
        for _ in range(50):
            try:
                tasks.append(make_task(i, template, rng))
                break
            except RuntimeError:
                continue
    return tasks


def _run(cmd: list[str], env: dict[str, str]) -> tuple[int, str, float, float]:
    """Exit code, output, wall seconds and CPU seconds (user + system) of one process: on a
    shared machine the CPU time is what the stage costs one core."""
    start = time.perf_counter()
    with tempfile.TemporaryFile("w+") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, text=True, env=env)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        text = out.read()
    return proc.returncode, text, time.perf_counter() - start, usage.ru_utime + usage.ru_stime


def _last_line(text: str) -> str:
    lines = [ln.strip() for ln in text.replace("\r", "\n").splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith(("error", "pinstt:"))]
    return (errors or lines or [""])[-1]


def run_task(task: Task, folder: Path, python: str) -> Result:
    """Write the task's files and run plan, sample, train, verify on them."""
    import yaml

    res = Result(task)
    stl, case = folder / f"{task.name}.stl", folder / f"{task.name}.yaml"
    stl.write_text(task.stl)
    case.write_text(yaml.safe_dump(task.settings, sort_keys=False))
    out = folder / task.name
    out.mkdir(exist_ok=True)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    pinstt = [python, "-c", "import sys; from pinstt.cli import main; sys.exit(main())"]
    rc, text, wall, cpu = _run(pinstt + ["plan", "--case", str(case), "-o",
                                         str(out / "plan.npz"), "--quiet"], env)
    res.add("plan", wall, cpu)
    has_plan = rc == 0
    res.plan = "plan" if has_plan else {3: "infeasible", 6: "none"}.get(rc, f"exit {rc}")
    if not has_plan:
        res.note = "plan: " + _last_line(text)[:100]
    rc, text, wall, cpu = _run(pinstt + ["sample", "--case", str(case), "-o",
                                         str(out / "collocation.npz")], env)
    res.add("sample", wall, cpu)
    if rc:
        res.note = "sample: " + _last_line(text)[:100]
        return res
    train = pinstt + ["train", "--case", str(case), "--collocation", str(out / "collocation.npz"),
                      "-o", str(out / "tube.npz"), "--quiet"]
    if has_plan:
        train += ["--plan", str(out / "plan.npz")]
    rc, text, wall, cpu = _run(train, env)
    res.add("train", wall, cpu)
    if rc:
        res.note = f"train exit {rc}: " + _last_line(text)[:140]
        return res
    rc, text, wall, cpu = _run(pinstt + ["verify", "--case", str(case), "--tube",
                                         str(out / "tube.npz"), "-o",
                                         str(out / "certificate.json")], env)
    res.add("verify", wall, cpu)
    cert_path = out / "certificate.json"
    if cert_path.exists():
        cert = json.loads(cert_path.read_text())
        res.certified = bool(cert.get("passed"))
        res.tracking = bool((cert.get("tracking") or {}).get("proven"))
        failed = [c["name"] for c in cert.get("checks", []) if not c.get("passed")]
        if failed and not res.note:
            res.note = "failed: " + ", ".join(failed)
    elif not res.note:
        res.note = f"verify exit {rc}: " + _last_line(text)[:120]
    if rc and not res.note:
        res.note = f"verify exit {rc}: " + _last_line(text)[:120]
    return res


def table(results: list[Result]) -> str:
    """The per-task table and the summary line."""
    head = (f"{'task':<16} {'T s':>4} {'plan':<10} {'plan s':>6} {'train s':>7} {'verify s':>8} "
            f"{'total s':>7} {'cpu s':>6} {'tube':<5} {'track':<5} note")
    rows = [head]
    yes = lambda b: "yes" if b else "no"  # noqa: E731
    for r in results:
        rows.append(f"{r.task.name:<16} {r.task.horizon:>4} {r.plan:<10} {r.plan_s:>6.2f} "
                    f"{r.train_s:>7.2f} {r.verify_s:>8.2f} {r.total_s:>7.2f} {r.cpu_s:>6.2f} "
                    f"{yes(r.certified):<5} {yes(r.tracking):<5} {r.note}")
    planned = [r for r in results if r.plan == "plan"]
    both = [r for r in planned if r.certified and r.tracking]
    upto80 = [r for r in results if r.task.horizon <= 80]
    median = statistics.median([r.total_s for r in upto80]) if upto80 else float("nan")
    cpu = statistics.median([r.cpu_s for r in upto80]) if upto80 else float("nan")
    rows.append(
        f"summary: {len(both)}/{len(planned)} tasks with a plan certified with tracking proven "
        f"on the first run ({sum(r.certified for r in planned)}/{len(planned)} tube part); "
        f"{sum(r.certified for r in results)}/{len(results)} certified overall; median plan + "
        f"train + verify {median:.2f} s wall, {cpu:.2f} s CPU, over the {len(upto80)} tasks "
        f"with T <= 80 s (separate processes, one thread each)")
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=10, help="number of tasks (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="generator seed (default 0)")
    parser.add_argument("--jobs", type=int, default=1, help="tasks run at once (default 1)")
    parser.add_argument("--keep", type=Path, help="write the tasks here and keep them")
    parser.add_argument("--only", nargs="+", help="run only these task names")
    args = parser.parse_args()
    tasks = generate(args.tasks, args.seed)
    if args.only:
        tasks = [t for t in tasks if t.name in args.only]
    with tempfile.TemporaryDirectory(prefix="pinstt-new-tasks-") as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            results = list(pool.map(lambda t: run_task(t, folder, sys.executable), tasks))
    print(table(results))


if __name__ == "__main__":
    main()
