"""The paper's figures from a simulation MCAP alone (no rerun): PNG via matplotlib's Agg canvas.

Figures: ``<stem>_spacetime.png`` (2-D agents: x, y, t with the tube's circles; 3-D: x, y, z with
tube spheres), ``<stem>_topdown.png`` (x-y projection: tube snapshots, trajectories, regions),
``<stem>_signals.png`` (velocity, input, velocity error vs funnel, tube margin against time).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from pinstt.artifacts import atomic_path
from pinstt.errors import ArtifactError
from pinstt.sim.mcap_log import read_metadata, read_topics

_TOPICS = ("/state", "/control", "/funnel", "/tube", "/margin")
_AGENT_COLORS = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown")


class RunLog:
    """The arrays of one simulation log: t (T,), x, v (T, L, m), u, e_v (T, L, p), gamma (T, p),
    c (T, m), agent_r (T, K), margin_min (T,), plus the run's metadata."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        """Read ``path`` (an MCAP written by ``write_simulation_log``)."""
        try:
            self.meta = read_metadata(path)
            topics = read_topics(path, _TOPICS)
        except FileNotFoundError:
            raise ArtifactError(f"{path}: no such log") from None
        except Exception as exc:  # noqa: BLE001 - a corrupt file of any kind
            raise ArtifactError(f"{path}: not a readable MCAP log ({exc})") from None
        missing = [t for t in _TOPICS if t not in topics]
        if missing or "signal_dim" not in self.meta:
            raise ArtifactError(f"{path}: not a pinstt simulation log (missing "
                                f"{', '.join(missing) or 'run metadata'})")

        def stack(topic: str, key: str) -> np.ndarray:
            return np.array([msg[key] for _, msg in topics[topic]], dtype=float)

        self.t = stack("/state", "t")
        self.x, self.v = stack("/state", "x"), stack("/state", "v")
        self.u = stack("/control", "u")
        self.e_v, self.gamma = stack("/funnel", "e_v"), stack("/funnel", "gamma")
        self.c = stack("/tube", "c")
        self.agent_r = stack("/tube", "agent_r").reshape(len(self.t), -1)
        self.margin_min = stack("/margin", "min")
        self.agents = int(self.meta.get("agents", 1))
        self.block = int(self.meta["signal_dim"]) // self.agents
        self.input_limit = np.asarray(self.meta.get("input_limit", []), dtype=float)
        self.velocity_limit = np.asarray(self.meta.get("velocity_limit", []), dtype=float)
        self.regions: list[dict[str, Any]] = list(self.meta.get("regions", []))
        names = self.meta.get("components") or ["x", "y", "z"][:self.block]
        self.names = tuple(str(n) for n in names)[:self.block]
        if len(self.names) < self.block:
            self.names = tuple(f"s{j}" for j in range(self.block))
        model = str((self.meta.get("plant") or {}).get("model", ""))
        self.input_unit = "N·m" if model == "franka" else "m/s²"

    def signal_names(self) -> list[str]:
        """Flat names of the signal's components (``x``; ``a1.x`` per agent when several)."""
        if self.agents == 1:
            return list(self.names)
        return [f"a{g + 1}.{n}" for g in range(self.agents) for n in self.names]

    def input_names(self) -> list[str]:
        """Names of the input's components: the signal's when they match, else joint numbers."""
        p = self.u.shape[2]
        return self.signal_names() if p == self.agents * self.block else [
            f"joint {j + 1}" for j in range(p)]

    def agent(self, arr: np.ndarray, g: int) -> np.ndarray:
        """Agent g's axes of a (..., m) array."""
        return arr[..., g * self.block:(g + 1) * self.block]


def _save(fig: Figure, path: Path) -> Path:
    """Render ``fig`` to PNG at ``path`` atomically."""
    FigureCanvasAgg(fig)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    return path


def _snapshots(n: int, count: int = 12) -> np.ndarray:
    """About ``count`` evenly spread sample indices out of n (first and last included)."""
    return np.unique(np.linspace(0, n - 1, min(count, n)).round().astype(int))


def _draw_regions_2d(ax: Any, regions: Sequence[dict[str, Any]]) -> None:
    """Regions projected on the x-y plane."""
    for prim in regions:
        color, centre = prim["color"], prim.get("center", [])
        if prim["shape"] == "ball" or (prim["shape"] == "cylinder" and prim.get("axis", 2) == 2):
            patch = Circle(centre[:2], prim["radius"], color=color)
        elif prim["shape"] == "box":
            half = prim["half"]
            patch = Rectangle((centre[0] - half[0], centre[1] - half[1]), 2 * half[0],
                              2 * half[1], color=color)
        else:
            continue
        ax.add_patch(patch)
        ax.annotate(prim["name"], centre[:2], ha="center", va="center", fontsize=8)


