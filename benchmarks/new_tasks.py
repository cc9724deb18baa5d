"""New tasks, first try: seeded 2-D tasks nobody tuned for, run through the real CLI stages.

    python benchmarks/new_tasks.py [--tasks 10] [--seed 0] [--jobs 1] [--keep DIR]

Each task is a random box workspace with one of twelve templates (reach-avoid, sequence,
either-or, key-before-door until, 2-4 agents with separation, a recurrence ``G F``, an until
chain of 2-3 keys and doors, 6-8 agents, 3-D reach-avoid, a 200-300 s tour, a corridor
narrower than 1 m, reach-and-stay ``F G``), a horizon of 20-100 s (the tour 200-300 s) and the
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
TEMPLATES = ("reach_avoid", "sequence", "either_or", "key_door", "agents", "recurrence",
             "key_chain", "swarm", "three_d", "long_tour", "corridor", "stay")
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


def _planar(name: str, template: str, horizon: int, regions: list[str], body: str,
            x0: np.ndarray) -> Task:
    """A one-robot 2-D task."""
    stl = f"signal x, y\nhorizon {horizon}\n\n" + "\n".join(regions) + f"\n\nspec {body}\n"
    return Task(name, template, horizon, stl, _settings([float(v) for v in x0]))


def make_recurrence(name: str, rng: np.random.Generator) -> Task:
    """``G[0,T-W] (F[0,W] A & F[0,W] B)``: both regions in every W-second window."""
    period = int(rng.choice([20, 25, 30]))
    horizon = int(period * rng.choice([3, 4]))
    gap = float(rng.uniform(0.1, 0.15)) * period       # centre distance, m
    angle = float(rng.uniform(0, np.pi))
    x0 = np.zeros(2)
    b = gap * np.array([np.cos(angle), np.sin(angle)])
    regions = ["region A = ball([0.00, 0.00], 0.60)", f"region B = ball([{b[0]:.2f}, {b[1]:.2f}], 0.60)"]
    body = f"G[0,{horizon - period}] (F[0,{period}] A & F[0,{period}] B)"
    return _planar(name, "recurrence", horizon, regions, body, x0)


def make_key_chain(name: str, rng: np.random.Generator) -> Task:
    """``(!D1 U K1) & ... & (!Dk U Kk) & F Goal``: k = 2 or 3 keys, each before its door."""
    keys = int(rng.integers(2, 4))
    horizon = int(rng.choice(np.arange(60, 101, 10)))
    reach = TRAVEL_SPEED * horizon
    s = Sampler(rng, np.full(2, float(np.clip(reach * 0.8, 5.0, 10.0))))
    x0 = s.point(0.5)
    s.mark(x0, 0.6)
    regions, parts = [], []
    for k in range(1, keys + 1):
        key = s.region((0.3, 0.5), near=x0, reach=reach * 0.3)
        door = s.region((0.4, 0.6), near=x0, reach=reach * 0.4)
        regions += [f"region K{k} = {box(*key)}", f"region D{k} = {box(*door)}"]
        parts.append(f"(!D{k} U[0,{horizon}] K{k})")
    goal = s.region((0.3, 0.6), near=x0, reach=reach * 0.4)
    regions.append(f"region Goal = {box(*goal)}")
    body = " & ".join(parts) + f" & F[0,{horizon}] Goal"
    return _planar(name, "key_chain", horizon, regions, body, x0)


def make_swarm(name: str, rng: np.random.Generator) -> Task:
    """6-8 agents in a row, each to its own goal across the floor, 0.2 m apart at all times."""
    k = int(rng.integers(6, 9))
    horizon = int(rng.choice([20, 30, 40]))
    depth = float(rng.uniform(0.15, 0.25)) * horizon
    shift = float(rng.uniform(-1.0, 1.0))
    names = [f"a{i + 1}" for i in range(k)]
    starts = [np.array([1.2 * i, 0.0]) for i in range(k)]
    regions, goals = [], []
    for i, p in enumerate(starts):
        c = p + np.array([shift, depth])
        regions.append(f"region G{i + 1} = {box(c - 0.35, c + 0.35)}")
        goals.append(f"F[0,{horizon}] a{i + 1} in G{i + 1}")
    pairs = " & ".join(f"dist({a}, {b}) >= 0.2" for a, b in itertools.combinations(names, 2))
    body = " & ".join(goals) + f"\n   & G[0,{horizon}] ({pairs})"
    stl = (f"agents {', '.join(names)} : x, y\nhorizon {horizon}\n\n" + "\n".join(regions)
           + f"\n\nspec {body}\n")
    return Task(name, "swarm", horizon, stl, _settings([float(v) for p in starts for v in p]))


def make_three_d(name: str, rng: np.random.Generator) -> Task:
    """3-D reach-avoid: a goal box beyond an obstacle box, within a 3-D workspace."""
    horizon = int(rng.choice(np.arange(20, 61, 10)))
    reach = TRAVEL_SPEED * horizon
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    goal = direction * reach * float(rng.uniform(0.5, 0.8))
    obstacle = goal * float(rng.uniform(0.4, 0.6)) + rng.normal(scale=0.2, size=3)
    half_o = rng.uniform(0.2, 0.4, 3)
    f = lambda v: ", ".join(f"{x:.2f}" for x in v)  # noqa: E731
    regions = [f"region Goal = corners([{f(goal - 0.4)}], [{f(goal + 0.4)}])",
               f"region O = corners([{f(obstacle - half_o)}], [{f(obstacle + half_o)}])"]
    body = f"F[0,{horizon - 1}] G[0,1] Goal & G[0,{horizon}] !O"
    stl = f"signal x, y, z\nhorizon {horizon}\n\n" + "\n".join(regions) + f"\n\nspec {body}\n"
    return Task(name, "three_d", horizon, stl, _settings([0.0, 0.0, 0.0]))


def make_long_tour(name: str, rng: np.random.Generator) -> Task:
    """A 200-300 s tour: 4-6 regions in turn, one window each, around one obstacle."""
    horizon = int(rng.choice([200, 250, 300]))
    stops = int(rng.integers(4, 7))
    s = Sampler(rng, np.full(2, 12.0))
    x0 = s.point(0.5)
    s.mark(x0, 0.6)
    window = horizon // stops
    regions, parts = [], []
    here = x0
    for i in range(stops):
        lo, hi = s.region((0.3, 0.6), near=here, reach=min(8.0, 0.3 * window))
        regions.append(f"region R{i} = {box(lo, hi)}")
        parts.append(f"F[{i * window},{(i + 1) * window}] R{i}")
        here = (lo + hi) / 2
    obs = s.region((0.4, 1.0))
    regions.append(f"region O = {box(*obs)}")
    body = " & ".join(parts) + f" & G[0,{horizon}] !O"
    return _planar(name, "long_tour", horizon, regions, body, x0)


def make_corridor(name: str, rng: np.random.Generator) -> Task:
    """Through a gap of 0.6-0.9 m between two walls to a goal beyond them."""
    horizon = int(rng.choice(np.arange(20, 61, 10)))
    gap = float(rng.uniform(0.6, 0.9))
    wall_x = float(rng.uniform(1.5, 2.5))
    centre = float(rng.uniform(-1.0, 1.0))
    thick = float(rng.uniform(0.2, 0.5))
    far = min(wall_x + 1.5 + TRAVEL_SPEED * horizon * 0.3, wall_x + 5.0)
    regions = [f"region W1 = {box(np.array([wall_x, centre + gap / 2]), np.array([wall_x + thick, 4.0]))}",
               f"region W2 = {box(np.array([wall_x, -4.0]), np.array([wall_x + thick, centre - gap / 2]))}",
               f"region Goal = {box(np.array([far, centre - 0.4]), np.array([far + 0.8, centre + 0.4]))}"]
    body = f"F[0,{horizon - 1}] G[0,1] Goal & G[0,{horizon}] !(W1 | W2)"
    return _planar(name, "corridor", horizon, regions, body, np.zeros(2))


def make_stay(name: str, rng: np.random.Generator) -> Task:
    """``F[0,a] G[0,T-a] Goal``: reach the goal and stay there to the end, avoiding a box."""
    horizon = int(rng.choice(np.arange(20, 81, 10)))
    reach = TRAVEL_SPEED * horizon
    s = Sampler(rng, np.full(2, float(np.clip(reach, 4.0, 10.0))))
    x0 = s.point(0.5)
    s.mark(x0, 0.6)
    goal = s.region((0.3, 0.6), near=x0, reach=reach * 0.5)
    obs = s.region((0.4, 1.0))
    arrive = int(round(horizon * float(rng.uniform(0.5, 0.7)) / 5) * 5)
    regions = [f"region Goal = {box(*goal)}", f"region O = {box(*obs)}"]
    body = f"F[0,{arrive}] G[0,{horizon - arrive}] Goal & G[0,{horizon}] !O"
    return _planar(name, "stay", horizon, regions, body, x0)


MAKERS = {"recurrence": make_recurrence, "key_chain": make_key_chain, "swarm": make_swarm,
          "three_d": make_three_d, "long_tour": make_long_tour, "corridor": make_corridor,
          "stay": make_stay}


def make_task(index: int, template: str, rng: np.random.Generator) -> Task:
    """One task of ``template``: geometry and timing drawn from ``rng``."""
    if template in MAKERS:
        return MAKERS[template](f"t{index:02d}-{template}", rng)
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
    # Python's bytecode cache on, as a user has it (without it every process recompiles pinstt)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    pinstt = [python, "-c", "import sys; from pinstt.commands.cli import main; sys.exit(main())"]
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
    head = (f"{'task':<18} {'T s':>4} {'plan':<10} {'plan s':>6} {'train s':>7} {'verify s':>8} "
            f"{'total s':>7} {'cpu s':>6} {'tube':<5} {'track':<5} note")
    rows = [head]
    yes = lambda b: "yes" if b else "no"  # noqa: E731
    for r in results:
        rows.append(f"{r.task.name:<18} {r.task.horizon:>4} {r.plan:<10} {r.plan_s:>6.2f} "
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
