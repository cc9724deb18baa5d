"""The guarantee over continuous time: a run checked between its control samples, against the
certified float64 network (not the float32 model the controller reads).

The tracking theorem holds for every t, and for the exact (float64) tube. A plant that knows its
own motion within a step (``within_step``: the double integrator's is closed-form under the held
input and disturbance) is evaluated at ``substeps - 1`` interior times of every step; at those
times and at the samples, the tube margin ``r - ||x - c||`` and the funnel ``|e_v| < gamma_v``
(``e_v = v - v_r`` with v_r of the float64 tube) are checked. Between two checked times ``h``
apart the margin moves by at most ``(L_c + L_r + |x'|) h / 2`` from their mean (the certificate
proves L_c and L_r), which gives a lower bound of the margin over the whole horizon
(``continuous_lower_bound``). At every sample the float32 model's outputs are compared with the
float64 network: their difference must stay within the proven float32 error bound.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from pinstt.control.loop import TubeSample

#: interior check times per control step of `pinstt simulate` (its --substeps default)
SUBSTEPS = 8


#: times per call of the reference network (bounds the memory of its hidden layers)
CHUNK = 20_000


def _chunked(reference: Callable[[np.ndarray], Any], t: np.ndarray) -> list[np.ndarray]:
    """reference(t) evaluated in chunks of CHUNK times, concatenated."""
    parts = [[np.asarray(a, dtype=float) for a in reference(t[i:i + CHUNK])]
             for i in range(0, max(t.size, 1), CHUNK)] if t.size else [reference(t)]
    return [np.concatenate([p[j] for p in parts]) for j in range(len(parts[0]))]


def _margin(x: np.ndarray, c: np.ndarray, r: np.ndarray, groups: int) -> np.ndarray:
    """(..., R) r - ||x_k - c_k|| of the worst agent, x (..., R, m), c (..., m), r (...)."""
    d = x - c[..., None, :]
    blocks = d.reshape(d.shape[:-1] + (groups, -1))
    dist = np.sqrt(np.einsum("...kj,...kj->...k", blocks, blocks))
    return np.min(r[..., None, None] - dist, axis=-1)


class ContinuousCheck:
    """Accumulates the continuous-time check of one closed-loop run (all R rollouts).

    reference: the certified float64 tube, ``t (N,) -> (c, r, dc, dr)``. t: the (T,) control
    grid. substeps: checks per step (>= 1; 1 checks the samples only). groups: K agents.
    lipschitz: the proven (L_c, L_r). float32_bound: the proven bound of the float32 model's
    error (||c32 - c|| + |r32 - r| and the rates), or None.
    """

    def __init__(self, reference: Callable[[np.ndarray], Any], t: np.ndarray, substeps: int,
                 groups: int, rollouts: int, lipschitz: tuple[float, float],
                 float32_bound: float | None, plant: Any = None) -> None:
        """Evaluate the float64 tube once on the samples and every interior check time (none
        for a ``plant`` that gives no motion between samples)."""
        self.t, self.groups = t, int(groups)
        moves = plant is None or getattr(plant, "within_step", None) is not None
        self.substeps = max(1, int(substeps)) if moves else 1
        self.dt = float(t[1] - t[0]) if t.size > 1 else 0.0
        self.s = np.arange(1, self.substeps) * self.dt / self.substeps  # interior offsets (F,)
        self.lipschitz = float(lipschitz[0]) + float(lipschitz[1])
        self.float32_bound = float32_bound
        self.ref = _chunked(reference, t)
        inner = (t[:-1, None] + self.s[None, :]).reshape(-1)
        f = self.s.size
        vals = _chunked(reference, inner) if inner.size else [np.zeros((0,) + a.shape[1:])
                                                             for a in self.ref]
        self.inner = [np.asarray(a, dtype=float).reshape((t.size - 1, f) + a.shape[1:])
                      for a in vals]
        self.min_margin = np.full(rollouts, np.inf)
        self.funnel_ratio = np.zeros(rollouts)
        self.lower_bound = np.inf
        self.float32_cover = 0.0
        self.float32_rates = 0.0
        self.funnel_checked = False
        self.between = False

    def float32_error(self, c32: np.ndarray, r32: np.ndarray, dc32: np.ndarray,
                      dr32: np.ndarray) -> None:
        """The float32 model's outputs on the (T,) grid against the float64 network."""
        c, r, dc, dr = self.ref
        self.float32_cover = float(np.max(np.linalg.norm(c32 - c, axis=-1)
                                          + np.max(np.abs(np.reshape(r32 - r, (r.shape[0], -1))),
                                                   axis=-1)))
        self.float32_rates = float(max(np.max(np.abs(dc32 - dc)), np.max(np.abs(dr32 - dr))))

    def _sample(self, k: int, j: int | None) -> TubeSample:
        """The float64 tube at sample k (j None) or at interior time j of step k."""
        if j is None:
            c, r, dc, dr = (a[k] for a in self.ref)
            return TubeSample(float(self.t[k]), c, float(r), dc, float(dr))
        c, r, dc, dr = (a[k, j] for a in self.inner)
        return TubeSample(float(self.t[k] + self.s[j]), c, float(r), dc, float(dr))

    def _funnel(self, controller: Any, tube: TubeSample, x: np.ndarray, v: np.ndarray) -> None:
        """|e_v| / gamma_v with the float64 tube's v_r (a two-stage controller only)."""
        reference = getattr(controller, "reference", None)
        funnel = getattr(controller, "funnel", None)
        if reference is None or funnel is None:
            return
        self.funnel_checked = True
        ratio = np.max(np.abs(v - reference(tube, x)) / funnel.width(tube.t), axis=1)
        np.maximum(self.funnel_ratio, ratio, out=self.funnel_ratio)

    def step(self, k: int, plant: Any, controller: Any, x0: np.ndarray, v0: np.ndarray,
             x1: np.ndarray, v1: np.ndarray) -> None:
        """Check step k: its start (x0, v0) at t_k (k = 0 only; later starts are the previous
        step's end), its interior and its end (x1, v1) at t_k+1."""
        within = getattr(plant, "within_step", None)
        inner = range(self.s.size) if within is not None else range(0)
        offsets = np.concatenate([[0.0], self.s[:len(inner)], [self.dt]])
        if within is not None:
            points, velocities, rate = within(offsets)
            points[0], points[-1], velocities[0], velocities[-1] = x0, x1, v0, v1
            self.between = True
        else:
            points, velocities = np.stack([x0, x1]), np.stack([v0, v1])
            rate = velocities
        tubes = [self._sample(k, None)] + [self._sample(k, j) for j in inner] \
            + [self._sample(k + 1, None)]
        c = np.stack([tb.c for tb in tubes])
        r = np.array([tb.r for tb in tubes])
        margins = _margin(points, c, r, self.groups)  # (F + 2, R)
        np.minimum(self.min_margin, margins.min(axis=0), out=self.min_margin)
        h = np.diff(offsets)[:, None]
        # the position's rate is linear in t within the step: its largest norm is at an end
        speed = np.max(np.linalg.norm(rate[[0, -1]], axis=-1), axis=0)
        lb = 0.5 * (margins[:-1] + margins[1:]) - 0.5 * (self.lipschitz + speed[None, :]) * h
        self.lower_bound = min(self.lower_bound, float(np.min(lb)))
        for i, (tb, xp, vp) in enumerate(zip(tubes, points, velocities)):
            if i or k == 0:
                self._funnel(controller, tb, xp, vp)

    def summary(self) -> dict[str, Any]:
        """The continuous-time verdict's numbers, and how they were obtained."""
        exact = self.between and self.substeps > 1
        how = (f"the plant's exact zero-order-hold motion at {self.substeps - 1} interior times "
               f"of every step (h = dt / {self.substeps}) and at the samples, against the "
               "certified float64 network; between them the margin is bounded with the proven "
               "L_c + L_r" if exact else
               "the control samples only (the plant gives no motion between samples), against "
               "the certified float64 network")
        within = None if self.float32_bound is None else bool(
            max(self.float32_cover, self.float32_rates) <= self.float32_bound)
        return {"method": "sub-sampled" if exact else "samples", "how": how,
                "substeps": self.substeps if exact else 1,
                "tube": {"min_margin": float(self.min_margin.min()),
                         "exits": int(np.sum(self.min_margin < 0)),
                         "continuous_lower_bound": self.lower_bound,
                         "proven_inside": bool(self.lower_bound > 0)},
                "funnel": None if not self.funnel_checked else {
                    "max_abs_e_v_over_gamma": float(self.funnel_ratio.max()),
                    "rollouts_outside": int(np.sum(self.funnel_ratio >= 1.0))},
                "float32": {"max_cover_error": self.float32_cover,
                            "max_rate_error": self.float32_rates,
                            "proven_bound": self.float32_bound, "within": within}}
