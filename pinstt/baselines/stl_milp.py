"""Per-time-step mixed-integer encoding of STL (Raman et al. 2014/2015), solved by HiGHS.

The standard encoding: the discrete-time double integrator at a coarse step, one binary per
predicate (face, for a region's complement) and time step with big-M rows, conjunction and
disjunction nodes as continuous [0, 1] variables (``z <= z_i``, ``z <= sum z_i``: integral
wherever they matter, as the atoms are), one robustness margin rho on every predicate,
maximised. This is the per-step unrolling that pinstt's own planner (``pinstt/plan``, a
piecewise-linear encoding) avoids; only box, half-space and linear predicates are encoded.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from pinstt.errors import SpecError
from pinstt.plan import nnf
from pinstt.plan.milp import Model, new_highs
from pinstt.stl import ir

BIG_M = 10.0
RHO_CAP = 1.0


@dataclass
class MilpPlan:
    """A solved plan: x, v (K+1, 2), u (K, 2) at step ``step``; rho its margin; solver facts."""

    x: np.ndarray
    v: np.ndarray
    u: np.ndarray
    step: float
    rho: float
    status: str
    seconds: float
    rows: int
    binaries: int


def _faces(shape: ir.Shape) -> list[tuple[np.ndarray, float]]:
    """Linear pieces (a, b) of a region's signed distance ``min_j (a_j . p + b_j)``."""
    if isinstance(shape, ir.Box):
        out = []
        for i, (c, h) in enumerate(zip(shape.center, shape.half)):
            e = np.zeros(len(shape.center))
            e[i] = 1.0
            out += [(-e, h + c), (e, h - c)]
        return out
    if isinstance(shape, ir.HalfSpace):
        n = np.asarray(shape.normal, dtype=float)
        return [(-n / np.linalg.norm(n), shape.offset / np.linalg.norm(n))]
    raise SpecError(f"the MILP baseline encodes boxes and half-spaces only, not {type(shape).__name__}")


