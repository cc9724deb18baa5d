"""The two-link arm's tracking part of the certificate (docs/two-link.md): its joint region,
read off the tube itself, and sound enclosures of M, M^-1, C(q, qdot) qdot, the payload's
gravity and J there; the checks are :mod:`arm_proof`'s.

The region: on each of the tube's time cells the tip stays within ``r + e32`` of the box of
centres ``[c_lo, c_hi]`` (curvature bounds of the network; e32 the float32 model's proven
error), so its distance from the base lies in ``[rho_lo, rho_hi]`` and its bearing in an
interval. While ``|l1 - l2| < rho < l1 + l2`` the elbow angle never reaches 0 or pi, so q2 stays
on the start posture's branch (0, pi) and q is that branch's inverse kinematics of the tip:
``q2 = acos((rho^2 - l1^2 - l2^2) / (2 l1 l2))``, ``q1 = bearing - atan2(l2 sin q2, l1 + l2 cos
q2)``. Until the tip first leaves the tube, q is in these cells; the checks make it never leave.

Model class (``system:`` keys): the nominal arm, an unmodelled payload at the tip of mass in
``system.payload_mass`` ([lo, hi] or hi, default 0), an end-effector force with |f_a| <= wbar
per axis (``system.disturbance_bound``, N), viscous joint damping up to ``system.damping``, the
robot's gravity compensation on the nominal model, the control step ``simulation.dt``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pinstt.intervals.affine import sin_cos, stack, symbol_range
from pinstt.intervals.matrix import eig_bounds, inverse_enclosure
from pinstt.systems import franka_bounds as fb
from pinstt.systems.arm_proof import PART, ArmRegion, arm_checks, force_bound, payload_range
from pinstt.systems.two_link import TwoLinkParams, from_config, mass_matrix
from pinstt.certify.checks import CheckResult

MODEL_CLASS_KEYS = ("payload_mass", "damping")
#: each time cell's joint box is split this many times per joint for the enclosures
SPLITS = 8
#: outward padding (rad) of the angles computed in floating point (acos, atan2: < 1e-15)
ANGLE_PAD = 1e-9


def tube_reach(c_lo: np.ndarray, c_hi: np.ndarray, radius: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(rho_lo, rho_hi, bearing_lo, bearing_hi) per time cell (N,): every point within
    ``radius`` (N,) of the box ``[c_lo, c_hi]`` (N, 2) is at distance in [rho_lo, rho_hi] from the
    origin and (when rho_lo > 0) at a bearing in [bearing_lo, bearing_hi] (unwrapped about the
    box's centre); where rho_lo <= 0 the bearing interval is [-pi, pi]."""
    near = np.linalg.norm(np.clip(0.0, c_lo, c_hi), axis=1)
    far = np.linalg.norm(np.maximum(np.abs(c_lo), np.abs(c_hi)), axis=1)
    rho_lo = (near - radius) * (1 - 1e-12) - 1e-300
    rho_hi = (far + radius) * (1 + 1e-12)
    mid = 0.5 * (c_lo + c_hi)
    centre = np.arctan2(mid[:, 1], mid[:, 0])
    corners = np.stack([np.stack([c_lo[:, 0], c_lo[:, 1]], 1), np.stack([c_lo[:, 0], c_hi[:, 1]], 1),
                        np.stack([c_hi[:, 0], c_lo[:, 1]], 1), np.stack([c_hi[:, 0], c_hi[:, 1]], 1)])
    ang = np.arctan2(corners[..., 1], corners[..., 0]) - centre[None]
    ang = (ang + np.pi) % (2 * np.pi) - np.pi + centre[None]            # unwrapped about centre
    spread = np.arcsin(np.clip(radius / np.maximum(near, 1e-300), 0.0, 1.0))
    ok = (rho_lo > 0) & (near > 0)
    b_lo = np.where(ok, ang.min(axis=0) - spread - ANGLE_PAD, -np.pi)
    b_hi = np.where(ok, ang.max(axis=0) + spread + ANGLE_PAD, np.pi)
    return rho_lo, rho_hi, b_lo, b_hi


