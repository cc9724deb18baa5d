"""The paper's figures from a simulation MCAP alone (no rerun): PNG via matplotlib's Agg canvas.

Figures: ``<stem>_spacetime.png`` (2-D agents: x, y, t with the tube's circles; 3-D: x, y, z with
tube spheres), ``<stem>_topdown.png`` (x-y projection: tube snapshots, trajectories, regions),
``<stem>_signals.png`` (velocity, input, velocity error vs funnel, distance from the tube's
centre vs its radius against time; for the arm: end-effector x, y, z in the tube, joint speeds
and torques against their limits, joint velocity error vs funnel, end-effector velocity).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Rectangle
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from pinstt.case.robots import Robot, find
from pinstt.errors import ArtifactError
from pinstt.files.artifacts import atomic_path
from pinstt.sim.mcap_log import read_metadata, read_topics
from pinstt.sim.regions import ROLE_COLORS, ROLE_LABELS, role_name

_TOPICS = ("/state", "/control", "/funnel", "/tube", "/margin")
#: trajectory colours, one per agent, apart from the regions' red, green, blue and orange
_AGENT_COLORS = ("black", "tab:purple", "tab:cyan", "tab:brown", "tab:olive", "tab:pink")
#: line style per component of a multi-agent signal (the colour names the agent)
_COMPONENT_STYLES = ("-", "--", ":", "-.")


#: most signal components (and agents) a log may declare: a plot of more is unreadable anyway
MAX_SIGNAL_DIM = 64
#: region shapes the figures draw, and the fields each needs
_REGION_FIELDS = {"ball": ("center", "radius"), "box": ("center", "half"),
                  "cylinder": ("center", "radius")}


def _short(value: Any) -> str:
    """A metadata value for a message (at most 40 characters)."""
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _check_regions(regions: Any, bad: Any) -> list[dict[str, Any]]:
    """The log's region primitives, each field the figures read checked (finite numbers of the
    right lengths, a name, a colour); shapes the figures do not draw are kept as they are."""
    if not isinstance(regions, list):
        raise bad("metadata regions is not a list")
    out = []
    for k, prim in enumerate(regions):
        if not isinstance(prim, dict) or not isinstance(prim.get("shape"), str):
            raise bad(f"region {k} is not a mapping with a shape")
        fields = _REGION_FIELDS.get(prim["shape"])
        if fields is None:
            out.append(prim)
            continue
        try:
            centre = np.asarray(prim["center"], dtype=float)
            color = np.asarray(prim.get("color", (0.5, 0.5, 0.5, 0.45)), dtype=float)
            size = np.asarray(prim[fields[1]], dtype=float)
            axis = prim.get("axis", 2)
        except (KeyError, TypeError, ValueError):
            raise bad(f"region {k} ({prim['shape'][:20]}) lacks {' or '.join(fields)} or holds "
                      "non-numbers") from None
        ok = (centre.ndim == 1 and 2 <= centre.size <= 3 and np.all(np.isfinite(centre))
              and color.shape in ((3,), (4,)) and np.all((color >= 0) & (color <= 1))
              and np.all(np.isfinite(size)) and np.all(size >= 0)
              and (size.shape == () if fields[1] == "radius" else size.shape == centre.shape)
              and not isinstance(axis, bool) and axis in (0, 1, 2))
        if not ok:
            raise bad(f"region {k} ({prim['shape'][:20]}) has a malformed centre, size, axis or "
                      "colour")
        out.append({**prim, "name": str(prim.get("name", f"region {k}"))[:40],
                    "center": centre.tolist(), fields[1]: size.tolist(),
                    "color": color.tolist(), "axis": axis})
    return out


class RunLog:
    """The arrays of one simulation log: t (T,), x, v (T, L, m), u, e_v (T, L, p), gamma (T, p),
    c (T, m), agent_r (T, K), margin_min (T,), plus the run's metadata."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        """Read ``path`` (an MCAP written by ``write_simulation_log``) once; refuse a log whose
        metadata or messages are not what that writes (shapes, counts, finite numbers)."""
        from pinstt.files.inputs import LOG_LIMIT, read_input

        data = read_input(path, "log", limit=LOG_LIMIT)
        try:
            meta = read_metadata(path, data=data)
            topics = read_topics(path, _TOPICS, data=data)
        except Exception as exc:  # noqa: BLE001 - a corrupt file of any kind
            raise ArtifactError(f"{path}: not a readable MCAP log ({type(exc).__name__})") \
                from None
        missing = [t for t in _TOPICS if t not in topics]
        if missing or not isinstance(meta, dict) or "signal_dim" not in meta:
            raise ArtifactError(f"{path}: not a pinstt simulation log (missing "
                                f"{', '.join(missing) or 'run metadata'})")
        self.meta = meta

        def bad(what: str) -> ArtifactError:
            return ArtifactError(f"{path}: not a pinstt simulation log ({what})")

        def count(key: str, default: int | None, most: int) -> int:
            value = meta.get(key, default)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= most:
                raise bad(f"metadata {key} is {_short(value)}, expected a whole number from 1 "
                          f"to {most}")
            return value

        dim = count("signal_dim", None, MAX_SIGNAL_DIM)
        self.agents = count("agents", 1, MAX_SIGNAL_DIM)
        if dim % self.agents:
            raise bad(f"signal_dim {dim} is not a multiple of agents {self.agents}")
        self.block = dim // self.agents

        def stack(topic: str, key: str, ndim: int) -> np.ndarray:
            try:
                values = np.array([msg[key] for _, msg in topics[topic]], dtype=float)
            except (KeyError, TypeError, ValueError, OverflowError):
                raise bad(f"the {topic} messages' '{key}' are missing, ragged or not numbers") \
                    from None
            if values.ndim != ndim or values.shape[0] != len(topics["/state"]):
                raise bad(f"the {topic} messages' '{key}' have shape {values.shape}, expected "
                          f"{ndim} axes with one row per state message")
            return values

        if not topics["/state"]:
            raise bad("no /state messages")
        self.t = stack("/state", "t", 1)
        self.x, self.v = stack("/state", "x", 3), stack("/state", "v", 3)
        self.u = stack("/control", "u", 3)
        self.e_v, self.gamma = stack("/funnel", "e_v", 3), stack("/funnel", "gamma", 2)
        self.c = stack("/tube", "c", 2)
        self.agent_r = stack("/tube", "agent_r", 2)
        self.margin_min = stack("/margin", "min", 1)
        rollouts = self.x.shape[1]
        for name, arr, shape in (("x", self.x, (rollouts, dim)), ("v", self.v, (rollouts, dim)),
                                 ("c", self.c, (dim,)), ("agent_r", self.agent_r, (self.agents,)),
                                 ("u", self.u, (rollouts, self.u.shape[2])),
                                 ("e_v", self.e_v, (rollouts, self.u.shape[2])),
                                 ("gamma", self.gamma, (self.u.shape[2],))):
            if arr.shape[1:] != shape:
                raise bad(f"'{name}' has rows of shape {arr.shape[1:]}, expected {shape} for "
                          f"signal_dim {dim} and {self.agents} agent(s)")
        if not np.all(np.isfinite(self.t)) or np.any(np.diff(self.t) < 0):
            raise bad("the /state times are not finite and increasing")
        try:
            self.input_limit = np.asarray(meta.get("input_limit", []), dtype=float).reshape(-1)
            self.velocity_limit = np.asarray(meta.get("velocity_limit", []),
                                             dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise bad("metadata input_limit or velocity_limit is not a list of numbers") \
                from None
        self.regions: list[dict[str, Any]] = _check_regions(meta.get("regions", []), bad)
        names = meta.get("components") or ["x", "y", "z"][:self.block]
        names = names if isinstance(names, list) else []
        self.names = tuple(str(n)[:40] for n in names)[:self.block]
        if len(self.names) < self.block:
            self.names = tuple(f"s{j}" for j in range(self.block))
        agent_names = meta.get("agent_names") or []
        agent_names = [str(a)[:40] for a in agent_names] if isinstance(agent_names, list) else []
        self.agent_names = tuple(agent_names) if len(agent_names) == self.agents else tuple(
            f"a{g + 1}" for g in range(self.agents))
        plant = meta.get("plant")
        # the robot's declared panels and units (a model this pinstt does not know: the signal's)
        declared = find(plant.get("model")) if isinstance(plant, dict) else None
        declared = declared or Robot("", "")             # every default: the signal's panels
        self.arm = declared.joint_panels
        self.input_unit, self.funnel_unit = declared.input_unit, declared.funnel_unit
        dq = [msg.get("dq") if isinstance(msg, dict) else None for _, msg in topics["/state"]]
        try:
            self.dq = np.array(dq, dtype=float) if dq and all(d is not None for d in dq) else None
        except (TypeError, ValueError):
            raise bad("the /state messages' 'dq' are ragged or not numbers") from None

    def signal_names(self) -> list[str]:
        """Flat names of the signal's components (``x``; ``a1.x`` per agent when several)."""
        if self.agents == 1:
            return list(self.names)
        return [f"{a}.{n}" for a in self.agent_names for n in self.names]

    def agent_label(self, g: int) -> str:
        """Agent g's name in a legend (``trajectory`` for a single agent)."""
        return f"agent {self.agent_names[g]}" if self.agents > 1 else "trajectory"

    def distance(self) -> np.ndarray:
        """(T, L, K) distance of each logged rollout's agent from its tube centre, ||x_g - c_g||."""
        return np.stack([np.linalg.norm(self.agent(self.x, g) - self.agent(self.c, g)[:, None, :],
                                        axis=-1) for g in range(self.agents)], axis=-1)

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


