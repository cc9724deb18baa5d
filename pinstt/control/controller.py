"""The paper's two-stage, input-bounded, approximation-free controller (Sec. 4).

Stage I (``eqn:bdvelcon_ball``): ``v_r = -(x - c)/||x - c|| * Psi(e_x) * vbar`` with
``e_x = ||x - c|| / r``; ``v_r = 0`` where ``x == c``.
Stage II (``eqn:rhov``, ``eqn:fun2``, ``eqn:bdcontrol``): funnel
``gamma_v(t) = (p_v - q_v) exp(-mu_v t) + q_v`` per axis, ``e_v = v - v_r``,
``eps_v = e_v / gamma_v``, ``tau = -diag(Psi(eps_v)) taubar``.

The controller reads only the tube values, the limits and the measured state: no dynamics.
Since |Psi| <= 1, ``|tau_i| <= taubar_i`` holds by construction. All array code is
vectorised over R rollouts; :meth:`TwoStageController.single` is a pure-float fast path for
one rollout (per-step timing on a robot).

For K agents (``groups = K``) the signal is K equal blocks (one per agent), and Stage I runs on
each agent's block with that agent's slice of the tube centre.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinstt.certify.psi import Psi, make_psi
from pinstt.control import params
from pinstt.errors import ConfigError
from pinstt.control.loop import ControlOutput, Measurement, TubeSample

#: How K agents read a single (joint) tube radius r: ``shared`` gives every agent radius r
#: (the paper's per-agent reading); ``joint_inner`` gives r / sqrt(K), so that every agent inside
#: its ball puts the whole signal inside the joint ball B(c, r) of the verified tube. Both Stage I
#: laws steer into that radius, and the tracking proof bounds them with it
#: (pinstt.certify.tracking.AGENT_RADII).
AGENT_RADIUS_MODES = ("shared", "joint_inner")
#: Stage I laws: the paper's (eqn:bdvelcon_ball) and the feedforward law the tracking proof favours
STAGE1_LAWS = ("feedforward", "paper")


@dataclass(frozen=True)
class Funnel:
    """Exponential funnel gamma_v(t) = (p_v - q_v) exp(-mu_v t) + q_v, per axis (p,)."""

    p_v: np.ndarray
    q_v: np.ndarray
    mu_v: np.ndarray

    def __post_init__(self) -> None:
        """Check 0 < q_v <= p_v and mu_v >= 0 (the paper's conditions below eqn:fun2; q_v = p_v
        is a constant funnel, which the tracking proof often prefers)."""
        if not (np.all(self.q_v > 0) and np.all(self.q_v <= self.p_v)):
            raise ConfigError(f"controller.q_v: need 0 < q_v <= p_v per axis, got "
                              f"q_v={self.q_v.tolist()}, p_v={self.p_v.tolist()}")
        if np.any(self.mu_v < 0):
            raise ConfigError(f"controller.mu_v: must be >= 0, got {self.mu_v.tolist()}")

    @property
    def dim(self) -> int:
        """Number of axes p."""
        return int(self.p_v.shape[0])

    def width(self, t: float | np.ndarray) -> np.ndarray:
        """gamma_v at t: (p,) for a scalar t, (N, p) for t of shape (N,)."""
        t_arr = np.asarray(t, dtype=float)
        return (self.p_v - self.q_v) * np.exp(-self.mu_v * t_arr[..., None]) + self.q_v

    @property
    def rate_bound(self) -> np.ndarray:
        """(p,) bound mu_v (p_v - q_v) on |d gamma_v / dt| (the term in eqn:feas2)."""
        return self.mu_v * (self.p_v - self.q_v)


def reference_velocity(x: np.ndarray, c: np.ndarray, r: np.ndarray | float, vbar: float,
                       psi: Psi, groups: int = 1) -> np.ndarray:
    """Stage I reference velocity (R, m) for positions x (R, m), centre c (m,).

    r is a scalar, or (groups,) one radius per agent; with groups = K the m axes split into K
    blocks of m/K and each block is steered towards its own slice of c with magnitude
    Psi(e_x) vbar (0 where the block sits exactly on its centre).
    """
    rollouts, m = x.shape
    d = (x - c).reshape(rollouts, groups, m // groups)
    dist = np.sqrt(np.einsum("rkj,rkj->rk", d, d))
    gain = psi(dist / r) * vbar
    scale = np.divide(gain, dist, out=np.zeros_like(dist), where=dist > 0)
    return (-d * scale[..., None]).reshape(rollouts, m)


def feedforward_reference(x: np.ndarray, c: np.ndarray, dc: np.ndarray, r: np.ndarray | float,
                          dr: np.ndarray | float, beta: np.ndarray,
                          groups: int = 1) -> np.ndarray:
    """Feedforward Stage I (docs/tracking-proof.md): ``v_r = c' + (r' - beta) (x - c) / r``.

    x (R, m) positions, c, dc (m,) the tube centre and its rate, r, dr scalars or (groups,),
    beta (groups,) the feedback rate of each agent (kappa times its funnel width). The
    normalised error z = (x - c)/r then obeys z' = (-beta z + e_v)/r: it shrinks whenever
    beta ||z|| > ||e_v||, so the position stays inside the ball while e_v stays in its funnel.
    """
    rollouts, m = x.shape
    d = (x - c).reshape(rollouts, groups, m // groups)
    gain = (np.broadcast_to(np.asarray(dr, dtype=float), (groups,)) - beta) \
        / np.broadcast_to(np.asarray(r, dtype=float), (groups,))
    return np.asarray(dc, dtype=float).reshape(1, m) + (d * gain[None, :, None]).reshape(rollouts, m)


def funnel_input(e_v: np.ndarray, gamma: np.ndarray, taubar: np.ndarray, psi: Psi) -> np.ndarray:
    """Stage II input -Psi(e_v / gamma) * taubar, (R, p) from e_v (R, p), gamma and taubar (p,)."""
    return -psi(e_v / gamma) * taubar


class TwoStageController:
    """The paper's controller for plants whose input acts on the signal's axes (m = p).

    Parameters
    ----------
    psi: the bounded transformation used in both stages.
    vbar: Stage I speed bound (scalar, ``eqn:bdvelcon_ball``).
    taubar: (p,) input bound.
    funnel: the Stage II funnel (p axes).
    groups: K agents whose positions are the K equal blocks of the signal (1 for one robot).
    agent_radius: how K agents read a scalar tube radius, one of AGENT_RADIUS_MODES.
    law: Stage I law, ``"feedforward"`` (default; provable at realistic limits) or ``"paper"``.
    kappa: the feedforward law's feedback rate over the funnel width (> 1).
    """

    def __init__(self, psi: Psi, vbar: float, taubar: np.ndarray, funnel: Funnel, *,
                 groups: int = 1, agent_radius: str = "shared", law: str = "paper",
                 kappa: float = 1.5) -> None:
        """Store the limits; build the single-rollout fast path."""
        taubar = np.asarray(taubar, dtype=float).reshape(-1)
        if taubar.shape[0] != funnel.dim:
            raise ConfigError(f"controller: input limit has {taubar.shape[0]} axes but the "
                              f"funnel (p_v, q_v, mu_v) has {funnel.dim}")
        if groups < 1 or funnel.dim % groups:
            raise ConfigError(f"system.agents: {groups} agents do not split {funnel.dim} axes")
        if agent_radius not in AGENT_RADIUS_MODES:
            raise ConfigError(f"controller.agent_radius: must be one of {AGENT_RADIUS_MODES}, "
                              f"got {agent_radius!r}")
        if not vbar > 0:
            raise ConfigError(f"system.velocity_limit: must be > 0, got {vbar!r}")
        if law not in STAGE1_LAWS:
            raise ConfigError(f"controller.law: must be one of {STAGE1_LAWS}, got {law!r}")
        if not (math.isfinite(kappa) and kappa > 1.0):
            raise ConfigError(f"controller.kappa: must be a number > 1, got {kappa!r}")
        self.law = law
        self.kappa = float(kappa)
        self.psi = psi
        self.vbar = float(vbar)
        self.taubar = taubar
        self.funnel = funnel
        self.groups = int(groups)
        self.agent_radius = agent_radius
        self.single: Callable[[float, Sequence[float], Sequence[float], Sequence[float],
                               float], list[float]] = self._build_single()

    def agent_radii(self, r: np.ndarray | float) -> np.ndarray | float:
        """The radius each agent's Stage I uses: r itself, or r / sqrt(K) in joint_inner mode
        (the same scale applies to the radius's rate)."""
        if self.groups > 1 and np.ndim(r) == 0 and self.agent_radius == "joint_inner":
            return r / math.sqrt(self.groups)
        return r

    def __call__(self, tube: TubeSample, meas: Measurement) -> ControlOutput:
        """Input for all R rollouts: x, v (R, m) -> u (R, m), with v_r, e_v and gamma_v(t)."""
        gamma = self.funnel.width(tube.t)
        v_ref = self.reference(tube, meas.x, gamma)
        e_v = meas.v - v_ref
        return ControlOutput(funnel_input(e_v, gamma, self.taubar, self.psi), v_ref, e_v, gamma)

    def reference(self, tube: TubeSample, x: np.ndarray,
                  gamma: np.ndarray | None = None) -> np.ndarray:
        """Stage I's reference velocity v_r (R, m) at positions x (R, m) for the tube sample."""
        if self.law == "feedforward":
            gamma = self.funnel.width(tube.t) if gamma is None else gamma
            return feedforward_reference(x, tube.c, tube.dc, self.agent_radii(tube.r),
                                         self.agent_radii(tube.dr), self.beta(gamma),
                                         self.groups)
        return reference_velocity(x, tube.c, self.agent_radii(tube.r), self.vbar, self.psi,
                                  self.groups)

    def beta(self, gamma: np.ndarray) -> np.ndarray:
        """(K,) feedforward feedback rate: kappa times each agent's funnel width ||gamma_v||."""
        return self.kappa * np.linalg.norm(gamma.reshape(self.groups, -1), axis=1)

    def _build_single(self) -> Callable[[float, Sequence[float], Sequence[float],
                                         Sequence[float], float], list[float]]:
        """A closure over plain floats computing tau for one rollout (no numpy per call)."""
        psi = self.psi.scalar
        vbar = self.vbar
        taubar = [float(a) for a in self.taubar]
        spread = [float(a) for a in self.funnel.p_v - self.funnel.q_v]
        floor = [float(a) for a in self.funnel.q_v]
        mus = [float(a) for a in self.funnel.mu_v]
        one_mu = all(mu == mus[0] for mu in mus)
        mu0 = mus[0]
        groups = self.groups
        block = self.funnel.dim // groups
        joint_inner = groups > 1 and self.agent_radius == "joint_inner"
        inv_sqrt_k = 1.0 / math.sqrt(groups)
        exp = math.exp
        sqrt = math.sqrt
        axes = range(len(taubar))

        if self.law == "feedforward":
            return _feedforward_single(psi, taubar, spread, floor, mus, groups, self.kappa,
                                       inv_sqrt_k if joint_inner else 1.0)
        if groups == 1 and one_mu and len(taubar) in (2, 3):
            return _unrolled_single(psi, vbar, taubar, spread, floor, mu0)

        def single(t: float, x: Sequence[float], v: Sequence[float], c: Sequence[float],
                   r: float, dc: Sequence[float] | None = None, dr: float = 0.0) -> list[float]:
            """tau (list of p floats) at time t for position x, velocity v, centre c, radius r."""
            d = [xi - ci for xi, ci in zip(x, c)]
            if groups == 1:
                dist = sqrt(sum([di * di for di in d]))
                s = -psi(dist / r) * vbar / dist if dist > 0.0 else 0.0
                vr = [s * di for di in d]
            else:
                rk = r * inv_sqrt_k if joint_inner else r
                vr = []
                for k in range(groups):
                    dk = d[k * block:(k + 1) * block]
                    dist = sqrt(sum([di * di for di in dk]))
                    s = -psi(dist / rk) * vbar / dist if dist > 0.0 else 0.0
                    vr.extend([s * di for di in dk])
            if one_mu:
                decay = exp(-mu0 * t)
                return [-psi((v[i] - vr[i]) / (spread[i] * decay + floor[i])) * taubar[i]
                        for i in axes]
            return [-psi((v[i] - vr[i]) / (spread[i] * exp(-mus[i] * t) + floor[i])) * taubar[i]
                    for i in axes]

        return single

    def describe(self) -> dict[str, Any]:
        """JSON-able settings for logs and summaries."""
        return {"psi": self.psi.to_config(), "v_bar": self.vbar, "tau_bar": self.taubar.tolist(),
                "p_v": self.funnel.p_v.tolist(), "q_v": self.funnel.q_v.tolist(),
                "mu_v": self.funnel.mu_v.tolist(), "groups": self.groups,
                "agent_radius": self.agent_radius, "law": self.law,
                "kappa": self.kappa if self.law == "feedforward" else None}


def _feedforward_single(psi: Callable[[float], float], taubar: list[float], spread: list[float],
                        floor: list[float], mus: list[float], groups: int, kappa: float,
                        radius_scale: float = 1.0) -> Callable[..., list[float]]:
    """The feedforward law for one rollout on plain floats (dc and dr are needed); each agent
    reads the radius times ``radius_scale`` (1 / sqrt(K) in joint_inner mode)."""
    exp, sqrt = math.exp, math.sqrt
    p = len(taubar)
    block = p // groups
    axes = range(p)

    def single(t: float, x: Sequence[float], v: Sequence[float], c: Sequence[float], r: float,
               dc: Sequence[float] | None = None, dr: float = 0.0) -> list[float]:
        """tau at time t from x, v, the tube's c, r and their rates dc, dr."""
        if dc is None:
            raise ValueError("the feedforward law needs the tube's dc/dt (and dr/dt)")
        gam = [spread[i] * exp(-mus[i] * t) + floor[i] for i in axes]
        r, dr = r * radius_scale, dr * radius_scale
        out = []
        for k in range(groups):
            sl = range(k * block, (k + 1) * block)
            beta = kappa * sqrt(sum([gam[i] * gam[i] for i in sl]))
            g = (dr - beta) / r
            for i in sl:
                vr = dc[i] + g * (x[i] - c[i])
                out.append(-psi((v[i] - vr) / gam[i]) * taubar[i])
        return out

    return single


def _unrolled_single(psi: Callable[[float], float], vbar: float, taubar: list[float],
                     spread: list[float], floor: list[float], mu: float
                     ) -> Callable[[float, Sequence[float], Sequence[float], Sequence[float],
                                    float], list[float]]:
    """The single-rollout law written out for 2 or 3 axes and one decay rate (the common case;
    about half the time of the generic loop)."""
    exp = math.exp
    sqrt = math.sqrt
    a0, a1 = taubar[0], taubar[1]
    s0, s1 = spread[0], spread[1]
    f0, f1 = floor[0], floor[1]
    if len(taubar) == 2:
        def single2(t: float, x: Sequence[float], v: Sequence[float], c: Sequence[float],
                    r: float, dc: Sequence[float] | None = None, dr: float = 0.0) -> list[float]:
            """tau for one 2-D rollout (see TwoStageController.single)."""
            d0 = x[0] - c[0]
            d1 = x[1] - c[1]
            dist = sqrt(d0 * d0 + d1 * d1)
            k = -psi(dist / r) * vbar / dist if dist > 0.0 else 0.0
            g = exp(-mu * t)
            return [-psi((v[0] - k * d0) / (s0 * g + f0)) * a0,
                    -psi((v[1] - k * d1) / (s1 * g + f1)) * a1]

        return single2
    a2, s2, f2 = taubar[2], spread[2], floor[2]

    def single3(t: float, x: Sequence[float], v: Sequence[float], c: Sequence[float],
                r: float, dc: Sequence[float] | None = None, dr: float = 0.0) -> list[float]:
        """tau for one 3-D rollout (see TwoStageController.single)."""
        d0 = x[0] - c[0]
        d1 = x[1] - c[1]
        d2 = x[2] - c[2]
        dist = sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        k = -psi(dist / r) * vbar / dist if dist > 0.0 else 0.0
        g = exp(-mu * t)
        return [-psi((v[0] - k * d0) / (s0 * g + f0)) * a0,
                -psi((v[1] - k * d1) / (s1 * g + f1)) * a1,
                -psi((v[2] - k * d2) / (s2 * g + f2)) * a2]

    return single3


#: keys a ``controller:`` config section may hold (a_r_bar, if stated, is only compared with the
#: bound the verifier proves).
CONTROLLER_KEYS = {"psi", "p_v", "q_v", "mu_v", "a_r_bar", "velocity_limit", "agent_radius",
                   "law", "kappa"}


def funnel_from_config(cfg: Mapping[str, Any], dim: int) -> Funnel:
    """Funnel from ``controller.{p_v, q_v, mu_v}`` (scalars or per-axis lists of length dim)."""
    return Funnel(params.vector(cfg, "p_v", dim, "controller", positive=True),
                  params.vector(cfg, "q_v", dim, "controller", positive=True),
                  params.vector(cfg, "mu_v", dim, "controller", nonnegative=True))


def controller_from_config(cfg: Mapping[str, Any], *, velocity_limit: np.ndarray,
                           input_limit: np.ndarray, groups: int = 1) -> TwoStageController:
    """TwoStageController from a ``controller:`` dict and the plant's (p,) limits.

    Stage I's vbar is the smallest entry of ``controller.velocity_limit`` if given, else of
    the plant's per-axis velocity limit (so that ||v_r|| <= vbar respects every axis).
    """
    params.check_keys(cfg, CONTROLLER_KEYS, "controller")
    input_limit = np.asarray(input_limit, dtype=float)
    velocity_limit = np.asarray(velocity_limit, dtype=float)
    funnel = funnel_from_config(cfg, input_limit.shape[0])
    if "velocity_limit" in cfg:
        velocity_limit = params.vector(cfg, "velocity_limit", velocity_limit.shape[0],
                                       "controller", positive=True)
    vbar = float(np.min(velocity_limit))
    return TwoStageController(make_psi(cfg.get("psi")), vbar, input_limit, funnel, groups=groups,
                              agent_radius=cfg.get("agent_radius", "shared"),
                              law=cfg.get("law", "feedforward"),
                              kappa=params.number(cfg, "kappa", "controller", default=1.5))
