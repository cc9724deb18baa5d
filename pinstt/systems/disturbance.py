"""Bounded disturbances for simulated plants, vectorised over R rollouts.

A disturbance gives, at time t, ``d1`` on the position rate and ``d2`` on the acceleration
(``x' = v + d1, v' = u + d2``, paper Eq. omni / drone), each (R, n). ``bound`` limits every
axis of d2 (|d2_i| <= bound_i, the paper's wbar); ``position_bound`` limits ||d1|| (0 by
default, as in the EL model ``eqn:sysdyn`` where the disturbance enters the acceleration only).

Kinds: ``none``; ``random`` (smooth: per rollout and axis a sum of random sinusoids whose
amplitudes add up to the bound, seeded); ``worst_case`` (at the bound, pushing away from the
tube centre: d2_i = bound_i sign(x_i - c_i), d1 = position_bound (x - c)/||x - c||).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from pinstt.control import params
from pinstt.errors import ConfigError

DISTURBANCE_KEYS = {"disturbance", "bound", "position_bound", "seed", "modes", "frequency"}


class Disturbance:
    """No disturbance; the base of the others (``sample`` returns zeros)."""

    kind = "none"

    def __init__(self, dim: int) -> None:
        """A disturbance on ``dim`` axes."""
        self.dim = dim
        self.bound = np.zeros(dim)
        self.position_bound = 0.0

    def reset(self, rollouts: int) -> None:
        """Draw the realisations of R = ``rollouts`` (no-op here)."""

    def sample(self, t: float, x: np.ndarray, centre: np.ndarray | None) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
        """(d1, d2), each (R, dim), at time t for positions x (R, dim) and tube centre (dim,)."""
        zeros = np.zeros_like(x)
        return zeros, zeros

    def describe(self) -> dict[str, Any]:
        """JSON-able settings."""
        return {"disturbance": self.kind, "bound": self.bound.tolist(),
                "position_bound": self.position_bound}


class RandomDisturbance(Disturbance):
    """Smooth bounded noise: d(t) = sum_j a_j sin(2 pi f_j t + phi_j) with sum_j |a_j| = bound."""

    kind = "random"

    def __init__(self, dim: int, bound: np.ndarray, position_bound: float = 0.0, *,
                 seed: int | None = None, modes: int = 3,
                 frequency: tuple[float, float] = (0.05, 1.0)) -> None:
        """Random sinusoids with ``modes`` terms, frequencies uniform in ``frequency`` (Hz)."""
        super().__init__(dim)
        self.bound = np.asarray(bound, dtype=float)
        self.position_bound = float(position_bound)
        self.seed = seed
        self.modes = modes
        self.frequency = frequency

    def _draw(self, rng: np.random.Generator, rollouts: int, scale: np.ndarray) -> tuple[
            np.ndarray, np.ndarray, np.ndarray]:
        """Amplitudes, angular frequencies, phases, each (R, modes, dim); |sum| <= scale."""
        weights = rng.dirichlet(np.ones(self.modes), size=(rollouts, self.dim))  # (R, dim, J)
        amp = np.transpose(weights, (0, 2, 1)) * scale
        omega = 2 * np.pi * rng.uniform(*self.frequency, size=(rollouts, self.modes, self.dim))
        phase = rng.uniform(0, 2 * np.pi, size=(rollouts, self.modes, self.dim))
        return amp, omega, phase

    def reset(self, rollouts: int) -> None:
        """Draw independent realisations for R rollouts from ``seed``."""
        rng = np.random.default_rng(self.seed)
        self._acc = self._draw(rng, rollouts, self.bound)
        # d1 per axis bounded by position_bound / sqrt(dim), so ||d1|| <= position_bound.
        self._pos = self._draw(rng, rollouts, np.full(self.dim, self.position_bound
                                                      / np.sqrt(self.dim)))

    @staticmethod
    def _eval(terms: tuple[np.ndarray, np.ndarray, np.ndarray], t: float) -> np.ndarray:
        """Sum of the sinusoids at t, (R, dim)."""
        amp, omega, phase = terms
        return np.einsum("rjd,rjd->rd", amp, np.sin(omega * t + phase))

    def sample(self, t: float, x: np.ndarray, centre: np.ndarray | None) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
        """(d1, d2) of every rollout at t (independent of the state)."""
        d1 = self._eval(self._pos, t) if self.position_bound > 0 else np.zeros_like(x)
        return d1, self._eval(self._acc, t)

    def describe(self) -> dict[str, Any]:
        """JSON-able settings."""
        return {**super().describe(), "seed": self.seed, "modes": self.modes,
                "frequency": list(self.frequency)}


class WorstCaseDisturbance(Disturbance):
    """At the bound, pushing every rollout away from the tube centre."""

    kind = "worst_case"

    def __init__(self, dim: int, bound: np.ndarray, position_bound: float = 0.0,
                 groups: int = 1) -> None:
        """``groups`` = K agents: d1 pushes each agent's block radially away from its centre."""
        super().__init__(dim)
        self.bound = np.asarray(bound, dtype=float)
        self.position_bound = float(position_bound)
        self.groups = groups

    def sample(self, t: float, x: np.ndarray, centre: np.ndarray | None) -> tuple[np.ndarray,
                                                                                  np.ndarray]:
        """d2_i = bound_i sign(x_i - c_i) (sign 0 read as +1), d1 radial of norm position_bound."""
        if centre is None:
            raise ValueError("a worst-case disturbance needs the tube centre at every step")
        off = x - centre
        d2 = np.where(off >= 0, self.bound, -self.bound)
        if self.position_bound == 0:
            return np.zeros_like(x), d2
        blocks = off.reshape(x.shape[0], self.groups, -1)
        norm = np.linalg.norm(blocks, axis=-1, keepdims=True)
        unit = np.divide(blocks, norm, out=np.zeros_like(blocks), where=norm > 0)
        # ||d1|| over the whole signal stays <= position_bound.
        d1 = (unit * (self.position_bound / np.sqrt(self.groups))).reshape(x.shape)
        return d1, d2


