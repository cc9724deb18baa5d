"""How far the compiled controller's input may be from the Python controller's on one state.

Both evaluate the certified network in float32 (the C code, onnxruntime for Python), each
within the proven float32 bound ``eps`` of it, so their tube values differ by at most
``delta = 2 eps`` (``||c_a - c_b|| + |r_a - r_b|``, and each rate component). The law is the
same formula in double in both, so the inputs differ only through the tube values:

* Stage II: ``|u_a,i - u_b,i| <= taubar_i S |v_r,a,i - v_r,b,i| / gamma_i`` with S the
  supremum of |Psi'| over the reals (mean value theorem);
* feedforward Stage I: ``|dv_r,i| <= delta + |g_a - g_b| |x_i - c_a,i| + |g_b| delta`` with
  ``g = (r' - beta) / r`` and ``|g_a - g_b| <= delta / r_a + |r'_b - beta| delta / (r_a r_b)``
  (r, r' and their error divided by sqrt(K) where each agent reads r / sqrt(K));
* the paper's Stage I ``v_r = -vbar F(d / rho)``, ``F(e) = Psi(|e|) e / |e|`` (Lipschitz
  ``L = max(S, sup Psi(e) / e)``): ``|dv_r| <= vbar L (delta / rho_a + |d_b| delta_rho /
  (rho_a rho_b))`` per agent;
* the arm: ``J^+`` maps dv_r to each joint with its row's 2-norm, and the joint-speed cap
  ``y / max(1, max_i |y_i| / cap_i)`` (a radial retraction) is 2-Lipschitz in the cap's norm.

A slack of ``SLACK taubar`` covers the two double-precision evaluations of the law (their
rounding is ~1e-15 relative; the C code's tanh and exp are within 1e-13, pinstt/ccode/mathlib).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pinstt.certify.psi import Psi, _bisect
from pinstt.control.controller import TwoStageController
from pinstt.control.loop import ControlOutput, Measurement, TubeSample

#: relative slack (times taubar) for the double-precision evaluation of the law
SLACK = 1e-9


def psi_global_constants(psi: Psi) -> tuple[float, float]:
    """(sup |Psi'|, sup Psi(e)/e) over all e > 0, rounded up (closed forms of psi.py's kinds)."""
    k, pad = psi.gain, 1.0 + 1e-9
    if psi.kind in ("tanh", "saturated_linear"):
        return k * pad, k * pad
    if psi.kind == "tanh_cubic":
        cbrt_k = k ** (1.0 / 3.0)
        y1 = _bisect(lambda y: y * math.tanh(y) - 1.0 / 3.0, 1e-12, 10.0)
        y2 = _bisect(lambda y: math.sinh(2.0 * y) - 6.0 * y, 1e-3, 10.0)
        slope = 3.0 * cbrt_k * y1 ** (2.0 / 3.0) / math.cosh(y1) ** 2
        ratio = cbrt_k * math.tanh(y2) / y2 ** (1.0 / 3.0)
        return slope * pad, ratio * pad
    raise ValueError(f"no global constants for Psi kind {psi.kind!r}")


def _paper_stage1(x: np.ndarray, c_a: np.ndarray, c_b: np.ndarray, rho_a: float, rho_b: float,
                  delta: float, delta_rho: float, vbar: float, lip: float,
                  groups: int) -> np.ndarray:
    """(R, m) bound of |v_r,a - v_r,b| per axis for the paper's Stage I (per-agent norm)."""
    rows, m = x.shape
    d_b = (x - c_b).reshape(rows, groups, m // groups)
    norm_b = np.linalg.norm(d_b, axis=2)
    per_agent = vbar * lip * (delta / rho_a + norm_b * delta_rho / (rho_a * rho_b))
    return np.repeat(per_agent, m // groups, axis=1)


def input_difference_bound(ctl: Any, tube: TubeSample, c_tube: tuple[np.ndarray, float,
                                                                      np.ndarray, float],
                           meas: Measurement, ref: ControlOutput, delta: float) -> np.ndarray:
    """(R, p) bound of |u_compiled - u_python| for the rollouts of ``meas``.

    ``tube`` holds the Python side's tube values, ``c_tube`` the compiled tube's (c, r, dc,
    dr), ``ref`` the Python controller's output (its funnel width), ``delta`` the proven bound
    of the difference of the two tubes.
    """
    slope, ratio = psi_global_constants(ctl.psi)
    lip = max(slope, ratio)
    gamma = np.asarray(ref.gamma, dtype=float)
    c_b, r_b, _, dr_b = c_tube
    c_a, r_a = np.asarray(tube.c, dtype=float), float(np.max(tube.r))
    x = np.asarray(meas.x, dtype=float)
    if isinstance(ctl, TwoStageController):
        k = ctl.groups
        # joint_inner: each agent reads r / sqrt(K) and dr / sqrt(K), and so their errors
        shrink = math.sqrt(k) if k > 1 and ctl.agent_radius == "joint_inner" else 1.0
        if ctl.law == "feedforward":
            beta = np.repeat(ctl.beta(gamma), ctl.funnel.dim // k)  # (m,)
            ra, rb, drb, dlr = r_a / shrink, r_b / shrink, dr_b / shrink, delta / shrink
            g_b = (drb - beta) / rb
            dg = dlr / ra + np.abs(drb - beta) * dlr / (ra * rb)
            dvr = delta + dg * np.abs(x - c_a) + np.abs(g_b) * delta
        else:
            dvr = _paper_stage1(x, c_a, c_b, r_a / shrink, r_b / shrink, delta,
                                delta / shrink, ctl.vbar, lip, k)
        return ctl.taubar * (slope * dvr / gamma + SLACK)
    from pinstt.systems.arm_control import damped_pinv

    dvr = _paper_stage1(x, c_a, c_b, r_a, r_b, delta, delta, ctl.vbar, lip, 1)[:, 0]  # (R,)
    jpinv = damped_pinv(np.asarray(meas.extra["jacobian"], dtype=float), ctl.dls_damping)
    dq_pre = np.linalg.norm(jpinv, axis=2) * dvr[:, None]  # (R, n joints)
    cap = ctl.qdot_r_cap
    dq = 2.0 * cap * np.max(dq_pre / cap, axis=1, keepdims=True)
    return ctl.taubar * (slope * dq / gamma + SLACK)
