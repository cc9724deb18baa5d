"""The Franka's tracking part of the certificate (docs/franka.md, "What the certificate proves
for the arm"): its joint region (the FR3 joint box) and the sound enclosures of
:mod:`franka_bounds` there; the checks themselves are :mod:`arm_proof`'s.

Model class (``system:`` keys): the nominal Panda model (armature ``system.armature``), an
unmodelled point payload of mass in ``system.payload_mass`` ([lo, hi] or hi, default 0) at
``system.payload_offset`` in the flange frame, an end-effector force with |f_a| <= wbar per
axis (``system.disturbance_bound``, N), unmodelled viscous joint damping up to
``system.damping`` (N m s/rad), the robot's gravity compensation on the nominal model, the
control step ``simulation.dt`` with a zero-order hold.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pinstt.certify.checks import CheckResult
from pinstt.systems.arm_proof import PART, ArmRegion, arm_checks, force_bound, payload_range

N_JOINTS = 7
#: the joint box's split for the certificate (joint 1 is not split: nothing depends on q1)
CERT_SPLITS = (1, 2, 2, 2, 2, 2, 2)
MODEL_CLASS_KEYS = ("payload_mass", "payload_offset", "damping")


def _force_torque_bound(jm: np.ndarray, jr: np.ndarray, fbar: float) -> np.ndarray:
    """Per cell and joint (N, 7): sup |(J^T f)_i| for |f_a| <= fbar per world axis, with J in the
    frame turned by q1 about z: the horizontal part of f is any vector of norm <= sqrt(2) fbar
    there, the vertical one is unchanged."""
    mag = np.abs(jm) + jr                                   # (N, 3, 7) upper bounds of |J_ai|
    horiz = np.sqrt(mag[:, 0] ** 2 + mag[:, 1] ** 2)
    return (horiz * math.sqrt(2.0) * fbar + mag[:, 2] * fbar) * (1 + 1e-12)


def _distance_bounds(arm: Any) -> np.ndarray:
    """D_j >= ||p_ee - o_j|| for every q (triangle inequality over the link offsets), (7,)."""
    lengths = [float(np.linalg.norm(link.translation)) for link in arm.links]
    tcp = float(np.linalg.norm(arm.tcp))
    return np.array([sum(lengths[j + 1:]) + tcp for j in range(len(lengths))]) * (1 + 1e-12)


def arm_tracking(case: Any, params: Any, x0: np.ndarray, c0: np.ndarray, r0: float,
                 f32_errors: tuple[float, float], splits: Any = CERT_SPLITS
                 ) -> tuple[list[CheckResult], dict[str, Any]]:
    """The arm's tracking checks and summary, for the tube ``params`` of ``case``."""
    from pinstt.systems import franka
    from pinstt.systems import franka_bounds as fb

    system, where = case.system, case.path
    m_lo, m_hi = payload_range(system, where)
    offset = np.asarray(system.get("payload_offset", [0.0, 0.0, 0.05]), dtype=float).reshape(3)
    damping = float(system.get("damping", 0.0))
    fbar = force_bound(system)
    plant_cfg = {k: v for k, v in system.items() if k not in MODEL_CLASS_KEYS}
    plant = franka.from_config(plant_cfg, {})
    ctl = plant.make_controller(case.controller)
    arm = fb.arm_model(plant.nominal, payload_mass=(m_lo, m_hi), payload_offset=offset)
    lo, hi = fb.cells(plant.kin.q_lower, plant.kin.q_upper, splits)

    def region_of(qd_bar: np.ndarray, _curvature: Any) -> ArmRegion:
        """The FR3 joint box, split in cells; nothing proves q stays in it."""
        enc = fb.enclose(arm, lo, hi, qd_bar)
        col = _distance_bounds(arm)
        force = np.minimum(_force_torque_bound(*enc.jac, fbar),
                           col[None, :] * math.sqrt(3) * fbar * (1 + 1e-12))
        box = CheckResult(
            "joint_box", "q(t) stays inside the joint box over which M, C, g and J are bounded "
                         "(the FR3 joint limits)", False, 0.0, -math.inf, -math.inf, {},
            {"reason": "not proven: the controller has no joint-limit term and nothing bounds "
                       "the nullspace drift over the horizon; every bound below holds only "
                       "inside the box",
             "q_lower": plant.kin.q_lower.tolist(), "q_upper": plant.kin.q_upper.tolist()}, PART)
        summary = {"lower": plant.kin.q_lower.tolist(), "upper": plant.kin.q_upper.tolist(),
                   "splits": list(np.broadcast_to(np.asarray(splits), (7,)).tolist()),
                   "cells": enc.cells}
        return ArmRegion(enc, force, col, box, summary, lambda q: _mass_at(plant, q))

    model_class = {"payload_mass": [m_lo, m_hi], "payload_offset": offset.tolist(),
                   "disturbance_bound_N_per_axis": fbar, "damping": damping}
    return arm_checks(case, plant, ctl, params, c0, r0, f32_errors, region_of, damping=damping,
                      law="franka task-space (paper Stage I through J^+, Stage II per joint)",
                      model_class=model_class, tight=False)


def _mass_at(plant: Any, q: np.ndarray) -> np.ndarray:
    """Exact M (K, 7, 7) of the nominal model at postures q (K, 7) (pinocchio's CRBA)."""
    pin = plant.pin
    data = plant.nominal.createData()
    out = []
    for qk in q:
        m = pin.crba(plant.nominal, data, qk)
        out.append(np.triu(m) + np.triu(m, 1).T)
    return np.array(out)