def _draw_regions_2d(ax: Any, regions: Sequence[dict[str, Any]], small: float = 0.0,
                     labels: bool = True) -> None:
    """Regions projected on the x-y plane, each named: at its centre, or just above it when
    its half-size is under ``small`` (m), where a start marker or the tube would cover it."""
    for prim in regions:
        color, centre = prim["color"], prim.get("center", [])
        if prim["shape"] == "ball" or (prim["shape"] == "cylinder" and prim.get("axis", 2) == 2):
            patch = Circle(centre[:2], prim["radius"], color=color)
            half_y = prim["radius"]
        elif prim["shape"] == "box":
            half = prim["half"]
            patch = Rectangle((centre[0] - half[0], centre[1] - half[1]), 2 * half[0],
                              2 * half[1], color=color)
            half_y = half[1]
        else:
            continue
        ax.add_patch(patch)
        if not labels:
            continue
        if half_y < small:
            ax.annotate(prim["name"], (centre[0], centre[1] + half_y), ha="center", va="bottom",
                        fontsize=7, xytext=(0, 1), textcoords="offset points")
        else:  # inside, above the centre, which a path through the region would cover
            ax.annotate(prim["name"], (centre[0], centre[1] + 0.6 * half_y), ha="center",
                        va="center", fontsize=8, bbox={"boxstyle": "round,pad=0.1", "fc": "white",
                                                       "ec": "none", "alpha": 0.6})