def disturbance_from_config(cfg: Mapping[str, Any] | None, dim: int, groups: int = 1,
                            where: str = "scenario", *, default_bound: Any = None) -> Disturbance:
    """Disturbance from a scenario dict ``{disturbance: none|random|worst_case, bound: ..., ...}``.

    ``default_bound`` (e.g. the case's ``system.disturbance_bound``) is used where the scenario
    gives no ``bound``.
    """
    cfg = cfg or {}
    params.check_keys(cfg, DISTURBANCE_KEYS, where)
    kind = cfg.get("disturbance", "none")
    if kind == "none":
        return Disturbance(dim)
    if kind not in ("random", "worst_case"):
        raise ConfigError(f"{where}.disturbance: unknown kind {kind!r} "
                          f"(known: none, random, worst_case)")
    if "bound" not in cfg and default_bound is not None:
        cfg = {**cfg, "bound": default_bound}
    bound = params.vector(cfg, "bound", dim, where, nonnegative=True)
    position_bound = params.number(cfg, "position_bound", where, default=0.0, nonnegative=True)
    if kind == "worst_case":
        return WorstCaseDisturbance(dim, bound, position_bound, groups)
    seed = cfg.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)
                             or not 0 <= seed < 2**32):
        raise ConfigError(f"{where}.seed: expected an integer in [0, 2**32), got {seed!r}")
    modes = params.positive_int(cfg, "modes", where, default=3)
    freq = cfg.get("frequency", [0.05, 1.0])
    if not (isinstance(freq, (list, tuple)) and len(freq) == 2
            and all(isinstance(f, (int, float)) and f > 0 for f in freq) and freq[0] <= freq[1]):
        raise ConfigError(f"{where}.frequency: expected [low, high] in Hz with 0 < low <= high, "
                          f"got {freq!r}")
    return RandomDisturbance(dim, bound, position_bound, seed=seed, modes=modes,
                             frequency=(float(freq[0]), float(freq[1])))
