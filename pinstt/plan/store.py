"""``plan.npz``: the knots and the sampled timed plan, with provenance embedded."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pinstt.artifacts import atomic_path, check_meta
from pinstt.errors import ArtifactError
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


def plan_found(path: str | Path) -> bool:
    """Whether ``plan.npz`` holds a plan (False for the record of ``write_no_plan``)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return "found" not in data.files or bool(data["found"])
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such plan file; run 'pinstt plan' first") from None
    except (KeyError, ValueError, OSError) as exc:
        raise ArtifactError(f"{path}: not a pinstt plan file ({exc})") from None


def read_plan(path: str | Path) -> tuple[StoredPlan | None, dict[str, Any]]:
    """Load ``plan.npz`` and check its format version; the plan is None when the file records
    that none was found."""
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = check_meta(json.loads(str(data["meta"])), "plan", path)
            if "found" in data.files and not bool(data["found"]):
                return None, meta
            plan = StoredPlan(data["knot_times"], data["knots"], data["t"], data["x"], data["v"],
                              float(data["robustness"]))
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such plan file; run 'pinstt plan' first") from None
    except (KeyError, ValueError, OSError) as exc:
        raise ArtifactError(f"{path}: not a pinstt plan file ({exc})") from None
    return plan, meta