def joint_cells(lengths: tuple[float, float], rho_lo: np.ndarray, rho_hi: np.ndarray,
                b_lo: np.ndarray, b_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q_lo, q_hi) (N, 2): the branch q2 in [0, pi] of the inverse kinematics of every tip at
    distance in [rho_lo, rho_hi] (clipped to the reach) and bearing in [b_lo, b_hi]."""
    l1, l2 = float(lengths[0]), float(lengths[1])

    def elbow(rho: np.ndarray) -> np.ndarray:
        cos2 = (rho * rho - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        return np.arccos(np.clip(cos2, -1.0, 1.0))

    def shoulder_offset(q2: np.ndarray) -> np.ndarray:
        return np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))

    q2_lo = np.maximum(elbow(rho_hi) - ANGLE_PAD, 0.0)        # q2 falls as rho grows
    q2_hi = np.minimum(elbow(rho_lo) + ANGLE_PAD, np.pi)
    ends = np.stack([shoulder_offset(q2_lo), shoulder_offset(q2_hi)])
    beta_lo, beta_hi = ends.min(axis=0), ends.max(axis=0)
    if l2 <= l1:  # d beta / d q2 = 0 where cos q2 = -l2 / l1
        crit = math.acos(-l2 / l1)
        inside = (q2_lo <= crit) & (crit <= q2_hi)
        val = shoulder_offset(np.array(crit))
        beta_lo = np.where(inside, np.minimum(beta_lo, val), beta_lo)
        beta_hi = np.where(inside, np.maximum(beta_hi, val), beta_hi)
    q1_lo = b_lo - beta_hi - ANGLE_PAD
    q1_hi = b_hi - beta_lo + ANGLE_PAD
    return np.stack([q1_lo, q2_lo], axis=1), np.stack([q1_hi, q2_hi], axis=1)


def split(q_lo: np.ndarray, q_hi: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Every (N, 2) box cut into k x k equal cells: (N k^2, 2) corners, box by box."""
    f = np.arange(k) / k
    g = np.arange(1, k + 1) / k
    w = q_hi - q_lo
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    i, j = i.ravel(), j.ravel()
    lo = np.stack([q_lo[:, None, 0] + w[:, None, 0] * f[i], q_lo[:, None, 1] + w[:, None, 1] * f[j]],
                  axis=-1)
    hi = np.stack([q_lo[:, None, 0] + w[:, None, 0] * g[i], q_lo[:, None, 1] + w[:, None, 1] * g[j]],
                  axis=-1)
    hi[:, i == k - 1, 0] = q_hi[:, None, 0]           # the outer edges exactly the box's
    hi[:, j == k - 1, 1] = q_hi[:, None, 1]
    return lo.reshape(-1, 2), hi.reshape(-1, 2)


def enclose(p: TwoLinkParams, q_lo: np.ndarray, q_hi: np.ndarray, qd_bar: np.ndarray,
            payload_mass: tuple[float, float]) -> fb.Enclosures:
    """Enclosures of the closed-form M, C qdot (|qdot_i| <= qd_bar_i), g, the payload's gravity
    and J (in the frame turned by q1) on the cells (N, 2), for every payload mass in the range
    (noise symbol 7)."""
    l1, l2 = p.lengths
    j1, s1, m2, s2, j2 = p.link_terms()
    pm = symbol_range(payload_mass[0], payload_mass[1], 7)
    wide = q_hi[:, 0] - q_lo[:, 0] > 6.0                     # sin_cos needs a half-width <= pi
    lo1 = np.where(wide, -3.0, q_lo[:, 0])
    hi1 = np.where(wide, 3.0, q_hi[:, 0])
    s1_, c1_ = sin_cos(lo1, hi1, 0)
    sn2, cs2 = sin_cos(q_lo[:, 1], q_hi[:, 1], 1)
    m2p, s2p, j2p = pm + m2, pm * l2 + s2, pm * (l2 * l2) + j2
    s2c = s2p * cs2
    m11 = s2c * (2 * l1) + m2p * (l1 * l1) + j2p + (j1 + p.armature[0])
    m12 = s2c * l1 + j2p
    m22 = j2p + p.armature[1]
    mass = stack([stack([m11, m12]), stack([m12, m22])], axis=-2)
    mm, mr = mass.c, mass.rad
    inv_m, inv_r, rho = inverse_enclosure(mm, mr)
    lam_lo, lam_hi = eig_bounds(mm, mr, min(p.armature))
    h = (s2p * sn2 * l1).mag
    coriolis = np.stack([h * (2 * qd_bar[0] * qd_bar[1] + qd_bar[1] ** 2), h * qd_bar[0] ** 2],
                        axis=1) * (1 + 1e-12)
    c12 = c1_ * cs2 - s1_ * sn2
    g0 = p.gravity
    g2 = c12 * (g0 * s2)
    grav = stack([c1_ * (g0 * (s1 + m2 * l1)) + g2, g2])
    pg2 = pm * c12 * (g0 * l2)
    pay = stack([pm * c1_ * (g0 * l1) + pg2, pg2])
    crude = payload_mass[1] * g0 * np.array([l1 + l2, l2]) * (1 + 1e-12)  # where q1 is unknown
    pay_c = np.where(wide[:, None], 0.0, pay.c)
    pay_r = np.where(wide[:, None], crude[None, :], pay.rad)
    jac = stack([stack([sn2 * -l2, sn2 * -l2]), stack([cs2 * l2 + l1, cs2 * l2])],
                   axis=-2)
    return fb.Enclosures(q_lo, q_hi, qd_bar, (mm, mr), (inv_m, inv_r), rho, (lam_lo, lam_hi),
                         (np.zeros_like(coriolis), coriolis), (grav.c, grav.rad),
                         (pay_c, pay_r), (jac.c, jac.rad), payload_mass)


