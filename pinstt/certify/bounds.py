"""Continuous-time bounds of the tube network over time cells, and the bisection prover.

For every time cell ``[t_lo, t_hi]`` we bound ``c, r, dc/dt, dr/dt`` for *all* t in the cell.
Two sound enclosures are propagated through the network side by side and
intersected at every layer:

* plain interval bound propagation (IBP) of the hidden state ``h`` and of its time derivative
  ``dh`` (monotone pieces of each activation and of its slope, interval products);
* a first-order Taylor model in the single input variable: each quantity is
  ``x0 + x1 * d + [-e, e]`` for ``d = s - s_mid`` in ``[-rho, rho]`` (``s`` the normalised time),
  with remainders from the slope range (mean-value form) or a global bound on the next derivative.

IBP alone over-approximates linearly in the cell width, with a constant that grows with the
product of ``|W|`` over the layers; the Taylor model is exact to first order, so a few
bisections give bounds that are tight to second order in the cell width.

Everything is float64 numpy. Round-off is covered by widening every affine step by the classical
dot-product error bound ``gamma_n * |W| |x|`` and every elementwise step by a few ulps; this is
not directed rounding, but it exceeds the float64 error of these evaluations by orders of
magnitude, and the deployed float32 model has its own tolerance anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

# NetParams and net_params live in the torch-free pinstt.certify.params; re-exported here
from pinstt.certify.params import ACTIVATIONS, NetParams, Network, net_params  # noqa: F401
from pinstt.intervals.activations import (SUP_F2, SUP_F3, SUP_SIG2, act2_eval, act_eval,
                                          act_range, sig_slope_range, sigmoid, slope_range,
                                          softplus)
from pinstt.intervals.interval import affine_iv, intersect, magnitude, mul_iv, scale_iv
from pinstt.intervals.roundoff import EPS, PAD, pad
from pinstt.intervals.taylor import TM, tm_affine, tm_function, tm_mul, tm_pick, tm_range, tm_scale


Check = Literal["speed", "radius_rate", "radius_min"]
CHECKS: tuple[str, ...] = ("speed", "radius_rate", "radius_min")


# --------------------------------------------------------------------------------------------
# network parameters and exact float64 evaluation
# --------------------------------------------------------------------------------------------


def evaluate(net: Network, t: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                   np.ndarray, np.ndarray]:
    """Exact float64 evaluation of the network (same formula as ``TubeNet.forward``).

    Parameters
    ----------
    net : the network (or its extracted parameters).
    t : (N,) times.

    Returns
    -------
    c : (N, dim); r : (N,); dc : (N, dim); dr : (N,)
    """
    p = net_params(net)
    t = np.asarray(t, dtype=np.float64).reshape(-1, 1)
    h = (2.0 / p.t_final) * t - 1.0
    dh = np.full_like(h, 2.0 / p.t_final)
    for w, b in p.hidden:
        z = h @ w.T + b
        dz = dh @ w.T
        h, slope = act_eval(p.activation, z)
        dh = slope * dz
    o = h @ p.head_w.T + p.head_b
    do = dh @ p.head_w.T
    c = p.c_offset + p.c_scale * o[:, : p.dim]
    dc = p.c_scale * do[:, : p.dim]
    zr = o[:, p.dim]
    r = p.r_floor + p.r_scale * softplus(zr)
    dr = p.r_scale * sigmoid(zr) * do[:, p.dim]
    return c, r, dc, dr


# --------------------------------------------------------------------------------------------
# network bounds
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TubeBounds:
    """Enclosures of the tube over K time cells, valid for every t in ``[t_lo[k], t_hi[k]]``.

    Attributes
    ----------
    t_lo, t_hi : (K,) cell ends.
    c_lo, c_hi, dc_lo, dc_hi : (K, dim) bounds of the centre and its time derivative.
    r_lo, r_hi, dr_lo, dr_hi : (K,) bounds of the radius and its time derivative.
    """

    t_lo: np.ndarray
    t_hi: np.ndarray
    c_lo: np.ndarray
    c_hi: np.ndarray
    r_lo: np.ndarray
    r_hi: np.ndarray
    dc_lo: np.ndarray
    dc_hi: np.ndarray
    dr_lo: np.ndarray
    dr_hi: np.ndarray
    #: optional first-order model dc(t) in a + b u + [-e, e], u in [-1, 1]: (a, b, e), each (K, dim)
    dc_model: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def speed_upper(self, groups: int = 1) -> np.ndarray:
        """(K,) upper bound of ``||dc/dt||_2`` per cell (of the fastest agent's block of the
        centre when ``groups`` > 1: each of K agents owns dim / groups axes).

        The smaller of the norm of the per-component max |.| and, with the first-order model,
        ``max(||a + b||, ||a - b||) + ||e||`` (the norm of an affine function of u is convex,
        so its maximum over [-1, 1] is at an end); the latter is tight to second order even
        when the components peak at different times.
        """
        def norm(x: np.ndarray) -> np.ndarray:
            """(K, groups) norms of each agent's block."""
            return np.linalg.norm(x.reshape(x.shape[0], groups, -1), axis=2)

        m = magnitude(self.dc_lo, self.dc_hi)
        box = norm(m)
        if self.dc_model is not None:
            a, b, e = self.dc_model
            ends = np.maximum(norm(a + b), norm(a - b))
            slack = PAD * (1.0 + np.sum(np.abs(a) + np.abs(b), axis=1))[:, None]
            box = np.minimum(box, ends + norm(e) + slack)
        return np.max(box, axis=1) * (1.0 + 8.0 * EPS)

    def radius_rate_upper(self) -> np.ndarray:
        """(K,) upper bound of ``|dr/dt|`` per cell."""
        return magnitude(self.dr_lo, self.dr_hi)


