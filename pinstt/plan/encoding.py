"""Mixed-integer encoding of STL over a piecewise-linear path with free knot times.

After Sun, Chen, Mitra, Fan (2022), with the binaries of Raman et al.: knots ``q_0 .. q_{K+1}``
at times ``0 = t_0 = t_1 <= t_2 <= ... <= t_{K+1} = T``; segment 0 is the start point itself
(``q_0 = q_1 = x0``), segments 1..K move. A binary ``z(phi, s)`` means "phi holds, with robustness
at least rho, at every time of segment s = [t_s, t_{s+1}]"; the task is ``z(spec, 0) = 1``.

The rules are sufficient conditions (so a solution satisfies the task in continuous time, for
any time parametrisation that moves monotonically along each segment within its times):

* predicate: its polytope (pinstt.plan.geometry) holds at both knots of the segment (convex);
* and / or: all / at least one of the children's z;
* ``F[a,b] psi`` on segment i: some segment j with z(psi, j), ``t_{j+1} >= t_{i+1} + a + delta``
  and ``t_j <= t_i + b - delta`` (then every window [t+a, t+b], t in segment i, meets segment j
  at least delta inside its ends; a still segment j may last no time, so the witness can be one
  instant, at which the robot is at rest: pinstt's sampled check of the timed plan decides);
* ``G[a,b] psi`` on segment i: ``t_{i+1} + b <= T``, and every segment j >= i is either in
  z(psi, j), or ends before the windows open (``t_{j+1} <= t_i + a - eps``) or starts after they
  close (``t_j >= t_{i+1} + b + eps``);
* ``phi U[a,b] psi`` on segment i: some j >= i with z(psi, j), ``t_{i+1} + a <= t_j <= t_i + b -
  delta`` and z(phi, l) for i <= l < j (psi holds at t_j, phi on [t_i, t_j)).

Dynamics: each segment either dwells (a binary ``moving_k = 0`` pins ``q_{k+1} = q_k``; it may
last any time, even none, so a witness that must hold on a whole segment costs no time) or is
travelled from rest to rest with a trapezoidal speed profile (see pinstt.plan.timing), which
meets per-axis limits |v_i| <= vbar_i and |a_i| <= abar_i whenever
``|q_{k+1,i} - q_{k,i}| <= vbar_i (tau_k - kappa moving_k)``, kappa = max_i vbar_i / abar_i,
tau_k the segment's duration: linear constraints. Optionally each agent's 2-norm speed is bounded by L
the same way, through an inscribed polygon (polyhedron in 3-D) of the norm ball.

Big-M constants are the exact ranges of each linear expression over the workspace box (and
of the knot times over [0, T]), so they are as small as the box allows.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from pinstt.plan import nnf
from pinstt.plan.boolean import FormulaEncoder
from pinstt.plan.geometry import Atoms, Polytope, norm_directions
from pinstt.plan.milp import Model


#: bisection steps of :meth:`Encoding.slowest` (the share of the limits to 1/64)
SLOW_STEPS = 6


@dataclass(frozen=True)
class Problem:
    """What the encoding needs: formula, horizon, start, limits, workspace box, margins."""

    formula: nnf.Node
    atoms: Atoms
    horizon: float
    x0: np.ndarray
    vmax: np.ndarray        # per flat axis
    amax: np.ndarray        # per flat axis
    lower: np.ndarray       # workspace box of the flat signal
    upper: np.ndarray
    rho: float              # robustness floor of every predicate
    delta: float = 0.0      # minimum overlap (s) of an eventually's witness with its windows
    speed: float | None = None   # bound on each agent's 2-norm speed (2-D and 3-D agents)
    agent_dim: int = 0

    @property
    def kappa(self) -> float:
        """Acceleration time of the common trapezoidal profile (s)."""
        return float(np.max(self.vmax / self.amax))


class Encoding(FormulaEncoder):
    """The MILP of ``problem`` with ``segments`` moving segments; :meth:`knots` reads a solution."""

    def __init__(self, problem: Problem, segments: int) -> None:
        self.p, self.K = problem, int(segments)
        self.m = Model()
        self.eps = max(1e-3, 1e-5 * problem.horizon)
        self.memo: dict[tuple[nnf.Node, int], int] = {}
        self._atom_memo: dict[tuple[nnf.Atom, int], int] = {}
        self._build_path()
        top = self.holds(problem.formula, 0)
        self.m.fix(top, 1.0)

    # ---------------------------------------------------------------- path and dynamics
    def _build_path(self) -> None:
        p, K, m = self.p, self.K, self.m
        dim, T, kappa = p.x0.size, p.horizon, p.kappa
        self.q = [[m.var(float(p.lower[d]), float(p.upper[d])) for d in range(dim)]
                  for _ in range(K + 2)]
        for k in (0, 1):
            for d in range(dim):
                m.fix(self.q[k][d], float(p.x0[d]))
        # knot times are free in [0, T]: a segment that moves lasts at least kappa, one that
        # dwells (binary moving_k = 0 pins q_{k+1} = q_k) may last any time, even none
        self.t_lo = [0.0, 0.0] + [0.0] * K
        self.t_hi = [0.0, 0.0] + [T] * K
        self.t_lo[-1] = self.t_hi[-1] = T
        self.t = [m.var(lo, max(lo, hi)) for lo, hi in zip(self.t_lo, self.t_hi)]
        self._t_bounds = {v: (lo, max(lo, hi)) for v, lo, hi in zip(self.t, self.t_lo, self.t_hi)}
        self.moving = {k: m.binary() for k in range(1, K + 1)}  # segment 0 is the start point
        # the rows bounding a move by its time (speed and 2-norm), which :meth:`slowest` scales
        self.rate_rows: list[int] = []
        for k in range(1, K + 1):
            m.row({self.t[k + 1]: 1.0, self.t[k]: -1.0}, lo=0.0)
            mk = self.moving[k]
            for d in range(dim):
                v = float(p.vmax[d])
                span = float(p.upper[d] - p.lower[d])
                for sign in (1.0, -1.0):
                    # |q_{k+1} - q_k| <= v (t_{k+1} - t_k - kappa moving_k)
                    self.rate_rows.append(len(m.row_lower))
                    m.row({self.q[k + 1][d]: sign, self.q[k][d]: -sign,
                           self.t[k + 1]: -v, self.t[k]: v, mk: v * kappa}, hi=0.0)
                    # |q_{k+1} - q_k| <= span moving_k: a dwell does not move
                    m.row({self.q[k + 1][d]: sign, self.q[k][d]: -sign, mk: -span}, hi=0.0)
            self._norm_speed(k)

    def _norm_speed(self, k: int) -> None:
        """Each agent: ``max_j n_j.(q_{k+1} - q_k) <= gamma L (tau_k - kappa moving_k)``, so that
        its 2-norm speed stays within L (the inscribed polygon's factor gamma)."""
        p, n = self.p, self.p.agent_dim
        found = norm_directions(n) if p.speed is not None else None
        if found is None:
            return
        dirs, gamma = found
        bound = gamma * float(p.speed)
        for start in range(0, p.x0.size, n):
            for nj in dirs:
                terms = {self.t[k + 1]: -bound, self.t[k]: bound,
                         self.moving[k]: bound * p.kappa}
                for c in range(n):
                    if nj[c] != 0.0:
                        terms[self.q[k + 1][start + c]] = float(nj[c])
                        terms[self.q[k][start + c]] = -float(nj[c])
                self.rate_rows.append(len(self.m.row_lower))
                self.m.row(terms, hi=0.0)

    # ---------------------------------------------------------------- formula
    def _time_row(self, terms: dict[int, float], const: float, z: int) -> None:
        """``sum terms + const <= 0`` whenever binary ``z`` is 1 (big-M from the time bounds)."""
        worst = const + sum(c * (self._t_bounds[v][1] if c > 0 else self._t_bounds[v][0])
                            for v, c in terms.items())
        big = max(0.0, worst)
        self.m.row({**terms, z: big}, hi=big - const)

    def _segments_from(self, s: int) -> range:
        return range(s, self.K + 1)

    def _eventually(self, z: int, node: nnf.EventuallyN, i: int) -> None:
        t, m, delta = self.t, self.m, self.p.delta
        choices = {z: 1.0}
        for j in self._segments_from(i):
            if self.t_lo[j] > self.t_hi[i] + node.b - delta + 1e-9:
                break  # segment j cannot start inside the windows
            if self.t_hi[j + 1] < self.t_lo[i + 1] + node.a + delta - 1e-9:
                continue
            w = m.binary()
            m.row({w: 1.0, self.holds(node.arg, j): -1.0}, hi=0.0)
            # t_{i+1} + a + delta - t_{j+1} <= 0 and t_j - t_i - b + delta <= 0 when w
            self._time_row(_lin(t[i + 1], 1.0, t[j + 1], -1.0), node.a + delta, w)
            self._time_row(_lin(t[j], 1.0, t[i], -1.0), -node.b + delta, w)
            choices[w] = choices.get(w, 0.0) - 1.0
        m.row(choices, hi=0.0)

    def _always(self, z: int, node: nnf.AlwaysN, i: int) -> None:
        t, m, eps, T = self.t, self.m, self.eps, self.p.horizon
        self._time_row({t[i + 1]: 1.0}, node.b - T, z)
        for j in self._segments_from(i):
            if self.t_lo[j] >= self.t_hi[i + 1] + node.b + eps:
                break  # always after the windows
            terms = {self.holds(node.arg, j): -1.0, z: 1.0}
            if node.a > 0 and self.t_lo[j + 1] <= self.t_hi[i] + node.a - eps:
                before = m.binary()  # t_{j+1} <= t_i + a - eps
                self._time_row(_lin(t[j + 1], 1.0, t[i], -1.0), -node.a + eps, before)
                terms[before] = terms.get(before, 0.0) - 1.0
            if self.t_hi[j] >= self.t_lo[i + 1] + node.b + eps:
                after = m.binary()   # t_j >= t_{i+1} + b + eps
                self._time_row(_lin(t[i + 1], 1.0, t[j], -1.0), node.b + eps, after)
                terms[after] = terms.get(after, 0.0) - 1.0
            m.row(terms, hi=0.0)

    def _until(self, z: int, node: nnf.UntilN, i: int) -> None:
        t, m, delta = self.t, self.m, self.p.delta
        choices = {z: 1.0}
        for j in self._segments_from(i):
            if self.t_lo[j] > self.t_hi[i] + node.b - delta + 1e-9:
                break
            if self.t_hi[j] < self.t_lo[i + 1] + node.a - 1e-9:
                continue
            w = m.binary()
            m.row({w: 1.0, self.holds(node.rhs, j): -1.0}, hi=0.0)
            for l in range(i, j):
                m.row({w: 1.0, self.holds(node.lhs, l): -1.0}, hi=0.0)
            self._time_row(_lin(t[i + 1], 1.0, t[j], -1.0), node.a, w)
            self._time_row(_lin(t[j], 1.0, t[i], -1.0), -node.b + delta, w)
            choices[w] = choices.get(w, 0.0) - 1.0
        m.row(choices, hi=0.0)

    # ---------------------------------------------------------------- predicates
    def _atom(self, atom: nnf.Atom, s: int) -> int:
        m = self.m
        z = m.binary()
        for clause in self.p.atoms.predicate(atom.pred, atom.positive, self.p.rho):
            if len(clause) == 1:
                self._polytope(clause[0], s, z)
                continue
            terms = {z: 1.0}
            for poly in clause:
                y = m.binary()
                self._polytope(poly, s, y)
                terms[y] = -1.0
            m.row(terms, hi=0.0)
        return z

    def _polytope(self, poly: Polytope, s: int, z: int) -> None:
        """``A q <= b`` at both knots of segment s whenever ``z`` is 1."""
        lo, hi = self.p.lower, self.p.upper
        for a, b in zip(poly.A, poly.b):
            top = float(np.sum(np.where(a > 0, a * hi, a * lo)))   # max of a.x over the box
            bottom = float(np.sum(np.where(a > 0, a * lo, a * hi)))
            if top <= b:
                continue       # holds everywhere in the box
            big = top - b
            if bottom > b:     # holds nowhere: z must be 0
                self.m.row({z: 1.0}, hi=0.0)
                return
            knots = (s, s + 1) if s > 0 else (0,)
            for k in knots:
                terms = {self.q[k][d]: float(a[d]) for d in range(len(a)) if a[d] != 0.0}
                terms[z] = big
                self.m.row(terms, hi=float(b) + big)

    # ---------------------------------------------------------------- solution
    def slowest(self, values: np.ndarray, time_limit: float) -> np.ndarray:
        """A solution with the same switches as ``values`` whose moves use the smallest share
        lam of the speed and acceleration limits (every move's ``|q_{k+1} - q_k| <= lam vbar
        (tau_k - kappa)``: its peak speed and acceleration scale with lam), by bisection over
        linear programs with the binaries held. The first point HiGHS finds moves at the limits
        and dwells for the rest; a tube fitted to it bends at the whole acceleration limit,
        which the tracking proof's budget barely covers. ``values`` when nothing slower is
        found in time."""
        m = self.m
        start = time.perf_counter()
        cols = set(self.t) | set(self.moving.values())
        saved = [list(m.row_value[i]) for i in self.rate_rows]
        best, lo, hi = values, 0.0, 1.0
        try:
            for _ in range(SLOW_STEPS):
                left = time_limit - (time.perf_counter() - start)
                if left <= 0:
                    break
                lam = 0.5 * (lo + hi)
                for i, row in zip(self.rate_rows, saved):
                    m.row_value[i] = [v * lam if j in cols else v
                                      for j, v in zip(m.row_index[i], row)]
                sol = m.solve(left, fixed=best)
                if sol.values is None:
                    lo = lam
                else:
                    best, hi = sol.values, lam
        finally:
            for i, row in zip(self.rate_rows, saved):
                m.row_value[i] = row
        return best

    def knots(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Knot times (K+1,) and positions (K+1, dim) of a solution, the start point once."""
        times = np.array([values[v] for v in self.t[1:]])
        points = np.array([[values[v] for v in row] for row in self.q[1:]])
        times[0] = 0.0
        times = np.maximum.accumulate(times)
        times[-1] = self.p.horizon
        points[0] = self.p.x0
        # a still segment holds its knot exactly (the solver's tolerance would leave ~1e-7 of a
        # move there, which a segment of no duration would make a jump)
        for k in range(1, self.K + 1):
            if values[self.moving[k]] < 0.5:
                points[k] = points[k - 1]
        return times, points


def _lin(a: int, ca: float, b: int, cb: float) -> dict[int, float]:
    out: dict[int, float] = {a: ca}
    out[b] = out.get(b, 0.0) + cb
    return out


def count(encoding: Encoding) -> dict[str, int]:
    """Size of the MILP (for logs and benchmarks)."""
    m = encoding.m
    return {"segments": encoding.K, "variables": len(m.lower), "binaries": m.n_binaries,
            "rows": len(m.row_lower)}

