"""Collocation points over W = [0, 2pi]^(n-1) x [0, 1] x [0, t_f] (paper Eq. 8, `eq:sample`).

The time grid has spacing D dividing every interval bound of the formula (and t_f), so the
verifier's grid certificate applies. For the sampled robustness mode, (theta, lambda) lie on a
regular grid; ``eps`` is the covering radius of the whole sample set in W.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.errors import ArtifactError, ConfigError
from pinstt.files.artifacts import atomic_path, check_meta
from pinstt.files.inputs import number_of, read_npz, text_of
from pinstt.stl import ir

GRID_TOL = 1e-9


@dataclass(frozen=True)
class Collocation:
    """Time grid and ball samples. t: (N,), theta: (M, n-1), lam: (M,)."""

    t: np.ndarray
    spacing: float
    theta: np.ndarray
    lam: np.ndarray
    eps: float
    eps_time: float


def check_grid_spacing(spec: ir.Spec, spacing: float, where: str) -> int:
    """Number of grid intervals over [0, t_f]; refuse a spacing not dividing every bound."""
    for value in sorted(ir.interval_bounds(spec.formula) | {spec.horizon}):
        k = value / spacing
        if abs(k - round(k)) > GRID_TOL * max(1.0, k):
            raise ConfigError(f"{where}: key 'tube.grid_spacing' = {spacing:g} does not divide the "
                              f"time bound {value:g} of the spec; choose a divisor of every bound "
                              f"(e.g. {_suggest(spec, spacing):g})")
    return int(round(spec.horizon / spacing))


def _suggest(spec: ir.Spec, spacing: float) -> float:
    values = sorted(ir.interval_bounds(spec.formula) | {spec.horizon})
    for d in (1.0, 0.5, 0.25, 0.2, 0.1, 0.05, 0.025, 0.02, 0.01, 0.005):
        if d <= spacing and all(abs(v / d - round(v / d)) < 1e-9 for v in values):
            return d
    return 0.001


def unit_sphere(theta: np.ndarray) -> np.ndarray:
    """Hyperspherical direction s(theta) of the paper: (M, n-1) -> (M, n)."""
    m, k = theta.shape
    out = np.ones((m, k + 1))
    sin_prod = np.ones(m)
    for i in range(k):
        out[:, i] = sin_prod * np.cos(theta[:, i])
        sin_prod = sin_prod * np.sin(theta[:, i])
    out[:, k] = sin_prod
    return out


def make_collocation(spec: ir.Spec, tube: dict[str, Any], where: str) -> Collocation:
    """Build the collocation set from the spec and the case's ``tube`` settings."""
    spacing = float(tube["grid_spacing"])
    n_steps = check_grid_spacing(spec, spacing, where)
    t = np.arange(n_steps + 1) * spacing
    n = spec.layout.agent_dim
    if n >= 2:
        per_angle = int(tube["directions"])
        axes = [np.arange(per_angle) * (2 * math.pi / per_angle)] * (n - 1)
        h_theta = 2 * math.pi / per_angle
    else:  # 1-D signals: the "sphere" is {-1, +1}
        axes, h_theta = [np.array([0.0, math.pi])], math.pi
    fractions = int(tube["fractions"])
    lam_axis = np.linspace(1.0 / fractions, 1.0, fractions)
    grids = np.meshgrid(*axes, lam_axis, indexing="ij")
    theta = np.stack([g.ravel() for g in grids[:-1]], axis=1)
    lam = grids[-1].ravel()
    h_lam = 1.0 / fractions
    eps_time = spacing / 2
    eps = math.sqrt((n - 1) * (h_theta / 2) ** 2 + (h_lam / 2) ** 2 + eps_time**2)
    return Collocation(t, spacing, theta, lam, eps, eps_time)


def write_collocation(path: str | Path, coll: Collocation, meta: dict[str, Any]) -> None:
    """Atomically write ``collocation.npz`` with its metadata embedded."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, t=coll.t, theta=coll.theta, lam=coll.lam,
                     scalars=np.array([coll.spacing, coll.eps, coll.eps_time]),
                     meta=np.array(json.dumps(meta)))


def read_collocation(path: str | Path) -> tuple[Collocation, dict[str, Any]]:
    """Load ``collocation.npz`` and check its format version; any damage is an ArtifactError."""
    path = Path(path)
    hint = "; rerun 'pinstt sample'"
    _, data = read_npz(path, "pinstt collocation file", missing="; run 'pinstt sample' first",
                       hint=hint)
    try:
        meta = check_meta(json.loads(text_of(data, "meta")), "collocation", path)
        scalars = data["scalars"]
        if scalars.shape != (3,):
            raise ValueError(f"scalars has shape {scalars.shape}, expected (3,)")
        spacing, eps, eps_time = (number_of(v) for v in scalars)
        coll = Collocation(data["t"], spacing, data["theta"], data["lam"], eps, eps_time)
    except ArtifactError:
        raise
    except (KeyError, ValueError, TypeError, RecursionError) as exc:
        first = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise ArtifactError(f"{path}: not a pinstt collocation file ({first}){hint}") from None
    _check_collocation(coll, path)
    return coll, meta


def _check_collocation(coll: Collocation, path: Path) -> None:
    """Shapes and values a training run relies on (finite, increasing times, one axis each)."""
    arrays = {"t": coll.t, "lam": coll.lam, "theta": coll.theta}
    if coll.t.ndim != 1 or coll.lam.ndim != 1 or coll.theta.ndim != 2 or coll.t.size < 2 \
            or coll.theta.shape[0] != coll.lam.size:
        raise ArtifactError(f"{path}: collocation arrays have the wrong shapes (t "
                            f"{coll.t.shape}, theta {coll.theta.shape}, lam {coll.lam.shape}); "
                            "rerun 'pinstt sample'")
    for name, values in arrays.items():
        if not np.issubdtype(values.dtype, np.floating) or not np.all(np.isfinite(values)):
            raise ArtifactError(f"{path}: collocation array '{name}' is not finite floats; "
                                "rerun 'pinstt sample'")
    if not (np.all(np.diff(coll.t) > 0) and math.isfinite(coll.spacing) and coll.spacing > 0):
        raise ArtifactError(f"{path}: collocation times do not increase; rerun 'pinstt sample'")
