"""Mixed-integer encoding of STL over a C1 quadratic spline on a fixed time grid (no stops).

The rest-to-rest encoding (pinstt.plan.encoding) stops at every knot, so a loop that must close
within a window, or agents that must pass each other, often cannot be planned at all. Here the
path is a uniform quadratic B-spline with ``N`` pieces of ``D = T / N`` seconds and control
points ``P_0 .. P_{N+1}`` (``P_0 = P_1 = x0``: it starts at x0, at rest):

* at the grid time ``tau_j = j D`` the path is at ``M_j = (P_j + P_{j+1}) / 2`` with velocity
  ``V_j = (P_{j+1} - P_j) / D``; piece j (1..N) over ``[tau_{j-1}, tau_j]`` is the quadratic
  Bezier curve with control points ``M_{j-1}, P_j, M_j``, its velocity goes linearly from
  ``V_{j-1}`` to ``V_j`` and its acceleration is the constant ``(V_j - V_{j-1}) / D``;
* so ``|V_{j,i}| <= vbar_i`` for every j bounds the velocity at every time, ``|V_j - V_{j-1}|_i
  <= abar_i D`` the acceleration, and the 2-norm bound of each agent's speed holds through the
  inscribed polygon of the norm ball at every V_j (the norm is convex): all linear, all in
  continuous time. Velocity is continuous everywhere; nothing stops unless the task asks it to.

Formulas are encoded on *elements*: the instants ``tau_j`` and the pieces. ``z(phi, e)`` means
phi holds with robustness at least rho at every time of element e:

* predicate on an instant: its polytope (pinstt.plan.geometry) holds at ``M_j``; on a piece: at
  its three Bezier control points (the curve lies in their convex hull);
* and / or: all / at least one of the children;
* ``F[a,b] psi`` on e = [lo, hi]: some instant ``tau_j`` in ``[hi + a + delta, lo + b - delta]``
  with psi there (a piece meeting every window when no instant fits);
* ``G[a,b] psi`` on e: ``hi + b <= T`` and psi on every piece that overlaps ``[lo + a, hi + b]``;
* ``phi U[a,b] psi`` on e: some instant ``tau_j`` in ``[hi + a, lo + b - delta]`` with psi there
  and phi on every piece overlapping ``[lo, tau_j]`` (the verifier's closed until: phi at
  ``tau_j`` too; phi at the instant itself when ``tau_j = lo``).

These are sufficient conditions, so a solution satisfies the task in continuous time.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pinstt.plan import nnf
from pinstt.plan.boolean import FormulaEncoder
from pinstt.plan.encoding import Problem
from pinstt.plan.geometry import Polytope, norm_directions
from pinstt.plan.milp import Model

#: the second smoothing program may use this much more than the smallest peak acceleration
PEAK_SLACK = 1.25

#: an element of the grid: ("at", j) the instant j D, ("piece", j) the piece [(j-1) D, j D]
Element = tuple[str, int]


class SplineEncoding(FormulaEncoder):
    """The MILP of ``problem`` over ``pieces`` spline pieces; :meth:`path` reads a solution."""

    def __init__(self, problem: Problem, pieces: int) -> None:
        self.p, self.N = problem, int(pieces)
        self.D = problem.horizon / self.N
        self.m = Model()
        self.memo: dict[tuple[nnf.Node, Element], int] = {}
        self._build_path()
        top = self.holds(problem.formula, ("at", 0))
        self.m.fix(top, 1.0)

    # ---------------------------------------------------------------- path and dynamics
    def _build_path(self) -> None:
        p, N, m, D = self.p, self.N, self.m, self.D
        dim = p.x0.size
        self.P = [[m.var(float(p.lower[d]), float(p.upper[d])) for d in range(dim)]
                  for _ in range(N + 2)]
        for k in (0, 1):
            for d in range(dim):
                m.fix(self.P[k][d], float(p.x0[d]))
        for j in range(1, N + 1):          # V_j = (P_{j+1} - P_j) / D, |V_j| <= vbar
            for d in range(dim):
                v = float(p.vmax[d]) * D
                m.row({self.P[j + 1][d]: 1.0, self.P[j][d]: -1.0}, lo=-v, hi=v)
                # (V_j - V_{j-1}) / D, |.| <= abar
                a = float(p.amax[d]) * D * D
                m.row({self.P[j + 1][d]: 1.0, self.P[j][d]: -2.0, self.P[j - 1][d]: 1.0},
                      lo=-a, hi=a)
            self._norm_speed(j)

    def _norm_speed(self, j: int) -> None:
        """Each agent: ``max_k n_k.V_j <= gamma L`` (so ``||V_j|| <= L``)."""
        p, n = self.p, self.p.agent_dim
        found = norm_directions(n) if p.speed is not None else None
        if found is None:
            return
        dirs, gamma = found
        bound = gamma * float(p.speed) * self.D
        for start in range(0, p.x0.size, n):
            for nk in dirs:
                terms: dict[int, float] = {}
                for c in range(n):
                    if nk[c] != 0.0:
                        terms[self.P[j + 1][start + c]] = float(nk[c])
                        terms[self.P[j][start + c]] = -float(nk[c])
                self.m.row(terms, hi=bound)

    # ---------------------------------------------------------------- elements
    def span(self, e: Element) -> tuple[float, float]:
        """The element's time interval."""
        kind, j = e
        return (j * self.D, j * self.D) if kind == "at" else ((j - 1) * self.D, j * self.D)

    def instants(self, lo: float, hi: float) -> list[Element]:
        """The grid instants within [lo, hi]."""
        first = max(0, math.ceil(lo / self.D - 1e-9))
        last = min(self.N, math.floor(hi / self.D + 1e-9))
        return [("at", j) for j in range(first, last + 1)]

    def pieces_over(self, lo: float, hi: float) -> list[Element]:
        """The pieces overlapping [lo, hi] (the one or two holding it when it is an instant)."""
        tol = 1e-9 * max(1.0, self.p.horizon)
        if hi - lo > tol:
            first = max(1, math.floor(lo / self.D + 1e-9) + 1)
            last = min(self.N, math.ceil(hi / self.D - 1e-9))
        else:
            first = max(1, math.ceil(lo / self.D - 1e-9))
            last = min(self.N, first)
        return [("piece", j) for j in range(first, last + 1)]

    # ---------------------------------------------------------------- formula
    def _eventually(self, z: int, node: nnf.EventuallyN, e: Element) -> None:
        lo, hi = self.span(e)
        delta = self.p.delta
        cands = self.instants(hi + node.a + delta, lo + node.b - delta)
        if not cands:  # a window shorter than the element: a piece that meets every window
            cands = [q for q in self.pieces_over(hi + node.a + delta, lo + node.b - delta)
                     if self.span(q)[1] >= hi + node.a + delta - 1e-9
                     and self.span(q)[0] <= lo + node.b - delta + 1e-9]
        self._any(z, [self.holds(node.arg, q) for q in cands])

    def _always(self, z: int, node: nnf.AlwaysN, e: Element) -> None:
        lo, hi = self.span(e)
        if hi + node.b > self.p.horizon + 1e-9:
            self.m.row({z: 1.0}, hi=0.0)
            return
        for q in self.pieces_over(lo + node.a, hi + node.b):
            self.m.row({z: 1.0, self.holds(node.arg, q): -1.0}, hi=0.0)

    def _until(self, z: int, node: nnf.UntilN, e: Element) -> None:
        lo, hi = self.span(e)
        options = []
        for q in self.instants(hi + node.a, lo + node.b - self.p.delta):
            tq = self.span(q)[0]
            w = self._indicator()   # this instant is the witness
            needs = [self.holds(node.rhs, q)]
            if tq - lo > 1e-9:
                needs += [self.holds(node.lhs, r) for r in self.pieces_over(lo, tq)]
            else:
                needs.append(self.holds(node.lhs, q))
            for n_ in needs:
                self.m.row({w: 1.0, n_: -1.0}, hi=0.0)
            options.append(w)
        self._any(z, options)

    # ---------------------------------------------------------------- predicates
    def _points(self, e: Element) -> list[dict[int, float]]:
        """Each point the element's constraint must hold at, as {variable: weight} per axis."""
        kind, j = e
        dim = self.p.x0.size

        def mid(k: int) -> list[dict[int, float]]:
            return [{self.P[k][d]: 0.5, self.P[k + 1][d]: 0.5} for d in range(dim)]

        if kind == "at":
            return [mid(j)]
        return [mid(j - 1), [{self.P[j][d]: 1.0} for d in range(dim)], mid(j)]

    def _atom(self, atom: nnf.Atom, e: Element) -> int:
        m = self.m
        z = m.binary()
        for clause in self.p.atoms.predicate(atom.pred, atom.positive, self.p.rho):
            if len(clause) == 1:
                self._polytope(clause[0], e, z)
                continue
            terms = {z: 1.0}
            for poly in clause:
                y = m.binary()
                self._polytope(poly, e, y)
                terms[y] = -1.0
            m.row(terms, hi=0.0)
        return z

    def _polytope(self, poly: Polytope, e: Element, z: int) -> None:
        """``A x <= b`` at every control point of element e whenever ``z`` is 1."""
        lo, hi = self.p.lower, self.p.upper
        points = self._points(e)
        for a, b in zip(poly.A, poly.b):
            top = float(np.sum(np.where(a > 0, a * hi, a * lo)))
            bottom = float(np.sum(np.where(a > 0, a * lo, a * hi)))
            if top <= b:
                continue
            if bottom > b:
                self.m.row({z: 1.0}, hi=0.0)
                return
            big = top - b
            for point in points:
                terms: dict[int, float] = {}
                for d, coef in enumerate(a):
                    if coef != 0.0:
                        for v, w in point[d].items():
                            terms[v] = terms.get(v, 0.0) + float(coef) * w
                terms[z] = big
                self.m.row(terms, hi=float(b) + big)

    # ---------------------------------------------------------------- solution
    def _second(self, j: int, d: int) -> dict[int, float]:
        """``D^2`` times the acceleration of piece j on axis d, as {variable: weight}."""
        return {self.P[j + 1][d]: 1.0, self.P[j][d]: -2.0, self.P[j - 1][d]: 1.0}

    def _bound_abs(self, terms: dict[int, float], u: int) -> None:
        """Rows ``|sum terms| <= u``."""
        self.m.row({**terms, u: -1.0}, hi=0.0)
        self.m.row({**{k: -c for k, c in terms.items()}, u: -1.0}, hi=0.0)

    def smoothest(self, values: np.ndarray, time_limit: float) -> np.ndarray:
        """A solution with the same switches as ``values`` that a tube follows easily, by two
        linear programs with the binaries held: (1) the smallest peak |acceleration| per axis;
        (2) with the peak held within PEAK_SLACK of that, the fewest and smallest changes of
        acceleration (sum over knots and axes of |a_j - a_{j-1}|). The first point HiGHS finds
        changes its acceleration on almost every piece and uses the whole acceleration limit at
        each change; the tube fitted to it overshoots that limit where the plan bends, and the
        tracking proof bounds the tube's acceleration. ``values`` (or the first program's point)
        when a program does not solve in time."""
        m, dim, N = self.m, self.p.x0.size, self.N
        marks = len(m.lower)
        start = time.perf_counter()
        peak = [m.var(0.0) for _ in range(dim)]
        for j in range(1, N + 1):
            for d in range(dim):
                self._bound_abs(self._second(j, d), peak[d])
        padded = np.concatenate([values, np.zeros(len(m.lower) - marks)])
        sol = m.solve(time_limit, cost={u: 1.0 for u in peak}, fixed=padded)
        if sol.values is None:
            return values
        first = sol.values
        for d in range(dim):   # the peak found, with room for the second program
            m.upper[peak[d]] = PEAK_SLACK * float(first[peak[d]]) + 1e-9 * self.D ** 2
        cost: dict[int, float] = {}
        for j in range(2, N + 1):
            for d in range(dim):
                u = m.var(0.0)
                cost[u] = 1.0
                jerk = dict(self._second(j, d))
                for k, c in self._second(j - 1, d).items():
                    jerk[k] = jerk.get(k, 0.0) - c
                self._bound_abs(jerk, u)
        left = time_limit - (time.perf_counter() - start)
        padded = np.concatenate([first, np.zeros(len(m.lower) - len(first))])
        sol = m.solve(max(0.05, left), cost=cost, fixed=padded)
        best = sol.values if sol.values is not None else first
        return best[:marks]

    def control_points(self, values: np.ndarray) -> np.ndarray:
        """The solution's control points (N + 2, dim)."""
        return np.array([[values[v] for v in row] for row in self.P])


