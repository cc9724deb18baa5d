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