def network_bounds(net: Network, t_lo: np.ndarray, t_hi: np.ndarray) -> TubeBounds:
    """Sound bounds of ``c, r, dc/dt, dr/dt`` over each time cell ``[t_lo[k], t_hi[k]]``.

    Parameters
    ----------
    net : the tube network (or :func:`net_params` of it).
    t_lo, t_hi : (K,) cell ends, ``t_lo <= t_hi``.

    Returns
    -------
    TubeBounds with (K, dim) / (K,) arrays.
    """
    p = net_params(net)
    t_lo = np.atleast_1d(np.asarray(t_lo, dtype=np.float64))
    t_hi = np.atleast_1d(np.asarray(t_hi, dtype=np.float64))
    if t_lo.shape != t_hi.shape or t_lo.ndim != 1:
        raise ValueError(f"t_lo and t_hi must be 1-D of one shape, got {t_lo.shape} and {t_hi.shape}")
    if not (np.all(np.isfinite(t_lo)) and np.all(np.isfinite(t_hi))):
        raise ValueError("cell ends must be finite")
    if np.any(t_hi < t_lo):
        raise ValueError("every cell needs t_lo <= t_hi")
    act = p.activation
    k = t_lo.shape[0]
    gain = 2.0 / p.t_final

    # normalised input s = gain * t - 1 over the cell, as an interval and as a Taylor model
    s_lo, s_hi = pad(gain * t_lo - 1.0, gain * t_hi - 1.0)
    s_mid = 0.5 * (s_lo + s_hi)
    rho = (0.5 * (s_hi - s_lo) + EPS * (np.abs(s_lo) + np.abs(s_hi))).reshape(k, 1)
    h_lo, h_hi = s_lo.reshape(k, 1), s_hi.reshape(k, 1)
    h_tm: TM = (s_mid.reshape(k, 1), np.ones((k, 1)), np.zeros((k, 1)))
    dh_lo = dh_hi = np.full((k, 1), gain)
    dh_tm: TM = (np.full((k, 1), gain), np.zeros((k, 1)), np.zeros((k, 1)))

    for w, b in p.hidden:
        # pre-activation and its derivative
        z_tm = tm_affine(h_tm, w, b, rho)
        z_lo, z_hi = intersect(*affine_iv(h_lo, h_hi, w, b), *tm_range(z_tm, rho))
        dz_tm = tm_affine(dh_tm, w, None, rho)
        dz_lo, dz_hi = intersect(*affine_iv(dh_lo, dh_hi, w, None), *tm_range(dz_tm, rho))
        # slope range over the z range, widened to contain the Taylor centre z0
        z0 = z_tm[0]
        zw_lo, zw_hi = np.minimum(z_lo, z0), np.maximum(z_hi, z0)
        sl_lo, sl_hi = slope_range(act, zw_lo, zw_hi)
        # activation
        f0, f1 = act_eval(act, z0)
        h_tm = tm_function(f0, f1, z_tm, rho, sl_lo, sl_hi, SUP_F2[act])
        h_lo, h_hi = intersect(*act_range(act, z_lo, z_hi), *tm_range(h_tm, rho))
        # slope as a Taylor model: first order (Lagrange, sup|f'''|) or the plain slope range
        f2 = act2_eval(act, z0)
        u = np.abs(z_tm[1]) * rho + z_tm[2]
        g_first: TM = (f1, f2 * z_tm[1],
                       np.abs(f2) * z_tm[2] + 0.5 * SUP_F3[act] * u * u
                       + PAD * (1.0 + np.abs(f1) + np.abs(f2 * z_tm[1]) * rho))
        g_zero: TM = (0.5 * (sl_lo + sl_hi), np.zeros_like(f1),
                      0.5 * (sl_hi - sl_lo) + EPS * (np.abs(sl_lo) + np.abs(sl_hi)))
        g_tm = tm_pick(g_first, g_zero)
        # derivative dh = act'(z) * dz
        dh_tm = tm_mul(g_tm, dz_tm, rho)
        dh_lo, dh_hi = intersect(*mul_iv(sl_lo, sl_hi, dz_lo, dz_hi), *tm_range(dh_tm, rho))

    o_tm = tm_affine(h_tm, p.head_w, p.head_b, rho)
    o_lo, o_hi = intersect(*affine_iv(h_lo, h_hi, p.head_w, p.head_b), *tm_range(o_tm, rho))
    do_tm = tm_affine(dh_tm, p.head_w, None, rho)
    do_lo, do_hi = intersect(*affine_iv(dh_lo, dh_hi, p.head_w, None), *tm_range(do_tm, rho))
    d = p.dim

    # centre and its derivative
    c_tm = tm_scale((o_tm[0][:, :d], o_tm[1][:, :d], o_tm[2][:, :d]), p.c_scale, p.c_offset)
    c_lo, c_hi = intersect(*scale_iv(p.c_scale, o_lo[:, :d], o_hi[:, :d], p.c_offset),
                           *tm_range(c_tm, rho))
    dc_tm = tm_scale((do_tm[0][:, :d], do_tm[1][:, :d], do_tm[2][:, :d]), p.c_scale)
    dc_lo, dc_hi = intersect(*scale_iv(p.c_scale, do_lo[:, :d], do_hi[:, :d]),
                             *tm_range(dc_tm, rho))

    # radius: softplus is monotone
    zr_tm: TM = (o_tm[0][:, d], o_tm[1][:, d], o_tm[2][:, d])
    rho1 = rho[:, 0]
    zr_lo, zr_hi = o_lo[:, d], o_hi[:, d]
    sp_lo, sp_hi = pad(softplus(zr_lo), softplus(zr_hi))
    r_lo, r_hi = scale_iv(p.r_scale, sp_lo, sp_hi, p.r_floor)

    # radius rate dr = r_scale * sigmoid(zr) * dzr
    sg_lo, sg_hi = pad(sigmoid(zr_lo), sigmoid(zr_hi))
    dzr_tm: TM = (do_tm[0][:, d], do_tm[1][:, d], do_tm[2][:, d])
    z0 = zr_tm[0]
    zw_lo, zw_hi = np.minimum(zr_lo, z0), np.maximum(zr_hi, z0)
    s0 = sigmoid(z0)
    s1 = s0 * (1.0 - s0)
    ds_lo, ds_hi = pad(*sig_slope_range(zw_lo, zw_hi))
    sig_first = tm_function(s0, s1, zr_tm, rho1, ds_lo, ds_hi, SUP_SIG2)
    gw_lo, gw_hi = pad(sigmoid(zw_lo), sigmoid(zw_hi))
    sig_zero: TM = (0.5 * (gw_lo + gw_hi), np.zeros_like(s0),
                    0.5 * (gw_hi - gw_lo) + EPS * (np.abs(gw_lo) + np.abs(gw_hi)))
    sig_tm = tm_pick(sig_first, sig_zero)
    dr_tm = tm_scale(tm_mul(sig_tm, dzr_tm, rho1), p.r_scale)
    iv_lo, iv_hi = mul_iv(sg_lo, sg_hi, do_lo[:, d], do_hi[:, d])
    dr_lo, dr_hi = intersect(*scale_iv(p.r_scale, iv_lo, iv_hi), *tm_range(dr_tm, rho1))

    return TubeBounds(t_lo=t_lo, t_hi=t_hi, c_lo=c_lo, c_hi=c_hi, r_lo=r_lo, r_hi=r_hi,
                      dc_lo=dc_lo, dc_hi=dc_hi, dr_lo=dr_lo, dr_hi=dr_hi,
                      dc_model=(dc_tm[0], dc_tm[1] * rho, dc_tm[2]))