def spline_sample(P: np.ndarray, D: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
    """Position, velocity, acceleration (len(t), dim) of the uniform quadratic B-spline with
    control points ``P`` (N + 2, dim) and pieces of ``D`` seconds, at times ``t`` in [0, N D]."""
    N = len(P) - 2
    j = np.clip(np.floor(t / D).astype(int) + 1, 1, N)       # piece of each time
    s = np.clip(t / D - (j - 1), 0.0, 1.0)[:, None]
    m0, p1, m1 = (P[j - 1] + P[j]) / 2, P[j], (P[j] + P[j + 1]) / 2
    x = (1 - s) ** 2 * m0 + 2 * s * (1 - s) * p1 + s ** 2 * m1
    v = (2 * (1 - s) * (p1 - m0) + 2 * s * (m1 - p1)) / D
    a = (P[j + 1] - 2 * P[j] + P[j - 1]) / D ** 2
    return x, v, a


def spline_peaks(P: np.ndarray, D: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact per-axis peak |velocity| and |acceleration| of the spline (at its control points)."""
    V = np.diff(P, axis=0) / D
    A = np.diff(P, n=2, axis=0) / D ** 2
    return np.max(np.abs(V), axis=0), np.max(np.abs(A), axis=0)


def window_lengths(node: nnf.Node) -> list[float]:
    """Lengths b - a of every positive temporal window in the formula."""
    out: list[float] = []
    if isinstance(node, (nnf.EventuallyN, nnf.AlwaysN, nnf.UntilN)):
        if node.b > node.a:
            out.append(node.b - node.a)
    for child in _children(node):
        out += window_lengths(child)
    return out


def _children(node: nnf.Node) -> tuple[nnf.Node, ...]:
    if isinstance(node, (nnf.AndN, nnf.OrN)):
        return node.args
    if isinstance(node, (nnf.EventuallyN, nnf.AlwaysN)):
        return (node.arg,)
    if isinstance(node, nnf.UntilN):
        return (node.lhs, node.rhs)
    return ()


#: the coarsest piece the grid uses (s): a piece bends at one constant acceleration
LONGEST_PIECE = 2.0
#: the most pieces a grid may have (the MILP grows with them)
MOST_PIECES = 400


def piece_counts(problem: Problem) -> list[int]:
    """Grid sizes tried, coarse to fine: the coarsest resolves the shortest window twice over
    (so a witness instant fits in it), turns within half the plan's corner time
    (vbar / abar) and is at most LONGEST_PIECE s long; then twice and four times as fine."""
    T = problem.horizon
    shortest = min(window_lengths(problem.formula), default=T)
    corner = float(np.max(problem.vmax / problem.amax))
    coarse = min((shortest - 2 * problem.delta) / 2, T / 6, max(corner / 2, 0.25), LONGEST_PIECE)
    coarse = max(coarse, T / MOST_PIECES)
    counts: list[int] = []
    for factor in (1, 2, 4):
        n = min(MOST_PIECES, max(4, math.ceil(T / coarse * factor - 1e-9)))
        if n not in counts:
            counts.append(n)
    return counts
