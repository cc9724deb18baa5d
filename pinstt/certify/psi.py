"""Bounded transformations Psi: R -> [-1, 1] used by both controller stages (paper Sec. 4).

Each Psi is odd, non-decreasing and maps 0 to 0, so ``-Psi(e) * bound`` pushes an error back
towards zero with a magnitude never above ``bound``. The paper's case studies use
``tanh(5 x^3)``. A Psi is built from a config dict such as ``{kind: tanh_cubic, gain: 5}``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinstt.errors import ConfigError


@dataclass(frozen=True)
class Psi:
    """A bounded transformation: ``vector`` acts elementwise on arrays, ``scalar`` on floats."""

    kind: str
    gain: float
    vector: Callable[[np.ndarray], np.ndarray]
    scalar: Callable[[float], float]

    def __call__(self, x: np.ndarray | float) -> np.ndarray:
        """Psi applied elementwise to ``x`` (any shape), values in [-1, 1]."""
        return self.vector(np.asarray(x, dtype=float))

    @property
    def at_one(self) -> float:
        """Psi(1): the fraction of the bound applied when an error reaches its limit."""
        return self.scalar(1.0)

    def constants(self) -> "PsiConstants":
        """The proven constants of this Psi on [0, 1] (raises for a kind without them)."""
        return psi_constants(self)

    def to_config(self) -> dict[str, Any]:
        """The config dict that rebuilds this Psi."""
        return {"kind": self.kind, "gain": self.gain}


def _tanh_cubic(k: float) -> Psi:
    """tanh(k x^3): flat near zero (little chatter), saturating fast near |x| = 1 (the paper's)."""
    def vec(x: np.ndarray) -> np.ndarray:
        return np.tanh(k * x * x * x)

    def sca(x: float) -> float:
        return math.tanh(k * x * x * x)

    return Psi("tanh_cubic", k, vec, sca)


def _tanh(k: float) -> Psi:
    """tanh(k x): linear near zero with slope k."""
    def vec(x: np.ndarray) -> np.ndarray:
        return np.tanh(k * x)

    def sca(x: float) -> float:
        return math.tanh(k * x)

    return Psi("tanh", k, vec, sca)


def _saturated_linear(k: float) -> Psi:
    """clip(k x, -1, 1): proportional until saturation at |x| = 1/k."""
    def vec(x: np.ndarray) -> np.ndarray:
        return np.clip(k * x, -1.0, 1.0)

    def sca(x: float) -> float:
        y = k * x
        return 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y)

    return Psi("saturated_linear", k, vec, sca)


#: kind -> (factory taking the gain, default gain). Extend with :func:`register_psi`.
PSI_KINDS: dict[str, tuple[Callable[[float], Psi], float]] = {
    "tanh_cubic": (_tanh_cubic, 5.0),
    "tanh": (_tanh, 1.0),
    "saturated_linear": (_saturated_linear, 1.0),
}


def register_psi(kind: str, factory: Callable[[float], Psi], default_gain: float) -> None:
    """Add a Psi kind to the registry (the factory must return an odd map into [-1, 1])."""
    PSI_KINDS[kind] = (factory, float(default_gain))


def make_psi(cfg: Mapping[str, Any] | str | None = None) -> Psi:
    """Psi from a config dict ``{kind: ..., gain: ...}`` (or a kind name); default tanh(5 x^3)."""
    if cfg is None:
        cfg = {}
    if isinstance(cfg, str):
        cfg = {"kind": cfg}
    if not isinstance(cfg, Mapping):
        raise ConfigError(f"controller.psi: expected a mapping like {{kind: tanh_cubic, gain: 5}}, "
                          f"got {type(cfg).__name__}")
    unknown = set(cfg) - {"kind", "gain"}
    if unknown:
        raise ConfigError(f"controller.psi: unknown key(s) {sorted(unknown)} (allowed: kind, gain)")
    kind = cfg.get("kind", "tanh_cubic")
    if kind not in PSI_KINDS:
        raise ConfigError(f"controller.psi.kind: unknown transformation {kind!r} "
                          f"(known: {', '.join(sorted(PSI_KINDS))})")
    factory, default_gain = PSI_KINDS[kind]
    gain = cfg.get("gain", default_gain)
    if isinstance(gain, bool) or not isinstance(gain, (int, float)) or not math.isfinite(gain) \
            or gain <= 0:
        raise ConfigError(f"controller.psi.gain: must be a positive number, got {gain!r}")
    return factory(float(gain))


