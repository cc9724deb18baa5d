"""The two-stage law as C (double), formula for formula the Python controllers'.

Point-mass cases: :class:`pinstt.control.controller.TwoStageController` (both Stage I laws,
per-agent blocks, the agent radius mode, the funnel, Psi and the input bound). The arm:
:class:`pinstt.systems.arm_control.ArmTubeController`'s task-space Stage I (a 2-D or 3-D task
space, any number of joints), the damped pseudo-inverse with the posture term and the
joint-speed cap, and Stage II per joint, with the end-effector Jacobian an input. Every setting
is a constant of the generated code.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from pinstt.ccode.literals import c_array, c_double
from pinstt.certify.psi import Psi
from pinstt.control.controller import TwoStageController
from pinstt.errors import ArtifactError, ConfigError

#: Psi kinds the generator writes (those of :mod:`pinstt.certify.psi`)
PSI_KINDS = ("tanh_cubic", "tanh", "saturated_linear")


#: the C signature of ``pinstt_law`` (the law alone, from tube values), for the definition and
#: the header (which adds the ``;``): point-mass cases, then the arm
POINT_MASS_LAW_SIGNATURE = (
    "int pinstt_law(double t, const double c[PINSTT_M], double r, const double dc[PINSTT_M], "
    "double dr,",
    "               const double x[PINSTT_M], const double v[PINSTT_M], double u[PINSTT_P],",
    "               double v_ref[PINSTT_M], double e_v[PINSTT_P], double gamma[PINSTT_P])")
ARM_LAW_SIGNATURE = (
    "int pinstt_law(double t, const double c[PINSTT_M], double r, const double dc[PINSTT_M], "
    "double dr,",
    "               const double x[PINSTT_M], const double q[PINSTT_P], const double dq[PINSTT_P],",
    "               const double jac[PINSTT_M * PINSTT_P], double tau[PINSTT_P], "
    "double v_ref[PINSTT_M],",
    "               double qdot_ref[PINSTT_P], double e_v[PINSTT_P], double gamma[PINSTT_P])")


def psi_source(psi: Psi) -> str:
    """``static inline double pinstt_psi(double e)``: the case's Psi as Python computes it."""
    k = c_double(psi.gain)
    if psi.kind == "tanh_cubic":
        body = f"return pinstt_m_tanh({k} * e * e * e);"
    elif psi.kind == "tanh":
        body = f"return pinstt_m_tanh({k} * e);"
    elif psi.kind == "saturated_linear":
        body = f"const double y = {k} * e;\n    return y > 1.0 ? 1.0 : (y < -1.0 ? -1.0 : y);"
    else:
        raise ConfigError(f"controller.psi.kind: the C controller supports {', '.join(PSI_KINDS)}"
                          f", not {psi.kind!r}")
    return (f"/* Psi: {psi.kind}, gain {psi.gain!r} */\n"
            f"static inline double pinstt_psi(double e)\n{{\n    {body}\n}}\n")


def _funnel_lines(p_v: np.ndarray, q_v: np.ndarray, mu_v: np.ndarray, n: int) -> list[str]:
    """C lines filling gamma[i] = (p_v - q_v) exp(-mu_v t) + q_v (one exp when mu_v is one)."""
    spread = p_v - q_v
    lines = [f"    static const double spread[{n}] = {c_array(spread, 'double')};",
             f"    static const double floor_v[{n}] = {c_array(q_v, 'double')};"]
    if np.all(mu_v == mu_v[0]):
        lines += [f"    const double decay = pinstt_m_exp({c_double(-mu_v[0])} * t);",
                  f"    for (i = 0; i < {n}; ++i) gamma[i] = spread[i] * decay + floor_v[i];"]
    else:
        lines += [f"    static const double neg_mu[{n}] = {c_array(-mu_v, 'double')};",
                  f"    for (i = 0; i < {n}; ++i) "
                  "gamma[i] = spread[i] * pinstt_m_exp(neg_mu[i] * t) + floor_v[i];"]
    return lines


