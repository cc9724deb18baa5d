"""Predicates as linear constraints on the flat signal: sound polytope approximations.

Every predicate with robustness floor rho becomes a conjunction of clauses, each clause a
disjunction of polytopes ``{x : A x <= b}`` over the flat signal vector, such that any x in the
described set has ``h(x) >= rho`` (positive predicate) or ``h(x) <= -rho`` (negated predicate).
Each polytope is convex, so a straight segment whose two ends lie in it lies in it entirely.

Balls and cylinders: inside uses an inscribed polytope (``max_j n_j.u <= gamma (r - rho)``, where
``max_j n_j.u >= gamma ||u||`` for every u), outside a face of a circumscribed one
(``n_j.u >= r + rho`` implies ``||u|| >= r + rho``). Bearings (2-D): a cone of half-width below
pi/2 is the intersection of two half-planes through the origin (kept ``eta`` away from it).
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from pinstt.errors import SpecError
from pinstt.stl import ir
from pinstt.stl.semantics import unit_halfspace

#: directions of the polygons approximating discs (2-D balls, cylinders)
POLYGON_SIDES = 8
#: distance (m) a bearing's offset keeps from the origin, where the angle is undefined
BEARING_ETA = 1e-3


@dataclass(frozen=True)
class Polytope:
    """``{x : A x <= b}`` over the flat signal."""

    A: np.ndarray
    b: np.ndarray


Clause = list[Polytope]          # disjunction
Cnf = list[Clause]               # conjunction of clauses


def polygon_directions(sides: int = POLYGON_SIDES) -> tuple[np.ndarray, float]:
    """Unit normals of a regular polygon and gamma = cos(pi / sides)."""
    ang = 2 * np.pi * np.arange(sides) / sides
    return np.stack([np.cos(ang), np.sin(ang)], 1), math.cos(math.pi / sides)


@functools.lru_cache(maxsize=None)
def sphere_directions() -> tuple[np.ndarray, float]:
    """The 26 unit directions of {-1, 0, 1}^3 and gamma = min over unit u of max_j n_j.u.

    The minimum of the maximum of linear functions on the sphere lies where three of them are
    equal; every such point is enumerated, so gamma is exact (up to float rounding, less 1e-9).
    """
    dirs = np.array([d for d in itertools.product((-1, 0, 1), repeat=3) if any(d)], dtype=float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    i, j, k = np.array(list(itertools.combinations(range(len(dirs)), 3))).T
    # u with n_i.u = n_j.u = n_k.u: u is orthogonal to n_i - n_j and n_i - n_k
    u = np.cross(dirs[i] - dirs[j], dirs[i] - dirs[k])
    norm = np.linalg.norm(u, axis=1)
    some = norm >= 1e-12  # three directions on one great circle give no point
    u = u[some] / norm[some, None]
    best = min(1.0, float(np.min(np.max(np.concatenate([u, -u]) @ dirs.T, axis=1))))
    return dirs, best - 1e-9


def norm_directions(dim: int) -> tuple[np.ndarray, float] | None:
    """Directions n_j and gamma with max_j n_j.u >= gamma ||u|| in 2 or 3 dimensions."""
    return polygon_directions() if dim == 2 else sphere_directions() if dim == 3 else None


def _disc_directions(dim: int, what: str) -> tuple[np.ndarray, float]:
    if dim == 2:
        return polygon_directions()
    if dim == 3:
        return sphere_directions()
    raise SpecError(f"the planner supports balls in 2 or 3 dimensions, not {dim} ({what})")


def _embed(rows: np.ndarray, cols: list[int], size: int) -> np.ndarray:
    out = np.zeros((rows.shape[0], size))
    out[:, cols] = rows
    return out


class Atoms:
    """Turns predicates into :data:`Cnf` over a flat signal of ``layout.dim`` components."""

    def __init__(self, layout: ir.SignalLayout) -> None:
        self.layout = layout

    def _offset_map(self, agent: str | None, other: str | None) -> np.ndarray:
        """(n, dim) matrix M with M x = agent's position (minus other's, if given)."""
        n, size = self.layout.agent_dim, self.layout.dim
        out = np.zeros((n, size))
        out[:, self.layout.agent_slice(agent)] = np.eye(n)
        if other is not None:
            out[:, self.layout.agent_slice(other)] -= np.eye(n)
        return out

    def predicate(self, p: ir.Predicate, positive: bool, rho: float) -> Cnf:
        """Sound constraints for ``h_p(x) >= rho`` (positive) or ``h_p(x) <= -rho``."""
        if isinstance(p, ir.Linear):
            w = np.zeros(self.layout.dim)
            for idx, coef in p.weights:
                w[idx] += coef
            if positive:   # w.x + offset >= rho
                return [[Polytope(-w[None, :], np.array([p.offset - rho]))]]
            return [[Polytope(w[None, :], np.array([-p.offset - rho]))]]
        if isinstance(p, ir.InRegion):
            return self.shape(p.region, self._offset_map(p.agent, None), positive, rho, p.name)
        if isinstance(p, ir.Relative):
            return self.shape(p.region, self._offset_map(p.agent, p.other), positive, rho,
                              f"offset {p.agent} - {p.other}")
        if isinstance(p, ir.Bearing):
            return self.bearing(p, positive, rho)
        raise TypeError(f"not a predicate: {p!r}")

    def shape(self, shape: ir.Shape, M: np.ndarray, positive: bool, rho: float, what: str) -> Cnf:
        """Constraints on u = M x for ``shape``'s signed distance >= rho or <= -rho."""
        if isinstance(shape, ir.Union_):
            parts = ir.shapes_of(shape)
            if positive:   # inside some part: one clause, each part a single polytope
                clause: Clause = []
                for part in parts:
                    sub = self.shape(part, M, True, rho, what)
                    clause.extend(sub[0])  # inside a primitive shape is one single-polytope clause
                return [clause]
            return [c for part in parts for c in self.shape(part, M, False, rho, what)]
        A, b = self._faces(shape, M, what)   # shape = {u : A u <= b} (or its approximation)
        if positive:
            return [[self._inside(shape, M, rho, what)]]
        # outside: beyond one face by rho
        return [[Polytope(-A[i:i + 1], np.array([-b[i] - rho])) for i in range(len(b))]]

    def _faces(self, shape: ir.Shape, M: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
        """Outer faces ``A x <= b``: exact for boxes and half-spaces, circumscribed for discs."""
        if isinstance(shape, ir.Box):
            n = len(shape.center)
            eye = np.eye(n)
            c, h = np.asarray(shape.center), np.asarray(shape.half)
            return np.vstack([eye, -eye]) @ M, np.concatenate([c + h, h - c])
        if isinstance(shape, ir.HalfSpace):
            unit, offset = unit_halfspace(shape)
            return np.asarray(unit)[None, :] @ M, np.array([offset])
        dirs, c, r, Mc = self._disc(shape, M, what)
        return dirs @ Mc, dirs @ c + r

    def _disc(self, shape: ir.Shape, M: np.ndarray, what: str):  # noqa: ANN202
        if isinstance(shape, ir.Ball):
            dirs, _ = _disc_directions(len(shape.center), what)
            return dirs, np.asarray(shape.center, float), shape.radius, M
        if isinstance(shape, ir.Cylinder):
            keep = [i for i in range(3) if i != shape.axis]
            dirs, _ = polygon_directions()
            return dirs, np.asarray(shape.center, float), shape.radius, M[keep]
        raise TypeError(f"not a shape: {shape!r}")

    def _inside(self, shape: ir.Shape, M: np.ndarray, rho: float, what: str) -> Polytope:
        if isinstance(shape, ir.Box):
            n = len(shape.center)
            eye = np.eye(n)
            c, h = np.asarray(shape.center), np.asarray(shape.half) - rho
            return Polytope(np.vstack([eye, -eye]) @ M, np.concatenate([c + h, h - c]))
        if isinstance(shape, ir.HalfSpace):
            unit, offset = unit_halfspace(shape)
            return Polytope(np.asarray(unit)[None, :] @ M, np.array([offset - rho]))
        dirs, c, r, Mc = self._disc(shape, M, what)
        if isinstance(shape, ir.Ball):
            _, gamma = _disc_directions(len(shape.center), what)
        else:
            _, gamma = polygon_directions()
        return Polytope(dirs @ Mc, dirs @ c + gamma * (r - rho))

    def bearing(self, p: ir.Bearing, positive: bool, rho: float) -> Cnf:
        """The offset's angle within ``mid +- (half - rho)``, or outside ``mid +- (half + rho)``."""
        if self.layout.agent_dim != 2:
            raise SpecError(f"the planner supports bearing({p.agent}, {p.other}) only for 2-D "
                            "agents")
        M = self._offset_map(p.agent, p.other)
        mid, half = (p.lo + p.hi) / 2, (p.hi - p.lo) / 2
        width = half - rho if positive else half + rho
        if not 0.0 < width < math.pi / 2:
            raise SpecError(f"the planner cannot encode bearing({p.agent}, {p.other}) in "
                            f"[{p.lo:g}, {p.hi:g}] with robustness floor {rho:g}: the cone's "
                            "half-width must lie in (0, pi/2)")
        e1 = np.array([math.cos(mid - width), math.sin(mid - width)])
        e2 = np.array([math.cos(mid + width), math.sin(mid + width)])
        # cross(e1, u) = e1x u_y - e1y u_x >= eta (u counter-clockwise of e1), cross(u, e2) >= eta
        g1 = np.array([-e1[1], e1[0]]) @ M
        g2 = np.array([e2[1], -e2[0]]) @ M
        if positive:
            return [[Polytope(-np.vstack([g1, g2]), np.array([-BEARING_ETA, -BEARING_ETA]))]]
        return [[Polytope(g1[None, :], np.array([-BEARING_ETA])),
                 Polytope(g2[None, :], np.array([-BEARING_ETA]))]]


def shape_extent(shape: ir.Shape) -> list[tuple[int, float, float]]:
    """Per-component (index, lo, hi) of a shape's bounding box (half-spaces have none)."""
    if isinstance(shape, ir.Union_):
        return [e for s in ir.shapes_of(shape) for e in shape_extent(s)]
    if isinstance(shape, ir.Box):
        return [(i, c - h, c + h) for i, (c, h) in enumerate(zip(shape.center, shape.half))]
    if isinstance(shape, ir.Ball):
        return [(i, c - shape.radius, c + shape.radius) for i, c in enumerate(shape.center)]
    if isinstance(shape, ir.Cylinder):
        keep = [i for i in range(3) if i != shape.axis]
        return [(i, c - shape.radius, c + shape.radius) for i, c in zip(keep, shape.center)]
    return []


def shape_size(shape: ir.Shape) -> float:
    """Smallest half-width or radius of a shape's primitives (inf for half-spaces)."""
    sizes = []
    for s in ir.shapes_of(shape):
        if isinstance(s, ir.Box):
            sizes.append(min(s.half))
        elif isinstance(s, (ir.Ball, ir.Cylinder)):
            sizes.append(s.radius)
    return min(sizes, default=math.inf)