class StlMilp:
    """Builds the MILP for one spec, start and input limit at step ``step`` over K steps."""

    def __init__(self, spec: ir.Spec, x0: np.ndarray, u_max: float, step: float,
                 workspace: tuple[float, float], input_weight: float = 1e-3,
                 past: np.ndarray | None = None, v_now: np.ndarray | None = None) -> None:
        """Variables for states, inputs and rho and the formula's rows, from the start at rest.

        past: (k+1, 2) positions already visited at the coarse steps 0..k (MPC), the last the
        measured one; they are pinned, the model's dynamics start at step k from ``v_now``.
        """
        if spec.layout.dim != 2:
            raise SpecError("the MILP baseline is for the planar benchmarks (2 signals)")
        self.spec, self.step = spec, float(step)
        self.K = int(round(spec.horizon / step))
        m = self.model = Model()
        lo, hi = workspace
        self.x = [[m.var(lo, hi) for _ in range(2)] for _ in range(self.K + 1)]
        self.v = [[m.var() for _ in range(2)] for _ in range(self.K + 1)]
        self.u = [[m.var(-u_max, u_max) for _ in range(2)] for _ in range(self.K)]
        self.rho = m.var(-RHO_CAP, RHO_CAP)
        self.cost = {self.rho: -1.0}
        past = np.asarray(x0, dtype=float)[None, :] if past is None else np.asarray(past, float)
        self.k0 = len(past) - 1
        for k in range(self.k0, self.K):
            for i in range(2):
                s = m.var(0.0, u_max)
                m.row({s: 1.0, self.u[k][i]: -1.0}, lo=0.0)
                m.row({s: 1.0, self.u[k][i]: 1.0}, lo=0.0)
                self.cost[s] = input_weight
                d = self.step
                m.row({self.x[k + 1][i]: 1.0, self.x[k][i]: -1.0, self.v[k][i]: -d,
                       self.u[k][i]: -0.5 * d * d}, 0.0, 0.0)
                m.row({self.v[k + 1][i]: 1.0, self.v[k][i]: -1.0, self.u[k][i]: -d}, 0.0, 0.0)
        self._memo: dict[tuple[int, int], int] = {}
        root = self._node(nnf.to_nnf(spec.formula), 0)
        m.fix(root, 1.0)
        for k, xk in enumerate(past):
            for i in range(2):
                self.model.fix(self.x[k][i], float(xk[i]))
        for i in range(2):
            self.model.fix(self.v[self.k0][i], 0.0 if v_now is None else float(v_now[i]))

    def _window(self, k: int, a: float, b: float) -> range:
        lo = k + math.ceil(a / self.step - 1e-9)
        hi = min(k + math.floor(b / self.step + 1e-9), self.K)
        return range(lo, hi + 1)

    def _node(self, node: nnf.Node, k: int) -> int:
        """The [0, 1] variable 'node holds at step k with margin rho' (memoised)."""
        key = (id(node), k)
        if key in self._memo:
            return self._memo[key]
        m = self.model
        if isinstance(node, nnf.Const):
            z = m.var(float(node.value), float(node.value))
        elif isinstance(node, nnf.Atom):
            z = self._atom(node, k)
        elif isinstance(node, (nnf.AndN, nnf.AlwaysN)):
            kids = (node.args if isinstance(node, nnf.AndN) else None)
            zs = ([self._node(a, k) for a in kids] if kids is not None else
                  [self._node(node.arg, j) for j in self._window(k, node.a, node.b)])
            z = m.var(0.0, 1.0)
            for zi in zs:
                m.row({z: 1.0, zi: -1.0}, hi=0.0)
        elif isinstance(node, (nnf.OrN, nnf.EventuallyN)):
            zs = ([self._node(a, k) for a in node.args] if isinstance(node, nnf.OrN) else
                  [self._node(node.arg, j) for j in self._window(k, node.a, node.b)])
            z = m.var(0.0, 1.0)
            terms = {z: 1.0}
            for zi in zs:
                terms[zi] = terms.get(zi, 0.0) - 1.0
            m.row(terms, hi=0.0)
        else:
            raise SpecError("the MILP baseline does not encode until")
        self._memo[key] = z
        return z

    def _atom(self, atom: nnf.Atom, k: int) -> int:
        """Binary z with rows ``z = 1 => (-)h(x_k) >= rho``."""
        if not isinstance(atom.pred, (ir.InRegion, ir.Linear)):
            raise SpecError(f"the MILP baseline does not encode {type(atom.pred).__name__}")
        if isinstance(atom.pred, ir.Linear):
            faces = [(np.array([dict(atom.pred.weights).get(i, 0.0) for i in range(2)]),
                      atom.pred.offset)]
        else:
            faces = [f for s in ir.shapes_of(atom.pred.region) for f in _faces(s)]
            if len(ir.shapes_of(atom.pred.region)) > 1:
                raise SpecError("the MILP baseline does not encode region unions")
        m = self.model
        z = m.binary()
        xk = self.x[k]

        def margin_row(a: np.ndarray, b: float, sign: float, gate: int) -> None:
            # sign * (a . x + b) - rho + M (1 - gate) >= 0
            terms = {xk[0]: sign * a[0], xk[1]: sign * a[1], self.rho: -1.0, gate: -BIG_M}
            m.row(terms, lo=-BIG_M - sign * b)

        if atom.positive:  # every face: conjunction under one binary
            for a, b in faces:
                margin_row(a, b, 1.0, z)
        else:  # complement: some face violated by rho (one binary per face)
            ws = []
            for a, b in faces:
                w = m.binary()
                margin_row(a, b, -1.0, w)
                ws.append(w)
            m.row({z: 1.0, **{w: -1.0 for w in ws}}, hi=0.0)
        return z

    def solve(self, time_limit: float, threads: int = 1) -> MilpPlan | None:
        """Maximise rho (minus a small input L1 cost) with HiGHS; None when no point is found."""
        import highspy

        start = time.perf_counter()
        m = self.model
        h = new_highs(highspy)
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", int(threads))
        h.setOptionValue("time_limit", max(0.01, float(time_limit)))
        lp = highspy.HighsLp()
        n, r = len(m.lower), len(m.row_lower)
        lp.num_col_, lp.num_row_ = n, r
        cost = np.zeros(n)
        for i, c in self.cost.items():
            cost[i] = c
        lp.col_cost_ = cost
        lp.col_lower_ = np.asarray(m.lower, dtype=float)
        lp.col_upper_ = np.asarray(m.upper, dtype=float)
        lp.row_lower_ = np.asarray(m.row_lower, dtype=float)
        lp.row_upper_ = np.asarray(m.row_upper, dtype=float)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kRowwise
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n, r
        lens = [len(ri) for ri in m.row_index]
        lp.a_matrix_.start_ = np.concatenate([[0], np.cumsum(lens)]).astype(np.int32)
        lp.a_matrix_.index_ = np.asarray([i for ri in m.row_index for i in ri], dtype=np.int32)
        lp.a_matrix_.value_ = np.asarray([v for rv in m.row_value for v in rv], dtype=float)
        lp.integrality_ = [highspy.HighsVarType.kInteger if b else highspy.HighsVarType.kContinuous
                           for b in m.integer]
        h.passModel(lp)
        h.run()
        status = h.modelStatusToString(h.getModelStatus())
        seconds = time.perf_counter() - start
        if h.getInfo().primal_solution_status != highspy.kSolutionStatusFeasible:
            return None
        val = np.asarray(h.getSolution().col_value)
        pick = lambda rows: np.array([[val[i] for i in row] for row in rows])  # noqa: E731
        return MilpPlan(pick(self.x), pick(self.v), pick(self.u), self.step, float(val[self.rho]),
                        status, seconds, r, m.n_binaries)
