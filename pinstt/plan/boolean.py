"""The Boolean skeleton shared by the planner's STL encodings: one memoised 0/1 indicator per
(formula node, time element), with constants, conjunction and disjunction encoded here and the
atoms and temporal operators by each encoding (rest-to-rest segments, or spline pieces)."""

from __future__ import annotations

from typing import Any

from pinstt.plan import nnf
from pinstt.plan.milp import Model


class FormulaEncoder:
    """Base of an encoding: ``holds(node, e)`` is the indicator that ``node`` holds at element
    ``e``; a subclass sets ``m`` and ``memo`` and defines ``_atom``, ``_eventually``,
    ``_always`` and ``_until``."""

    m: Model
    memo: dict[tuple[nnf.Node, Any], int]

    def holds(self, node: nnf.Node, e: Any) -> int:
        """The indicator z(node, e)."""
        key = (node, e)
        if key not in self.memo:
            self.memo[key] = self._encode(node, e)
        return self.memo[key]

    def _encode(self, node: nnf.Node, e: Any) -> int:
        m = self.m
        if isinstance(node, nnf.Const):
            z = m.binary()
            m.fix(z, 1.0 if node.value else 0.0)
            return z
        if isinstance(node, nnf.Atom):
            return self._atom(node, e)
        z = self._indicator()
        if isinstance(node, nnf.AndN):
            for c in node.args:
                m.row({z: 1.0, self.holds(c, e): -1.0}, hi=0.0)
        elif isinstance(node, nnf.OrN):
            self._any(z, [self.holds(c, e) for c in node.args])
        elif isinstance(node, nnf.EventuallyN):
            self._eventually(z, node, e)
        elif isinstance(node, nnf.AlwaysN):
            self._always(z, node, e)
        elif isinstance(node, nnf.UntilN):
            self._until(z, node, e)
        else:
            raise TypeError(f"not a planner node: {node!r}")
        return z

    def _indicator(self) -> int:
        """A new 0/1 indicator (continuous ones would do, since only children that hold can
        carry one above zero, but HiGHS branches better on these)."""
        return self.m.binary()

    def _any(self, z: int, options: list[int]) -> None:
        """``z <= sum options`` (z = 0 when there is none)."""
        terms = {z: 1.0}
        for o in options:
            terms[o] = terms.get(o, 0.0) - 1.0
        self.m.row(terms, hi=0.0)

    def _atom(self, atom: nnf.Atom, e: Any) -> int:  # pragma: no cover - every encoding has one
        raise NotImplementedError

    def _eventually(self, z: int, node: nnf.EventuallyN, e: Any) -> None:  # pragma: no cover
        raise NotImplementedError

    def _always(self, z: int, node: nnf.AlwaysN, e: Any) -> None:  # pragma: no cover
        raise NotImplementedError

    def _until(self, z: int, node: nnf.UntilN, e: Any) -> None:  # pragma: no cover
        raise NotImplementedError
