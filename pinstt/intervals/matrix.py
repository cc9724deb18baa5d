"""Sound bounds on interval matrices (docs/architecture.md): the spectral norm, an enclosure of
the inverse, eigenvalue bounds (midpoint-radius form, rounding padded)."""

from __future__ import annotations

import numpy as np

from pinstt.intervals.roundoff import TINY as _TINY
from pinstt.intervals.roundoff import U64 as _U  # unit round-off of float64


def spectral_norm_bound(a: np.ndarray) -> np.ndarray:
    """Upper bound of ||A||_2 for nonnegative (..., n, m) A: min(Frobenius, sqrt(||A||_1 ||A||_inf))."""
    fro = np.sqrt((a * a).sum(axis=(-2, -1)))
    one, inf = a.sum(axis=-2).max(axis=-1), a.sum(axis=-1).max(axis=-1)
    return np.minimum(fro, np.sqrt(one * inf)) * (1 + 64 * _U) + _TINY


def inverse_enclosure(mm: np.ndarray, mr: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Enclosure of M^-1 for every M in [mm - mr, mm + mr] (N, n, n): (mid, rad, rho) with
    rho = ||I - A_c M||_inf bound (the enclosure is valid where rho < 1; elsewhere rad = inf).

    A_c = fl(inv(mm)); E = I - A_c M satisfies |E| <= Ebar := |I - A_c mm| + |A_c| mr (+ the
    rounding of A_c mm), and M^-1 - A_c = E M^-1, so X = |M^-1 - A_c| <= Ebar (|A_c| + X);
    per column ||x_j||_inf <= ||Ebar |a_j|||_inf / (1 - rho) =: xi_j, and then
    X <= Ebar |A_c| + (Ebar 1) xi^T.
    """
    n = mm.shape[-1]
    ac = np.linalg.inv(mm)
    aac = np.abs(ac)
    prod = ac @ mm
    err = (n + 2) * _U * (aac @ np.abs(mm))
    ebar = (np.abs(np.eye(n) - prod) + err + aac @ mr) * (1 + (2 * n + 4) * _U) + _TINY
    rho = ebar.sum(axis=-1).max(axis=-1) * (1 + (n + 2) * _U)
    ea = (ebar @ aac) * (1 + (n + 2) * _U)
    ok = rho < 1.0
    xi = ea.max(axis=-2) / np.where(ok, 1.0 - rho, 1.0)[..., None] * (1 + 4 * _U)   # (N, n)
    x = ea + ebar.sum(axis=-1)[..., :, None] * xi[..., None, :]
    x = x * (1 + (n + 4) * _U) + _TINY
    x = np.where(ok[..., None, None], x, np.inf)
    return ac, x, rho


def eig_bounds(mm: np.ndarray, mr: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """(lambda_min lower, lambda_max upper) bounds (N,) of every symmetric M in [mm - mr, mm + mr]
    (N, n, n) that is a PSD matrix plus a diagonal >= ``floor`` (the rotor inertia): Weyl,
    |lambda_k(M) - lambda_k(mm)| <= ||M - mm||_2 <= ||mr||_2, floored at ``floor``."""
    n = mm.shape[-1]
    ev = np.linalg.eigvalsh(mm)
    # eigvalsh's error: LAPACK's backward-error bound p(n) u ||M|| with p(n) taken as 4 n^2 (an
    # assumption about LAPACK, stated in docs/franka.md; on the certificate's grid the armature
    # floor below is the larger bound, so it decides nothing there)
    ev_err = (4 * n * n) * _U * np.abs(mm).sum(axis=-1).max(axis=-1)
    rad = spectral_norm_bound(mr) + ev_err
    return np.maximum(ev[:, 0] - rad, floor * (1 - 4 * _U)), ev[:, -1] + rad
