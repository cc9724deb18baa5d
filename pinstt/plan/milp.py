"""A small sparse MILP builder solved by HiGHS (highspy): variables, rows, one solve call."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

INF = math.inf

#: A linear expression: ({variable index: coefficient}, constant).
Terms = dict[int, float]


@dataclass
class Solution:
    """Outcome of one solve: ``status`` is ``feasible``, ``infeasible`` or ``unknown``."""

    status: str
    values: np.ndarray | None
    seconds: float
    detail: str


@dataclass
class Model:
    """Columns and rows of a mixed-integer linear program (objective: none, feasibility)."""

    lower: list[float] = field(default_factory=list)
    upper: list[float] = field(default_factory=list)
    integer: list[bool] = field(default_factory=list)
    row_lower: list[float] = field(default_factory=list)
    row_upper: list[float] = field(default_factory=list)
    row_index: list[list[int]] = field(default_factory=list)
    row_value: list[list[float]] = field(default_factory=list)

    @property
    def n_binaries(self) -> int:
        """Number of binary variables."""
        return sum(self.integer)

    def var(self, lo: float = -INF, hi: float = INF) -> int:
        """A new continuous variable in [lo, hi]; its index."""
        self.lower.append(lo)
        self.upper.append(hi)
        self.integer.append(False)
        return len(self.lower) - 1

    def binary(self) -> int:
        """A new 0/1 variable; its index."""
        i = self.var(0.0, 1.0)
        self.integer[i] = True
        return i

    def row(self, terms: Terms, lo: float = -INF, hi: float = INF) -> None:
        """The constraint ``lo <= sum terms <= hi`` (zero coefficients dropped)."""
        items = [(i, v) for i, v in terms.items() if v != 0.0]
        if not items:
            if lo > 1e-12 or hi < -1e-12:
                # 0 must lie in [lo, hi]: record an infeasible row so that the solver proves it
                self.row_lower.append(lo)
                self.row_upper.append(hi)
                self.row_index.append([])
                self.row_value.append([])
            return
        self.row_lower.append(lo)
        self.row_upper.append(hi)
        self.row_index.append([i for i, _ in items])
        self.row_value.append([v for _, v in items])

    def fix(self, i: int, value: float) -> None:
        """Fix variable ``i`` to ``value``."""
        self.lower[i] = self.upper[i] = value

    def solve(self, time_limit: float, threads: int = 1, seed: int = 0,
              cost: dict[int, float] | None = None, fixed: np.ndarray | None = None) -> Solution:
        """Find any feasible point with HiGHS within ``time_limit`` seconds; with ``cost``, the
        point that minimises it, and with ``fixed`` (a previous solution), over the continuous
        variables only, the binaries held at their values there (a linear program)."""
        import highspy

        start = time.perf_counter()
        h = new_highs(highspy)
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", int(threads))
        h.setOptionValue("time_limit", max(0.01, float(time_limit)))
        h.setOptionValue("random_seed", int(seed))
        h.setOptionValue("mip_rel_gap", 1.0)  # feasibility problem: the first incumbent is enough
        lp = highspy.HighsLp()
        n = len(self.lower)
        lp.num_col_, lp.num_row_ = n, len(self.row_lower)
        costs = np.zeros(n)
        for i, c in (cost or {}).items():
            costs[i] = c
        lp.col_cost_ = costs
        lower, upper = np.asarray(self.lower, dtype=float), np.asarray(self.upper, dtype=float)
        if fixed is not None:
            binary = np.asarray(self.integer)
            lower[binary] = upper[binary] = np.round(fixed[binary])
        lp.col_lower_, lp.col_upper_ = lower, upper
        lp.row_lower_ = np.asarray(self.row_lower, dtype=float)
        lp.row_upper_ = np.asarray(self.row_upper, dtype=float)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n, len(self.row_lower)
        lengths = [len(r) for r in self.row_index]
        lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int32)
        lp.a_matrix_.index_ = np.asarray([i for r in self.row_index for i in r], dtype=np.int32)
        lp.a_matrix_.value_ = np.asarray([v for r in self.row_value for v in r], dtype=float)
        if fixed is None:
            lp.integrality_ = [highspy.HighsVarType.kInteger if b
                               else highspy.HighsVarType.kContinuous for b in self.integer]
        h.passModel(lp)
        h.run()
        status = h.getModelStatus()
        text = h.modelStatusToString(status)
        seconds = time.perf_counter() - start
        has_point = h.getInfo().primal_solution_status == highspy.kSolutionStatusFeasible
        if has_point:
            return Solution("feasible", np.asarray(h.getSolution().col_value), seconds, text)
        if status == highspy.HighsModelStatus.kInfeasible:
            return Solution("infeasible", None, seconds, text)
        return Solution("unknown", None, seconds, text)


def new_highs(highspy):  # noqa: ANN001, ANN202
    """A Highs instance; its start-up banner (printed to fd 1 by the C++ library) is dropped."""
    import os
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            return highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def affine(coeffs: Sequence[float], variables: Sequence[int]) -> Terms:
    """``sum coeffs[i] * x[variables[i]]`` as terms."""
    out: Terms = {}
    for c, v in zip(coeffs, variables):
        out[v] = out.get(v, 0.0) + float(c)
    return out