def _sphere_wire(ax: Any, centre: Sequence[float], radius: float, color: Any,
                 alpha: float) -> None:
    """A coarse wireframe sphere on a 3-D axis."""
    uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 16), np.linspace(0, np.pi, 9))
    ax.plot_wireframe(centre[0] + radius * np.cos(uu) * np.sin(vv),
                      centre[1] + radius * np.sin(uu) * np.sin(vv),
                      centre[2] + radius * np.cos(vv), color=color, alpha=alpha, linewidth=0.8)


def _draw_regions_3d(ax: Any, regions: Sequence[dict[str, Any]],
                     z_span: tuple[float, float]) -> None:
    """Balls, z-cylinders (over ``z_span``) and box edges on a 3-D axis, each named."""
    for prim in regions:
        color, centre = prim["color"][:3], prim.get("center", [])
        if prim["shape"] == "ball" and len(centre) == 3:
            _sphere_wire(ax, centre, prim["radius"], color, 0.4)
            top = (centre[0], centre[1], centre[2] + prim["radius"])
        elif prim["shape"] == "cylinder" and prim.get("axis", 2) == 2:
            ang, zz = np.meshgrid(np.linspace(0, 2 * np.pi, 20), np.linspace(*z_span, 4))
            ax.plot_wireframe(centre[0] + prim["radius"] * np.cos(ang),
                              centre[1] + prim["radius"] * np.sin(ang), zz, color=color,
                              alpha=0.4, linewidth=0.5)
            top = (centre[0], centre[1], z_span[1])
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
            top = (centre[0], centre[1], hi[2])
        else:
            continue
        ax.text(*top, f" {prim['name']}", fontsize=7, color="0.25")