@dataclass(frozen=True)
class PsiConstants:
    """What the tracking proof needs of Psi on [0, 1], each an upper bound (outward-rounded).

    slope_sup: sup Psi'(e); ratio_sup: sup Psi(e) / e (e in (0, 1]); inverse(y): the e in [0, 1]
    with Psi(e) = y for y in [0, Psi(1)] (Psi is increasing there), rounded up; elementwise.
    """

    slope_sup: float
    ratio_sup: float
    inverse: Callable[[np.ndarray], np.ndarray]

    @property
    def map_lipschitz(self) -> float:
        """max(slope_sup, ratio_sup): the Lipschitz constant on the unit ball of the paper's
        Stage I map e -> Psi(||e||) e / ||e|| (radially Psi', tangentially Psi(e) / e)."""
        return max(self.slope_sup, self.ratio_sup)


def _bisect(f: Callable[[float], float], lo: float, hi: float) -> float:
    """A root of the increasing-sign-change function f on [lo, hi], to full precision."""
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def psi_constants(psi: Psi) -> PsiConstants:
    """Closed-form (or stationary-point) constants for the registered kinds.

    tanh(k e): Psi' <= k, Psi/e <= k. clip(k e): the same. tanh(k e^3): with y = k e^3,
    Psi' = 3 k^(1/3) y^(2/3) sech^2 y, stationary where y tanh y = 1/3; Psi/e =
    k^(1/3) tanh(y) / y^(1/3), stationary where sinh(2 y) = 6 y (both capped at y = k).
    A kind registered elsewhere has no proven constants: the tracking proof says so.
    """
    k, pad = psi.gain, 1e-9
    if psi.kind in ("tanh", "saturated_linear"):
        def inv(y: np.ndarray) -> np.ndarray:
            y = np.clip(np.asarray(y, dtype=float), 0.0, 1.0 - 1e-16)
            e = np.arctanh(y) / k if psi.kind == "tanh" else y / k
            return np.minimum(1.0, e * (1 + pad))
        return PsiConstants(k * (1 + pad), k * (1 + pad), inv)
    if psi.kind == "tanh_cubic":
        cbrt_k = k ** (1.0 / 3.0)
        y1 = min(k, _bisect(lambda y: y * math.tanh(y) - 1.0 / 3.0, 1e-12, 10.0))
        slope = 3.0 * cbrt_k * y1 ** (2.0 / 3.0) / math.cosh(y1) ** 2
        y2 = min(k, _bisect(lambda y: math.sinh(2.0 * y) - 6.0 * y, 1e-3, 10.0))
        ratio = cbrt_k * math.tanh(y2) / y2 ** (1.0 / 3.0)

        def inv3(y: np.ndarray) -> np.ndarray:
            y = np.clip(np.asarray(y, dtype=float), 0.0, 1.0 - 1e-16)
            e = np.cbrt(np.arctanh(y) / k) * (1 + pad)
            return np.where(y >= math.tanh(k), 1.0, np.minimum(1.0, e))
        return PsiConstants(slope * (1 + pad), ratio * (1 + pad), inv3)
    raise ConfigError(f"controller.psi.kind: no proven constants for {psi.kind!r} (sup Psi', "
                      "sup Psi(e)/e, inverse); the tracking proof supports tanh, tanh_cubic and "
                      "saturated_linear")
