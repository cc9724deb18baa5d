"""Baselines of the paper's Sec. 6 comparison (MILP, MPC, CBF, PPC, gradient), not product stages.

Each module is one published method, run on the benchmarks' double integrator and checked with
pinstt's own STL robustness; they share :class:`pinstt.baselines.common.BaselineResult`.

Where this package sits among the others, and what it may import: docs/architecture.md.
"""