# --------------------------------------------------------------------------------------------
# the bisection prover
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ProofResult:
    """Outcome of one continuous-time check over ``[0, t_final]``.

    ``proven`` is a sound worst case over the whole horizon (an upper bound for ``speed`` and
    ``radius_rate``, a lower bound of r for ``radius_min``); ``margin`` is positive when it
    meets ``required``. ``observed`` is the worst value met at evaluated points (a point value,
    so ``observed`` and ``proven`` bracket the true worst case). ``status`` is ``"proven"``,
    ``"counterexample"`` or ``"inconclusive"`` (cell budget spent). The final partition is in
    ``cell_lo``, ``cell_hi`` (sorted) with each cell's bound in ``cell_bound``.
    """

    check: str
    passed: bool
    status: str
    required: float
    proven: float
    margin: float
    observed: float
    worst_cell: tuple[float, float]
    counterexample_t: float | None
    cells: int
    cell_lo: np.ndarray = field(repr=False)
    cell_hi: np.ndarray = field(repr=False)
    cell_bound: np.ndarray = field(repr=False)


def _cell_values(check: str, b: TubeBounds, groups: int = 1) -> np.ndarray:
    """(K,) worst bound of the checked quantity per cell."""
    if check == "speed":
        return b.speed_upper(groups)
    if check == "radius_rate":
        return b.radius_rate_upper()
    return b.r_lo