def two_link_tracking(case: Any, params: Any, x0: np.ndarray, c0: np.ndarray, r0: float,
                      f32_errors: tuple[float, float]) -> tuple[list[CheckResult], dict[str, Any]]:
    """The two-link arm's tracking checks and summary, for the tube ``params`` of ``case``."""
    system = case.system
    m_lo, m_hi = payload_range(system, case.path)
    damping = float(system.get("damping", 0.0))
    fbar = force_bound(system)
    plant = from_config({k: v for k, v in system.items() if k not in MODEL_CLASS_KEYS}, {})
    ctl = plant.make_controller(case.controller)
    p = plant.nominal
    l1, l2 = p.lengths
    inner, outer = abs(l1 - l2), l1 + l2

    def region_of(qd_bar: np.ndarray, cb: Any) -> ArmRegion:
        """The joint cells the tube's time cells keep q in."""
        radius = cb.r_hi + f32_errors[0]
        rho_lo, rho_hi, b_lo, b_hi = tube_reach(cb.c_lo, cb.c_hi, radius)
        lo, hi = split(*joint_cells(p.lengths, rho_lo, rho_hi, b_lo, b_hi), SPLITS)
        enc = enclose(p, lo, hi, qd_bar, (m_lo, m_hi))
        reach_margin = np.minimum(rho_lo - inner, outer - rho_hi)        # per time cell
        k = int(np.argmin(reach_margin))
        branch = bool(0.0 < plant.q0[1] < math.pi)
        margin = float(reach_margin[k]) if branch else -math.inf
        box = CheckResult(
            "joint_box", "q(t) stays in the joint cells over which M, C, g and J are bounded: "
                         "while the tip is in the tube its distance from the base stays in "
                         "(|l1 - l2|, l1 + l2) on every time cell, so q2 keeps the start's branch "
                         "(0, pi) and q is that branch's inverse kinematics of the tip",
            bool(margin > 0), 0.0, margin, margin,
            {"t_lo": float(cb.t_lo[k]), "t_hi": float(cb.t_hi[k])},
            {"reach": [inner, outer], "tube_distance": [float(np.min(rho_lo)),
                                                         float(np.max(rho_hi))],
             "start_elbow": float(plant.q0[1]), "start_on_branch": branch}, PART)
        distances = np.array([min(float(np.max(rho_hi)), outer), l2]) * (1 + 1e-12)
        mag = np.abs(enc.jac[0]) + enc.jac[1]                  # (N, 2, 2) bounds of |J_ai|
        cols = np.minimum(np.sqrt(mag[:, 0] ** 2 + mag[:, 1] ** 2), distances[None, :])
        force = cols * math.sqrt(2.0) * fbar * (1 + 1e-12)     # ||f|| <= sqrt(2) fbar
        summary = {"argument": "inverse kinematics of the tube on the branch q2 in (0, pi)",
                   "lower": lo.min(axis=0).tolist(), "upper": hi.max(axis=0).tolist(),
                   "time_cells": int(rho_lo.shape[0]), "splits": [SPLITS, SPLITS],
                   "cells": enc.cells}
        return ArmRegion(enc, force, distances, box, summary, lambda q: mass_matrix(p, q))

    model_class = {"payload_mass": [m_lo, m_hi], "disturbance_bound_N_per_axis": fbar,
                   "damping": damping}
    return arm_checks(case, plant, ctl, params, c0, r0, f32_errors, region_of, damping=damping,
                      law="two-link task-space (paper Stage I through J^+, Stage II per joint)",
                      model_class=model_class)