def _sphere_wire(ax: Any, centre: Sequence[float], radius: float, color: Any,
                 alpha: float) -> None:
    """A coarse wireframe sphere on a 3-D axis."""
    uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
    ax.plot_wireframe(centre[0] + radius * np.cos(uu) * np.sin(vv),
                      centre[1] + radius * np.sin(uu) * np.sin(vv),
                      centre[2] + radius * np.cos(vv), color=color, alpha=alpha, linewidth=0.5)


def _draw_regions_3d(ax: Any, regions: Sequence[dict[str, Any]],
                     z_span: tuple[float, float]) -> None:
    """Balls, z-cylinders (over ``z_span``) and box edges on a 3-D axis."""
    for prim in regions:
        color, centre = prim["color"][:3], prim.get("center", [])
        if prim["shape"] == "ball" and len(centre) == 3:
            _sphere_wire(ax, centre, prim["radius"], color, 0.4)
        elif prim["shape"] == "cylinder" and prim.get("axis", 2) == 2:
            ang, zz = np.meshgrid(np.linspace(0, 2 * np.pi, 20), np.linspace(*z_span, 4))
            ax.plot_wireframe(centre[0] + prim["radius"] * np.cos(ang),
                              centre[1] + prim["radius"] * np.sin(ang), zz, color=color,
                              alpha=0.4, linewidth=0.5)
        elif prim["shape"] == "box" and len(centre) == 3:
            lo = np.asarray(centre) - prim["half"]
            hi = np.asarray(centre) + prim["half"]
            for a in range(3):
                for b0 in (lo, hi):
                    for b1 in (lo, hi):
                        o = [(a + 1) % 3, (a + 2) % 3]
                        p0, p1 = lo.copy(), hi.copy()
                        p0[o[0]] = p1[o[0]] = b0[o[0]]
                        p0[o[1]] = p1[o[1]] = b1[o[1]]
                        ax.plot(*zip(p0, p1), color=color, alpha=0.6, linewidth=0.8)