def _draw_regions_xyt(ax: Any, regions: Sequence[dict[str, Any]], t_end: float) -> None:
    """Planar regions in an (x, y, t) axis: obstacles as prisms over [0, t_end] (avoided at
    every time), the other regions outlined on the t = 0 floor, each named."""
    ring = np.linspace(0, 2 * np.pi, 40)
    for prim in regions:
        color, centre = prim["color"][:3], prim.get("center", [])
        if prim["shape"] == "ball" or (prim["shape"] == "cylinder" and prim.get("axis", 2) == 2):
            px = centre[0] + prim["radius"] * np.cos(ring)
            py = centre[1] + prim["radius"] * np.sin(ring)
        elif prim["shape"] == "box":
            hx, hy = prim["half"][:2]
            px = centre[0] + np.array([-hx, hx, hx, -hx, -hx])
            py = centre[1] + np.array([-hy, -hy, hy, hy, -hy])
        else:
            continue
        if role_name(prim) == "avoid":
            for tk in (0.0, t_end):
                ax.plot(px, py, np.full_like(px, tk), color=color, alpha=0.6, linewidth=0.7)
            for i in range(0, len(px) - 1, max(1, (len(px) - 1) // 8)):
                ax.plot([px[i]] * 2, [py[i]] * 2, [0.0, t_end], color=color, alpha=0.35,
                        linewidth=0.6)
            ax.text(centre[0], centre[1], t_end, prim["name"], fontsize=7, color="0.25")
        else:
            ax.plot(px, py, np.zeros_like(px), color=color, alpha=0.9, linewidth=1.0)
            ax.text(centre[0], centre[1], 0.0, prim["name"], fontsize=6, color="0.25")


def _region_handles(regions: Sequence[dict[str, Any]]) -> list[Any]:
    """Legend entries for the roles of the drawn regions (what the formula does with them)."""
    present = {role_name(prim) for prim in regions}
    return [Patch(color=ROLE_COLORS[role], label=ROLE_LABELS[role])
            for role in ROLE_LABELS if role in present]


def _run_title(run: RunLog) -> str:
    """``<case>, scenario '<name>'`` (and the rollouts) for a figure's title, as far as known."""
    case, scenario = run.meta.get("case"), run.meta.get("scenario")
    words = [str(case)] if case else []
    if scenario:
        words.append(f"scenario '{scenario}'")
    rollouts = int(run.meta.get("rollouts", 1))
    if rollouts > 1:
        words.append(f"{rollouts} rollouts")
    return ", ".join(words)


def _first_rollout(run: RunLog) -> str:
    """How a panel that shows one rollout names it."""
    return "first of %d rollouts" % int(run.meta["rollouts"]) if int(
        run.meta.get("rollouts", 1)) > 1 else "the run"


def _agent_color(run: RunLog, g: int) -> str:
    return _AGENT_COLORS[g % len(_AGENT_COLORS)]


def shown_numbers(run: RunLog) -> dict[str, float]:
    """The numbers the figures of :func:`plot_run` print, unrounded: the tube's radius range,
    the run's min margin, the first rollout's max |u_i|/ubar_i, and (a log with joint speeds)
    the max |q_dot|; docs/figures/manifest.json records them to check the figures against."""
    numbers = {"tube_radius_min": float(run.agent_r.min()),
               "tube_radius_max": float(run.agent_r.max()),
               "min_margin": float(run.margin_min.min())}
    limit = run.input_limit
    if limit.size in (1, run.u.shape[2]) and np.all(limit > 0):
        numbers["max_input_ratio"] = float((np.abs(run.u[:, 0, :]) / limit).max())
    if run.dq is not None:
        numbers["max_joint_speed"] = float(np.abs(run.dq).max())
    return numbers


def _radius_text(run: RunLog) -> str:
    """``r 0.021-0.030 m``: the range of the tube's radius, for titles."""
    shown = shown_numbers(run)
    return f"tube radius {shown['tube_radius_min']:.3g}–{shown['tube_radius_max']:.3g} m"


def _spacetime(run: RunLog, path: Path) -> Path:
    """Space-time figure: (x, y, t) for 2-D agents, (x, y, z) for 3-D, (t, x) for 1-D."""
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    snaps = _snapshots(len(run.t))
    if run.block == 1:
        ax = fig.add_subplot()
        for g in range(run.agents):
            col = _agent_color(run, g)
            cg, rg = run.agent(run.c, g)[:, 0], run.agent_r[:, g]
            ax.fill_between(run.t, cg - rg, cg + rg, color=col, alpha=0.2,
                            label=f"tube of {run.agent_names[g]}" if run.agents > 1 else "tube")
            ax.plot(run.t, run.agent(run.x, g)[:, :, 0], color=col, linewidth=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(f"{run.names[0]} [m]")
        ax.legend(fontsize=8)
        return _save(fig, path)
    ax = fig.add_subplot(projection="3d")
    ring = np.linspace(0, 2 * np.pi, 48)
    cmap, norm = colormaps["viridis"], Normalize(float(run.t[0]), float(run.t[-1]))
    by_time = run.block == 3 and run.agents == 1
    for g in range(run.agents):
        col = _agent_color(run, g)
        cg, xg = run.agent(run.c, g), run.agent(run.x, g)
        if run.block == 2:
            for k in snaps:
                rk = run.agent_r[k, g]
                ax.plot(cg[k, 0] + rk * np.cos(ring), cg[k, 1] + rk * np.sin(ring),
                        np.full_like(ring, run.t[k]), color=col, alpha=0.5, linewidth=0.9)
            ax.plot(cg[:, 0], cg[:, 1], run.t, color="0.5", linestyle=":", linewidth=0.8,
                    label="tube centre" if g == 0 else None)
            for i in range(xg.shape[1]):
                ax.plot(xg[:, i, 0], xg[:, i, 1], run.t, color=col, linewidth=1.2,
                        label=run.agent_label(g) if i == 0 else None)
        elif by_time:  # one agent in 3-D: time has no axis, so the colour gives it
            for k in snaps:
                _sphere_wire(ax, cg[k, :3], run.agent_r[k, g], cmap(norm(run.t[k])), 0.7)
            every = max(1, len(run.t) // 3000)
            for i in range(xg.shape[1]):
                pts = xg[::every, i, :3]
                lines = Line3DCollection(np.stack([pts[:-1], pts[1:]], axis=1), cmap=cmap,
                                         norm=norm, linewidth=1.3)
                lines.set_array(run.t[::every][:-1])
                ax.add_collection(lines)
            fig.colorbar(lines, ax=ax, shrink=0.6, pad=0.08, label="t [s] (trajectory, tube)")
            ax.plot([], [], color="0.3", linewidth=1.3, label="trajectory (colour: t)")
        else:  # several agents in 3-D: the colour names the agent
            for k in snaps:
                _sphere_wire(ax, cg[k, :3], run.agent_r[k, g], col, 0.55)
            for i in range(xg.shape[1]):
                ax.plot(xg[:, i, 0], xg[:, i, 1], xg[:, i, 2], color=col, linewidth=1.0,
                        label=run.agent_label(g) if i == 0 else None)
    if run.block == 2:
        _draw_regions_xyt(ax, run.regions, float(run.t[-1]))
        ax.set_zlim(0.0, float(run.t[-1]))
        ax.plot([], [], color="0.3", linewidth=0.9, label="tube cross-sections")
    else:
        lo, hi = run.x[..., :3].min(axis=(0, 1)), run.x[..., :3].max(axis=(0, 1))
        pad = 0.06 * float(np.max(hi - lo))
        _draw_regions_3d(ax, run.regions, (float(lo[2]) - pad, float(hi[2]) + pad))
        ax.set_aspect("equal")
        ax.plot([], [], color=cmap(0.5) if by_time else _agent_color(run, 0), alpha=0.8,
                linewidth=0.8, label=f"tube spheres at {len(snaps)} times")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.tick_params(labelsize=8)
    ax.set_xlabel(f"{run.names[0]} [m]")
    ax.set_ylabel(f"{run.names[1]} [m]")
    ax.set_zlabel("t [s]" if run.block == 2 else f"{run.names[2]} [m]")
    span = float(np.ptp(run.x[..., :min(run.block, 2)]))
    thin = ", too thin to see at this scale: see the top-down zoom" if (
        run.block == 2 and run.agent_r.max() < _THIN * span) else ", to scale"
    head = _run_title(run)
    ax.set_title(f"{head + ': ' if head else ''}trajectory in the spatiotemporal tube\n"
                 f"({_radius_text(run)}{thin})", fontsize=10)
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + _region_handles(run.regions), fontsize=7, loc="upper left")
    return _save(fig, path)


#: a tube thinner than this fraction of the map's extent gets a zoomed inset
_THIN = 0.01


def _quietest_corner(pts: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[
        list[float], str]:
    """Inset bounds [x0, y0, w, h] (axes fraction) in the corner of the box [lo, hi] holding
    fewest of ``pts`` (lower right first on ties), and the opposite corner for the legend."""
    f = (pts - lo) / np.maximum(hi - lo, 1e-12)
    # room left for the inset's tick labels (left, below) and its two-line title (above)
    size, best, where, legend = 0.34, None, [0.62, 0.08, 0.34, 0.34], "upper left"
    corners = ((0.62, 0.08, "upper left"), (0.62, 0.56, "lower left"),
               (0.10, 0.08, "upper right"), (0.10, 0.56, "lower right"))
    for x0, y0, opposite in corners:
        inside = np.count_nonzero((f[:, 0] > x0 - 0.05) & (f[:, 0] < x0 + size + 0.05)
                                  & (f[:, 1] > y0 - 0.05) & (f[:, 1] < y0 + size + 0.05))
        if best is None or inside < best:
            best, where, legend = inside, [x0, y0, size, size], opposite
    return where, legend


def _band(centre: np.ndarray, radius: np.ndarray) -> np.ndarray | None:
    """Outline (N, 2) of the planar tube swept by circles of ``radius`` along ``centre``: the
    centre path offset by r along its normal on both sides (None where it barely moves)."""
    d = np.gradient(centre, axis=0)
    norm = np.linalg.norm(d, axis=1)
    if norm.max() <= 0:
        return None
    keep = norm > 1e-3 * norm.max()
    cen, rad, d = centre[keep], radius[keep], d[keep] / norm[keep, None]
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1)
    return np.concatenate([cen + rad[:, None] * normal, (cen - rad[:, None] * normal)[::-1]])


def _topdown(run: RunLog, path: Path) -> Path:
    """x-y projection with tube circles at snapshots, trajectories and regions; where the tube
    is too thin to see at the map's scale, an inset zooms on its tightest point."""
    fig = Figure(figsize=(6.4, 6), layout="constrained")
    ax = fig.add_subplot()
    snaps = _snapshots(len(run.t))
    pts = np.concatenate([run.agent(run.x, g)[:, :, :2].reshape(-1, 2)
                          for g in range(run.agents)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float(np.max(hi - lo))
    _draw_regions_2d(ax, run.regions, small=0.05 * span)
    for g in range(run.agents):
        col = _agent_color(run, g)
        cg, xg = run.agent(run.c, g), run.agent(run.x, g)
        for k in snaps:
            ax.add_patch(Circle(cg[k, :2], run.agent_r[k, g], fill=False, edgecolor=col,
                                alpha=0.6, linestyle="--", linewidth=0.8))
        for i in range(xg.shape[1]):
            ax.plot(xg[:, i, 0], xg[:, i, 1], color=col, linewidth=1.2,
                    label=run.agent_label(g) if i == 0 else None)
        ax.plot(xg[0, :, 0], xg[0, :, 1], "o", color=col, markersize=4)
    ax.plot([], [], "o", color="0.3", markersize=4, label="start")
    ax.plot([], [], color="0.3", linestyle="--", linewidth=0.8, label="tube (snapshots)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    legend_at = "upper left"
    if run.agent_r.max() < _THIN * span:
        # the tightest point: the smallest margin r - ||x - c|| over agents and logged rollouts
        margin = run.agent_r[:, None, :] - run.distance()
        k, _, g = (int(i) for i in np.unravel_index(np.argmin(margin), margin.shape))
        where, legend_at = _quietest_corner(pts, lo - 0.05 * span, hi + 0.05 * span)
        inset = ax.inset_axes(where)
        _draw_regions_2d(inset, run.regions, labels=False)
        half = 5.0 * float(run.agent_r.max())
        centre = run.agent(run.c, g)[k, :2]
        for h in range(run.agents):
            col, ch = _agent_color(run, h), run.agent(run.c, h)[:, :2]
            near = np.flatnonzero(np.max(np.abs(ch - centre), axis=1) < 2 * half)
            if near.size < 2:
                continue
            seg = slice(near[0], near[-1] + 1)
            band = _band(ch[seg], run.agent_r[seg, h])
            if band is not None:
                inset.fill(band[:, 0], band[:, 1], color=col, alpha=0.15, linewidth=0)
                inset.plot(band[:, 0], band[:, 1], color=col, alpha=0.5, linewidth=0.6)
            inset.plot(ch[seg, 0], ch[seg, 1], color="0.4", linestyle=":", linewidth=0.8)
            for i in range(run.x.shape[1]):
                inset.plot(run.agent(run.x, h)[seg, i, 0], run.agent(run.x, h)[seg, i, 1],
                           color=col, linewidth=1.2)
        inset.add_patch(Circle(centre, run.agent_r[k, g], fill=False, edgecolor="r",
                               linewidth=0.8))
        inset.set_xlim(centre[0] - half, centre[0] + half)
        inset.set_ylim(centre[1] - half, centre[1] + half)
        inset.set_aspect("equal")
        inset.tick_params(labelsize=6)
        who = f"{run.agent_names[g]} " if run.agents > 1 else ""
        inset.set_title(f"zoom, {2 * half:.2g} m wide: {who}at its tightest\n"
                        f"(red: the tube at t = {run.t[k]:.1f} s)", fontsize=6.5)
        ax.indicate_inset_zoom(inset, edgecolor="0.3")
    ax.set_xlabel(f"{run.names[0]} [m]")
    ax.set_ylabel(f"{run.names[1]} [m]")
    head = _run_title(run)
    ax.set_title(f"{head + ': ' if head else ''}top-down projection\n({_radius_text(run)})",
                 fontsize=10)
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + _region_handles(run.regions), fontsize=7, loc=legend_at)
    return _save(fig, path)


def _component_lines(ax: Any, run: RunLog, t: np.ndarray, values: np.ndarray, prefix: str,
                     names: Sequence[str]) -> list[Any]:
    """One curve per signal component of ``values`` (T, m); legend handles to show.

    A single agent: a colour per component, labelled ``prefix(x)``. Several agents: the colour
    names the agent and the line style the component, with one legend entry for each.
    """
    if run.agents == 1 or values.shape[1] != run.agents * run.block:
        for j in range(values.shape[1]):
            ax.plot(t, values[:, j], linewidth=0.8, label=f"{prefix}{names[j]}")
        return []
    for g in range(run.agents):
        for j in range(run.block):
            ax.plot(t, values[:, g * run.block + j], color=_agent_color(run, g), linewidth=0.8,
                    linestyle=_COMPONENT_STYLES[j % len(_COMPONENT_STYLES)])
    return ([Line2D([], [], color=_agent_color(run, g), label=run.agent_names[g])
             for g in range(run.agents)]
            + [Line2D([], [], color="0.4", linestyle=_COMPONENT_STYLES[j % len(_COMPONENT_STYLES)],
                      label=f"{prefix}{n}") for j, n in enumerate(run.names)])


def _limit_lines(ax: Any, limit: float, label: str, style: str = "--") -> None:
    for s in (1, -1):
        ax.axhline(s * limit, color="k", linestyle=style, linewidth=0.8,
                   label=label if s == 1 else None)


def _legend(ax: Any, extra: Sequence[Any] = (), **kw: Any) -> None:
    handles, _ = ax.get_legend_handles_labels()
    handles = list(extra) + handles
    ax.legend(handles=handles, fontsize=7, **{"loc": "upper right", **kw})


def _tube_panel(ax: Any, run: RunLog) -> None:
    """Each agent's distance from its tube centre (worst logged rollout) under the radius."""
    dist = run.distance().max(axis=1)  # (T, K)
    if run.agents == 1:
        ax.plot(run.t, dist[:, 0], linewidth=0.9, color=_agent_color(run, 0), label="||x - c||")
        ax.plot(run.t, run.agent_r[:, 0], "r--", linewidth=0.9, label="tube radius r(t)")
    else:
        for g in range(run.agents):
            ax.plot(run.t, dist[:, g], linewidth=0.8, color=_agent_color(run, g),
                    label=f"||{run.agent_names[g]} - c||")
        ax.plot(run.t, run.agent_r.min(axis=1), "r--", linewidth=0.9, label="tube radius r(t)")
    ax.set_ylim(bottom=0.0)
    margin = shown_numbers(run)["min_margin"]
    ax.set_title(f"distance from the tube's centre (min margin {margin:.3g} m)", fontsize=10)
    ax.set_ylabel("distance [m]")


def _headroom(ax: Any, top: float = 0.0, bottom: float = 0.0) -> None:
    """Widen the y range by these fractions of it above / below, room for a legend."""
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo - bottom * (hi - lo), hi + top * (hi - lo))


def _signals(run: RunLog, path: Path) -> Path:
    """Velocity, input, velocity error vs funnel and the tube against time, with limits."""
    if run.arm:
        return _arm_signals(run, path)
    fig = Figure(figsize=(10, 7), layout="constrained")
    if _run_title(run):
        fig.suptitle(_run_title(run), fontsize=11)
    axes = fig.subplots(2, 2, sharex=True)
    first = 0  # the first logged rollout carries the per-axis curves
    names, inputs = run.signal_names(), run.input_names()
    extra = _component_lines(axes[0, 0], run, run.t, run.v[:, first, :], "v_", names)
    if run.velocity_limit.size and run.velocity_limit.size == run.v.shape[2]:
        _limit_lines(axes[0, 0], run.velocity_limit.max(),
                     f"limit ±{run.velocity_limit.max():g} m/s")
    axes[0, 0].set_title(f"velocity ({_first_rollout(run)}) and its limit", fontsize=10)
    axes[0, 0].set_ylabel("velocity [m/s]")
    _headroom(axes[0, 0], bottom=0.3)
    _legend(axes[0, 0], extra, ncol=4, loc="lower center")
    extra = _component_lines(axes[0, 1], run, run.t, run.u[:, first, :], "u_", inputs)
    for i, lim in enumerate(np.unique(run.input_limit)):
        _limit_lines(axes[0, 1], lim, f"bound ±{lim:g} {run.input_unit}",
                     ("--", "-.", ":")[i % 3])
    axes[0, 1].set_title(f"input ({_first_rollout(run)}) and its bound", fontsize=10)
    axes[0, 1].set_ylabel(f"input [{run.input_unit}]")
    _headroom(axes[0, 1], bottom=0.3)
    _legend(axes[0, 1], extra, ncol=4, loc="lower center")
    ev = np.abs(run.e_v[:, first, :])
    if run.agents > 1 and ev.shape[1] == run.agents * run.block:
        for g in range(run.agents):
            axes[1, 0].plot(run.t, run.agent(ev, g).max(axis=1), linewidth=0.8,
                            color=_agent_color(run, g),
                            label=f"max |e_v| of {run.agent_names[g]}")
    else:
        axes[1, 0].plot(run.t, ev.max(axis=1), linewidth=0.9, label="max_i |e_v,i|")
    axes[1, 0].plot(run.t, run.gamma.min(axis=1), "r--", linewidth=0.9, label="funnel γ_v(t)")
    axes[1, 0].set_yscale("log")
    axes[1, 0].set_title("velocity error vs funnel", fontsize=10)
    axes[1, 0].set_ylabel(f"velocity error [{run.funnel_unit}]")
    _legend(axes[1, 0], loc="lower right")
    _tube_panel(axes[1, 1], run)
    _legend(axes[1, 1])
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    return _save(fig, path)


def _arm_signals(run: RunLog, path: Path) -> Path:
    """The arm: end-effector x, y, z in the tube, the tube, joint speeds and torques against
    their per-joint limits, joint velocity error vs funnel, end-effector velocity."""
    fig = Figure(figsize=(10, 9.5), layout="constrained")
    if _run_title(run):
        fig.suptitle(_run_title(run), fontsize=11)
    axes = fig.subplots(3, 2, sharex=True)
    first = 0
    t = run.t
    colors = [f"C{j}" for j in range(10)]
    ax = axes[0, 0]
    for j, n in enumerate(run.names):
        cj, r = run.c[:, j], run.agent_r[:, 0]
        ax.fill_between(t, cj - r, cj + r, color=colors[j], alpha=0.25, linewidth=0)
        ax.plot(t, run.x[:, first, j], color=colors[j], linewidth=0.9, label=n)
    ax.fill_between([], [], [], color="0.6", alpha=0.4, label="tube c ± r per axis")
    ax.set_title(f"end-effector position ({_first_rollout(run)}) in the tube", fontsize=10)
    ax.set_ylabel("position [m]")
    _headroom(ax, top=0.25)
    _legend(ax, ncol=4, loc="upper center")
    _tube_panel(axes[0, 1], run)
    _legend(axes[0, 1])
    ax = axes[1, 0]
    qlim = float(run.velocity_limit.max()) if run.velocity_limit.size else None
    if run.dq is not None:
        for j in range(run.dq.shape[2]):
            ax.plot(t, run.dq[:, first, j], color=colors[j], linewidth=0.8, label=f"q̇{j + 1}")
        ax.set_title(f"joint speeds ({_first_rollout(run)}), max |q̇| = "
                     f"{shown_numbers(run)['max_joint_speed']:.3g} rad/s", fontsize=10)
    else:
        ax.set_title("joint speeds: not in this log (older pinstt)", fontsize=10)
    if qlim is not None:
        _limit_lines(ax, qlim, f"limit ±{qlim:g} rad/s")
    ax.set_ylabel("joint speed [rad/s]")
    _headroom(ax, bottom=0.3)
    _legend(ax, ncol=4, loc="lower center")
    ax = axes[1, 1]
    for j in range(run.u.shape[2]):
        ax.plot(t, run.u[:, first, j], color=colors[j], linewidth=0.7, label=f"τ{j + 1}")
    styles = ("--", "-.", ":")
    for i, lim in enumerate(sorted(np.unique(run.input_limit), reverse=True)):
        joints = [j + 1 for j in np.flatnonzero(run.input_limit == lim)]
        which = (f"joints {joints[0]}–{joints[-1]}" if len(joints) > 2 and
                 joints == list(range(joints[0], joints[-1] + 1)) else
                 ("joint " if len(joints) == 1 else "joints ") + ", ".join(map(str, joints)))
        _limit_lines(ax, lim, f"±τ̄ = {lim:g}, {which}", styles[i % len(styles)])
    ratio = shown_numbers(run).get("max_input_ratio", float("nan"))
    ax.set_title(f"joint torques ({_first_rollout(run)}), max |τ_i|/τ̄_i = {ratio:.2f}", fontsize=10)
    ax.set_ylabel("torque [N·m]")
    _headroom(ax, bottom=0.35)
    _legend(ax, ncol=4, loc="lower center")
    ax = axes[2, 0]
    ev = np.abs(run.e_v[:, first, :])
    ax.plot(t, ev.max(axis=1), linewidth=0.8, label="max_i |e_v,i| (joints)")
    ax.plot(t, run.gamma.min(axis=1), "r--", linewidth=0.9, label="funnel γ_v(t)")
    ax.set_yscale("log")
    ax.set_title("joint velocity error vs funnel", fontsize=10)
    ax.set_ylabel(f"joint speed error [{run.funnel_unit}]")
    _legend(ax, loc="lower right")
    ax = axes[2, 1]
    for j, n in enumerate(run.names):
        ax.plot(t, run.v[:, first, j], color=colors[j], linewidth=0.8, label=f"v_{n}")
    ax.set_title(f"end-effector velocity ({_first_rollout(run)})", fontsize=10)
    ax.set_ylabel("velocity [m/s]")
    _headroom(ax, top=0.2)
    _legend(ax, ncol=3, loc="upper center")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    for ax in axes[2]:
        ax.set_xlabel("t [s]")
    return _save(fig, path)


#: the figures :func:`plot_run` can make, by the end of their file names
FIGURES = ("spacetime", "topdown", "signals")


def plot_run(mcap_path: str | os.PathLike[str], out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write the run's figures as PNG into ``out_dir``; return their paths.

    Space-time and top-down figures need agents of 1 to 3 (space-time) or 2 to 3 (top-down)
    dimensions; the time-series figure is always made.
    """
    run = RunLog(mcap_path)
    out = Path(out_dir)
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
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + _region_handles(regions), fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    return _save(fig, Path(path))
