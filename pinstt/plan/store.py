"""``plan.npz``: the knots and the sampled timed plan, with provenance embedded."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.errors import ArtifactError
from pinstt.files.artifacts import atomic_path, check_meta
from pinstt.files.inputs import number_of, read_npz, text_of
from pinstt.plan.search import PlanResult


@dataclass(frozen=True)
class StoredPlan:
    """What the later stages read from plan.npz."""

    knot_times: np.ndarray
    knots: np.ndarray
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    robustness: float


def write_plan(path: str | Path, result: PlanResult, meta: dict[str, Any]) -> None:
    """Atomically write ``plan.npz``."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, knot_times=result.knot_times, knots=result.knots, t=result.t,
                     x=result.x, v=result.v, robustness=np.array(result.robustness),
                     meta=np.array(json.dumps(meta)))


def write_no_plan(path: str | Path, reason: str, meta: dict[str, Any]) -> None:
    """Atomically write a ``plan.npz`` that records that no plan was found, and why
    (``pinstt plan --optional``: training then starts without a warm start)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, found=np.array(False), reason=np.array(reason),
                     meta=np.array(json.dumps(meta)))


def _arrays(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of ``plan.npz``, read within the caps of :mod:`pinstt.files.inputs`."""
    _, data = read_npz(path, "pinstt plan file", missing="; run 'pinstt plan' first",
                       hint="; rerun 'pinstt plan'")
    return data


def plan_found(path: str | Path) -> bool:
    """Whether ``plan.npz`` holds a plan (False for the record of ``write_no_plan``)."""
    data = _arrays(path)
    try:
        return "found" not in data or bool(number_of(data["found"]))
    except TypeError:
        raise ArtifactError(f"{path}: not a pinstt plan file ('found' is not a flag); rerun "
                            "'pinstt plan'") from None


def read_plan(path: str | Path) -> tuple[StoredPlan | None, dict[str, Any]]:
    """Load ``plan.npz`` and check its format version; the plan is None when the file records
    that none was found."""
    data = _arrays(path)
    try:
        meta = check_meta(json.loads(text_of(data, "meta")), "plan", path)
        if "found" in data and not bool(number_of(data["found"])):
            return None, meta
        plan = StoredPlan(data["knot_times"], data["knots"], data["t"], data["x"], data["v"],
                          number_of(data["robustness"]))
    except ArtifactError:
        raise
    except KeyError as exc:
        raise ArtifactError(f"{path}: not a pinstt plan file (no array {exc}); rerun "
                            "'pinstt plan'") from None
    except (ValueError, TypeError, RecursionError) as exc:
        first = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise ArtifactError(f"{path}: not a pinstt plan file ({first}); rerun 'pinstt plan'") \
            from None
    _check_plan(plan, path)
    return plan, meta


def _check_plan(plan: StoredPlan, path: str | Path) -> None:
    """Shapes and values the warm start relies on: finite floats, increasing times, one
    position and velocity row per time."""
    def fail(what: str) -> ArtifactError:
        return ArtifactError(f"{path}: not a usable plan ({what}); rerun 'pinstt plan'")

    for name in ("knot_times", "knots", "t", "x", "v"):
        values = getattr(plan, name)
        if values.dtype.kind not in "fiu" or not np.all(np.isfinite(values)):
            raise fail(f"array '{name}' is not finite numbers")
    t, x, v = plan.t, plan.x, plan.v
    if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
        raise fail(f"times t of shape {t.shape} do not increase")
    if x.ndim != 2 or x.shape[0] != t.size or x.shape[1] < 1 or v.shape != x.shape:
        raise fail(f"x {x.shape} and v {v.shape} must both be ({t.size}, dim)")
    if not np.isfinite(plan.robustness):
        raise fail("its robustness is not finite")