def point_mass_law(ctl: TwoStageController) -> str:
    """C of ``pinstt_law``: u, v_r, e_v, gamma from t, the tube values and x, v."""
    m = ctl.funnel.dim
    k = ctl.groups
    block = m // k
    lines = [psi_source(ctl.psi),
             f"/* the two-stage law: Stage I {ctl.law}, {k} agent(s) of {block} axes */",
             f"static const double pinstt_taubar[{m}] = {c_array(ctl.taubar, 'double')};",
             *POINT_MASS_LAW_SIGNATURE,
             "{",
             "    int i, a;",
             "    (void)dc; (void)dr;  /* the paper's Stage I reads neither */" if ctl.law == "paper"
             else "    (void)0;"]
    lines += _funnel_lines(ctl.funnel.p_v, ctl.funnel.q_v, ctl.funnel.mu_v, m)
    lines += [f"    for (a = 0; a < {k}; ++a) {{",
              f"        const int lo = a * {block};"]
    joint_inner = k > 1 and ctl.agent_radius == "joint_inner"  # each agent reads r / sqrt(K)
    if ctl.law == "feedforward":
        scale = f" / {c_double(math.sqrt(k))}" if joint_inner else ""
        lines += ["        double ss = 0.0, beta, g;",
                  f"        for (i = lo; i < lo + {block}; ++i) ss = ss + gamma[i] * gamma[i];",
                  f"        beta = {c_double(ctl.kappa)} * sqrt(ss);",
                  f"        g = (dr{scale} - beta) / (r{scale});",
                  f"        for (i = lo; i < lo + {block}; ++i) "
                  "v_ref[i] = dc[i] + (x[i] - c[i]) * g;"]
    else:
        radius = f"(r / {c_double(math.sqrt(k))})" if joint_inner else "r"
        lines += ["        double ss = 0.0, dist, scale;",
                  f"        for (i = lo; i < lo + {block}; ++i) "
                  "ss = ss + (x[i] - c[i]) * (x[i] - c[i]);",
                  "        dist = sqrt(ss);",
                  f"        scale = dist > 0.0 ? pinstt_psi(dist / {radius}) * "
                  f"{c_double(ctl.vbar)} / dist : 0.0;",
                  f"        for (i = lo; i < lo + {block}; ++i) "
                  "v_ref[i] = -(x[i] - c[i]) * scale;"]
    lines += ["    }",
              f"    for (i = 0; i < {m}; ++i) {{",
              "        e_v[i] = v[i] - v_ref[i];",
              "        u[i] = -pinstt_psi(e_v[i] / gamma[i]) * pinstt_taubar[i];",
              "    }",
              "    return pinstt_status(t);",
              "}"]
    return "\n".join(lines) + "\n"


#: task-space dimensions whose J J^T + lambda^2 I inverse the generator writes in closed form
ARM_TASK_DIMS = (2, 3)


def _inverse_lines(m: int) -> list[str]:
    """C lines setting inv (the adjugate) and det of the symmetric m x m matrix a."""
    if m == 2:
        return ["    inv[0][0] = a[1][1];",
                "    inv[0][1] = -a[0][1];",
                "    inv[1][0] = -a[1][0];",
                "    inv[1][1] = a[0][0];",
                "    det = a[0][0] * inv[0][0] + a[0][1] * inv[1][0];"]
    return ["    inv[0][0] = a[1][1] * a[2][2] - a[1][2] * a[2][1];",
            "    inv[0][1] = a[0][2] * a[2][1] - a[0][1] * a[2][2];",
            "    inv[0][2] = a[0][1] * a[1][2] - a[0][2] * a[1][1];",
            "    inv[1][0] = a[1][2] * a[2][0] - a[1][0] * a[2][2];",
            "    inv[1][1] = a[0][0] * a[2][2] - a[0][2] * a[2][0];",
            "    inv[1][2] = a[0][2] * a[1][0] - a[0][0] * a[1][2];",
            "    inv[2][0] = a[1][0] * a[2][1] - a[1][1] * a[2][0];",
            "    inv[2][1] = a[0][1] * a[2][0] - a[0][0] * a[2][1];",
            "    inv[2][2] = a[0][0] * a[1][1] - a[0][1] * a[1][0];",
            "    det = a[0][0] * inv[0][0] + a[0][1] * inv[1][0] + a[0][2] * inv[2][0];"]