def _spacetime(run: RunLog, path: Path) -> Path:
    """Space-time figure: (x, y, t) for 2-D agents, (x, y, z) for 3-D, (t, x) for 1-D."""
    fig = Figure(figsize=(7, 6))
    snaps = _snapshots(len(run.t))
    if run.block == 1:
        ax = fig.add_subplot()
        for g in range(run.agents):
            col = _AGENT_COLORS[g % len(_AGENT_COLORS)]
            cg, rg = run.agent(run.c, g)[:, 0], run.agent_r[:, g]
            ax.fill_between(run.t, cg - rg, cg + rg, color=col, alpha=0.2, label=f"tube {g}")
            ax.plot(run.t, run.agent(run.x, g)[:, :, 0], color=col, linewidth=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{run.names[0]} [m]")
        ax.legend(fontsize=8)
        return _save(fig, path)
    ax = fig.add_subplot(projection="3d")
    ring = np.linspace(0, 2 * np.pi, 48)
    for g in range(run.agents):
        col = _AGENT_COLORS[g % len(_AGENT_COLORS)]
        cg, xg = run.agent(run.c, g), run.agent(run.x, g)
        if run.block == 2:
            for k in snaps:
                rk = run.agent_r[k, g]
                ax.plot(cg[k, 0] + rk * np.cos(ring), cg[k, 1] + rk * np.sin(ring),
                        np.full_like(ring, run.t[k]), color=col, alpha=0.35, linewidth=0.8)
            ax.plot(cg[:, 0], cg[:, 1], run.t, color=col, linestyle=":", linewidth=0.8,
                    label="tube centre" if g == 0 else None)
            for i in range(xg.shape[1]):
                ax.plot(xg[:, i, 0], xg[:, i, 1], run.t, color=col, linewidth=1.2,
                        label=(f"agent {g + 1}" if run.agents > 1 else "trajectory")
                        if i == 0 else None)
        else:
            for k in snaps:
                _sphere_wire(ax, cg[k, :3], run.agent_r[k, g], col, 0.15)
            for i in range(xg.shape[1]):
                ax.plot(xg[:, i, 0], xg[:, i, 1], xg[:, i, 2], color=col, linewidth=1.2,
                        label="trajectory (tube spheres at snapshots)" if i == 0 else None)
    if run.block == 3:
        _draw_regions_3d(ax, run.regions, (float(run.x[..., 2].min()) - 0.5,
                                           float(run.x[..., 2].max()) + 0.5))
        ax.set_aspect("equal")
    ax.set_xlabel(f"{run.names[0]} [m]")
    ax.set_ylabel(f"{run.names[1]} [m]")
    ax.set_zlabel("t [s]" if run.block == 2 else f"{run.names[2]} [m]")
    ax.set_title("trajectory in the spatiotemporal tube")
    ax.legend(fontsize=7, loc="upper left")
    return _save(fig, path)


def _topdown(run: RunLog, path: Path) -> Path:
    """x-y projection with tube circles at snapshots, trajectories and regions."""
    fig = Figure(figsize=(6.5, 6))
    ax = fig.add_subplot()
    _draw_regions_2d(ax, run.regions)
    for g in range(run.agents):
        col = _AGENT_COLORS[g % len(_AGENT_COLORS)]
        cg, xg = run.agent(run.c, g), run.agent(run.x, g)
        for k in _snapshots(len(run.t)):
            ax.add_patch(Circle(cg[k, :2], run.agent_r[k, g], fill=False, edgecolor=col,
                                alpha=0.5, linestyle="--", linewidth=0.8))
        for i in range(xg.shape[1]):
            ax.plot(xg[:, i, 0], xg[:, i, 1], color=col, linewidth=1.2,
                    label=(f"agent {g + 1}" if run.agents > 1 else "trajectory")
                    if i == 0 else None)
        ax.plot(xg[0, :, 0], xg[0, :, 1], "o", color=col, markersize=4,
                label="start" if g == 0 else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel(f"{run.names[0]} [m]")
    ax.set_ylabel(f"{run.names[1]} [m]")
    ax.set_title("top-down projection (tube snapshots dashed)")
    ax.legend(fontsize=8)
    return _save(fig, path)


def _signals(run: RunLog, path: Path) -> Path:
    """Velocity, input, velocity error vs funnel and tube margin against time, with limits."""
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    first = 0  # the first logged rollout carries the per-axis curves
    names, inputs = run.signal_names(), run.input_names()
    for j in range(run.v.shape[2]):
        axes[0, 0].plot(run.t, run.v[:, first, j], linewidth=0.9,
                        label=f"v_{names[j]}" if j < len(names) else f"v{j}")
    if run.velocity_limit.size and run.velocity_limit.size == run.v.shape[2]:
        for s in (1, -1):
            axes[0, 0].axhline(s * run.velocity_limit.max(), color="k", linestyle="--",
                               linewidth=0.8, label="limit" if s == 1 else None)
    axes[0, 0].set_title("velocity (rollout 0) and limit")
    axes[0, 0].set_ylabel("velocity [m/s]")
    for j in range(run.u.shape[2]):
        axes[0, 1].plot(run.t, run.u[:, first, j], linewidth=0.7, label=f"u ({inputs[j]})")
    for s in (1, -1):
        for i, lim in enumerate(np.unique(run.input_limit)):
            axes[0, 1].axhline(s * lim, color="k", linestyle="--", linewidth=0.8,
                               label="bound" if s == 1 and i == 0 else None)
    axes[0, 1].set_title("input and its bound")
    axes[0, 1].set_ylabel(f"input [{run.input_unit}]")
    axes[1, 0].plot(run.t, np.max(np.abs(run.e_v[:, first, :]), axis=1), linewidth=0.9,
                    label="max |e_v,i|")
    axes[1, 0].plot(run.t, run.gamma.min(axis=1), "k--", linewidth=0.9, label="gamma_v")
    axes[1, 0].set_yscale("log")
    axes[1, 0].set_title("velocity error vs funnel")
    axes[1, 0].set_ylabel("velocity error [m/s]")
    axes[1, 1].plot(run.t, run.margin_min, linewidth=0.9, label="margin")
    axes[1, 1].axhline(0.0, color="r", linewidth=0.8, label="tube boundary")
    axes[1, 1].set_title("tube margin r - ||x - c|| (min over rollouts)")
    axes[1, 1].set_ylabel("margin [m]")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    for ax in axes.ravel():
        if len(ax.get_lines()) <= 12:
            ax.legend(fontsize=7, loc="upper right")
    return _save(fig, path)


def plot_run(mcap_path: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write the run's figures as PNG into ``out_dir``; return their paths.

    Space-time and top-down figures need agents of 1 to 3 (space-time) or 2 to 3 (top-down)
    dimensions; the time-series figure is always made.
    """
    run = RunLog(mcap_path)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(mcap_path).stem
    paths = []
    if run.block <= 3:
        paths.append(_spacetime(run, out / f"{stem}_spacetime.png"))
    if 2 <= run.block <= 3:
        paths.append(_topdown(run, out / f"{stem}_topdown.png"))
    paths.append(_signals(run, out / f"{stem}_signals.png"))
    return paths


def plot_methods(runs: Sequence[tuple[str, np.ndarray]], regions: Sequence[dict[str, Any]],
                 path: str | os.PathLike[str], title: str,
                 names: Sequence[str] = ("x", "y")) -> Path:
    """Every method's planar trajectory on one task: runs are (label, x (N, 2)) pairs."""
    fig = Figure(figsize=(6.5, 6))
    ax = fig.add_subplot()
    _draw_regions_2d(ax, regions)
    styles = ("-", "--", "-.", ":")
    for i, (label, x) in enumerate(runs):
        ax.plot(x[:, 0], x[:, 1], linestyle=styles[i % len(styles)], linewidth=1.3, label=label)
    if runs:
        ax.plot(*runs[0][1][0, :2], "ko", markersize=4, label="start")
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlim(-1.5, 1.5)
    ax.set_ylim(-1.5, 1.5)
    ax.set_xlabel(f"{names[0]} [m]")
    ax.set_ylabel(f"{names[1]} [m]")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    return _save(fig, Path(path))