def _point_values(check: str, p: NetParams, t: np.ndarray, groups: int = 1) -> np.ndarray:
    """(N,) checked quantity at points (exact float64 network)."""
    _, r, dc, dr = evaluate(p, t)
    if check == "speed":
        return np.max(np.linalg.norm(dc.reshape(dc.shape[0], groups, -1), axis=2), axis=1)
    if check == "radius_rate":
        return np.abs(dr)
    return r


def prove(net: Network, check: str, limit: float, t_final: float, *,
          max_cells: int = 200_000, tol: float = 0.0, initial_cells: int = 64,
          groups: int = 1) -> ProofResult:
    """Prove a bound on ``[0, t_final]`` by interval bisection, or find a counterexample.

    ``check`` is ``"speed"`` (``||dc/dt||_2 <= limit``), ``"radius_rate"`` (``|dr/dt| <= limit``)
    or ``"radius_min"`` (``r >= limit``). Cells start as a uniform partition of
    ``initial_cells`` cells; a cell whose bound is inconclusive is evaluated at its ends and
    midpoint (a point violating the limit by more than ``tol`` is a counterexample) and else
    bisected, until every cell is proven or the partition would exceed ``max_cells`` cells.
    ``tol`` is an absolute slack on the limit (a cell within ``tol`` of it counts as proven),
    for round-off; ``passed`` is ``margin >= -tol``.
    """
    if check not in CHECKS:
        raise ValueError(f"unknown check {check!r}; expected one of {CHECKS}")
    limit, t_final, tol = float(limit), float(t_final), float(tol)
    if not math.isfinite(limit):
        raise ValueError(f"limit must be finite, got {limit}")
    if not (math.isfinite(t_final) and t_final > 0.0):
        raise ValueError(f"t_final must be positive and finite, got {t_final}")
    if not (math.isfinite(tol) and tol >= 0.0):
        raise ValueError(f"tol must be >= 0, got {tol}")
    if int(initial_cells) < 1 or int(max_cells) < int(initial_cells):
        raise ValueError(f"need 1 <= initial_cells <= max_cells, got {initial_cells}, {max_cells}")
    p = net_params(net)
    lower = check == "radius_min"  # r must stay above the limit; others stay below
    sign = -1.0 if lower else 1.0  # work with "value * sign <= limit * sign"
    bar = sign * limit + tol
    min_width = 64.0 * EPS * t_final

    edges = np.linspace(0.0, t_final, int(initial_cells) + 1)
    active_lo, active_hi = edges[:-1], edges[1:]
    done_lo: list[np.ndarray] = []
    done_hi: list[np.ndarray] = []
    done_val: list[np.ndarray] = []
    n_done = 0
    observed = -math.inf
    status = "proven"
    cex: float | None = None

    while active_lo.size:
        vals = sign * _cell_values(check, network_bounds(p, active_lo, active_hi), groups)
        vals = np.where(np.isnan(vals), math.inf, vals)
        ok = vals <= bar
        done_lo.append(active_lo[ok])
        done_hi.append(active_hi[ok])
        done_val.append(vals[ok])
        n_done += int(ok.sum())
        lo, hi, val = active_lo[~ok], active_hi[~ok], vals[~ok]
        if not lo.size:
            break
        mid = 0.5 * (lo + hi)
        pts = np.concatenate([lo, mid, hi])
        pv = sign * _point_values(check, p, pts, groups)
        observed = max(observed, float(np.max(pv)))
        bad = ~(pv <= bar)  # NaN-safe: a non-finite point value is a counterexample
        if np.any(bad):
            cex = float(pts[int(np.argmax(np.where(bad, pv, -math.inf)))])
            status = "counterexample"
        elif n_done + 2 * lo.size > max_cells or np.any(hi - lo <= min_width):
            status = "inconclusive"
        if status != "proven":
            done_lo.append(lo)
            done_hi.append(hi)
            done_val.append(val)
            break
        active_lo = np.concatenate([lo, mid])
        active_hi = np.concatenate([mid, hi])

    cl, ch, cv = np.concatenate(done_lo), np.concatenate(done_hi), np.concatenate(done_val)
    order = np.argsort(cl, kind="stable")
    cl, ch, cv = cl[order], ch[order], cv[order]
    worst = int(np.argmax(cv))
    proven = sign * float(cv[worst])
    if observed == -math.inf:  # every cell proven at once: sample the cell ends for reference
        observed = float(np.max(sign * _point_values(check, p, np.append(cl, t_final), groups)))
    margin = (proven - limit) if lower else (limit - proven)
    if not math.isfinite(proven) or math.isnan(margin):  # NaN never proves anything
        status = "counterexample" if status == "proven" else status
        margin = -math.inf
    return ProofResult(check=check, passed=status == "proven", status=status, required=limit,
                       proven=proven, margin=margin, observed=sign * observed,
                       worst_cell=(float(cl[worst]), float(ch[worst])), counterexample_t=cex,
                       cells=int(cl.size), cell_lo=cl, cell_hi=ch, cell_bound=sign * cv)