def arm_law(ctl: Any, m: int) -> str:
    """C of ``pinstt_law`` for the arm: tau, v_r, qdot_r, e_v, gamma from t, the tube values,
    the end-effector position x (m, the task dimension: 2 or 3), joints q, dq (n) and the
    Jacobian (m x n, row-major)."""
    if m not in ARM_TASK_DIMS:
        raise ArtifactError(f"the C controller covers arms with a 2-D or 3-D task space; this "
                            f"tube's is {m}-D (run the Python controller: --controller python)")
    n = ctl.taubar.shape[0]
    lam2 = ctl.dls_damping * ctl.dls_damping
    lines = [psi_source(ctl.psi),
             "/* the arm's law: Stage I in task space (the paper's), J^+ with the posture term "
             "and the joint-speed cap, Stage II per joint */",
             f"static const double pinstt_taubar[{n}] = {c_array(ctl.taubar, 'double')};",
             f"static const double pinstt_cap[{n}] = {c_array(ctl.qdot_r_cap, 'double')};",
             f"static const double pinstt_q_rest[{n}] = {c_array(ctl.q_rest, 'double')};",
             *ARM_LAW_SIGNATURE,
             "{",
             "    int i, j;",
             "    double ss = 0.0, dist, scale, peak = 0.0;",
             f"    double a[{m}][{m}], inv[{m}][{m}], det, task[{m}], y[{m}], pull[PINSTT_P];",
             "    (void)dc; (void)dr; (void)pull;"]
    lines += _funnel_lines(ctl.funnel.p_v, ctl.funnel.q_v, ctl.funnel.mu_v, n)
    lines += [
        f"    for (i = 0; i < {m}; ++i) ss = ss + (x[i] - c[i]) * (x[i] - c[i]);",
        "    dist = sqrt(ss);",
        f"    scale = dist > 0.0 ? pinstt_psi(dist / r) * {c_double(ctl.vbar)} / dist : 0.0;",
        f"    for (i = 0; i < {m}; ++i) v_ref[i] = -(x[i] - c[i]) * scale;",
        f"    /* J J^T + lambda^2 I and its inverse (symmetric {m} x {m}, "
        f"{'by cofactors' if m == 3 else 'in closed form'}) */",
        f"    for (i = 0; i < {m}; ++i) {{",
        "        int k;",
        f"        for (k = 0; k < {m}; ++k) {{",
        "            double s = 0.0;",
        f"            for (j = 0; j < {n}; ++j) s = s + jac[i * {n} + j] * jac[k * {n} + j];",
        f"            a[i][k] = i == k ? s + {c_double(lam2)} : s;",
        "        }",
        "    }",
        *_inverse_lines(m),
    ]
    if ctl.nullspace_gain > 0.0:
        ns = c_double(ctl.nullspace_speed)
        lines += [
            "    /* J^+ v_r + (I - J^+ J) pull = pull + J^+ (v_r - J pull) */",
            f"    for (j = 0; j < {n}; ++j) {{",
            f"        const double p = {c_double(ctl.nullspace_gain)} * (pinstt_q_rest[j] - q[j]);",
            f"        pull[j] = p > {ns} ? {ns} : (p < -{ns} ? -{ns} : p);",
            "    }",
            f"    for (i = 0; i < {m}; ++i) {{",
            "        double s = 0.0;",
            f"        for (j = 0; j < {n}; ++j) s = s + jac[i * {n} + j] * pull[j];",
            "        task[i] = v_ref[i] - s;",
            "    }"]
    else:
        lines += [f"    for (i = 0; i < {m}; ++i) task[i] = v_ref[i];"]
    lines += [
        f"    for (i = 0; i < {m}; ++i) y[i] = ("
        + " + ".join(f"inv[i][{k}] * task[{k}]" for k in range(m)) + ") / det;",
        f"    for (j = 0; j < {n}; ++j) {{",
        f"        double s = {'pull[j]' if ctl.nullspace_gain > 0.0 else '0.0'};",
        f"        for (i = 0; i < {m}; ++i) s = s + jac[i * {n} + j] * y[i];",
        "        qdot_ref[j] = s;",
        "        s = (s < 0.0 ? -s : s) / pinstt_cap[j];",
        "        peak = s > peak ? s : peak;",
        "    }",
        "    peak = peak > 1.0 ? peak : 1.0;",
        f"    for (j = 0; j < {n}; ++j) {{",
        "        qdot_ref[j] = qdot_ref[j] / peak;",
        "        e_v[j] = dq[j] - qdot_ref[j];",
        "        tau[j] = -pinstt_psi(e_v[j] / gamma[j]) * pinstt_taubar[j];",
        "    }",
        "    return pinstt_status(t);",
        "}"]
    return "\n".join(lines) + "\n"
