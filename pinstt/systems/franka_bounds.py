"""Sound enclosures of the arm's dynamics over a joint box: M(q), M(q)^-1, C(q, qdot) qdot, g(q),
the unmodelled payload's gravity and the end-effector Jacobian J(q) (docs/franka.md, "What the
certificate proves for the arm").

Everything is computed by interval arithmetic of the recursive Newton-Euler algorithm over the
kinematic tree of the pinocchio model (joint placements, inertias, armature): every joint of the
Panda is a revolute joint about its local z axis, so a link's pose relative to its parent is
``placement * Rz(q_i)``, and over a cell ``[q_lo, q_hi]`` the exact ranges of ``sin q_i`` and
``cos q_i`` enter. Intervals are stored as midpoint and radius (numpy arrays, vectorised over
cells); every operation pads the radius for the floating-point rounding of the midpoint and of
the radius (Rump's midpoint-radius bounds), so every enclosure contains the exact real value for
the model's (double) parameters.

The first joint turns about the world's vertical axis (checked), so M, C and g do not depend on
q1: the cells split joints 2..7 only. J depends on q1 only through a rotation about the vertical;
:attr:`Enclosures.jac` is J expressed in the frame turned by q1 (its norms, singular values and
the torque of a force box turned about z are those of the world-frame J).

Shapes: ``N`` cells; ``q_lo, q_hi: (N, 7)``; matrices ``(N, 7, 7)`` as (mid, rad) pairs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinstt.errors import ConfigError
from pinstt.intervals.affine import (  # noqa: F401 - the arm proofs use them as fb.*
    K_SYMBOLS, Aff, _pad, const_matvec, cross, matvec, sin_cos, stack, symbol_range)
from pinstt.intervals.matrix import (  # noqa: F401
    eig_bounds, inverse_enclosure, spectral_norm_bound)
from pinstt.intervals.roundoff import TINY as _TINY
from pinstt.intervals.roundoff import U64 as _U  # unit round-off of float64

N_JOINTS = 7
GRAVITY = 9.81             # m/s^2, pinocchio's default |g| (checked against the model)


@dataclass(frozen=True)
class Link:
    """One joint and the link it moves: placement in the parent frame, inertia about its origin."""

    rotation: np.ndarray      # (3, 3) placement rotation (parent <- joint frame at q = 0)
    translation: np.ndarray   # (3,)
    mass: Aff                 # ()
    first_moment: Aff         # (3,) h = m c
    inertia: Aff              # (3, 3) about the joint origin
    armature: float


def _link_inertia(mass: Aff, com: np.ndarray, inertia_c: np.ndarray,
                  com_err: float = 0.0) -> tuple[Aff, Aff]:
    """(h, I_o) = (m c, I_c + m (|c|^2 I - c c^T)) of a body; ``com_err`` bounds the error of
    each coordinate of ``com`` (0: exact)."""
    com = np.asarray(com, dtype=float)
    h = mass * com
    sq = float(com @ com)
    shift = sq * np.eye(3) - np.outer(com, com)
    shift_err = 8 * _U * (sq + np.abs(np.outer(com, com))) + _TINY
    if com_err:
        ca = np.abs(com) + com_err
        shift_err = shift_err + 6 * com_err * (ca.sum() + com_err) * np.ones((3, 3))
        h = Aff(h.c, h.g, h.e + mass.mag * com_err * (1 + 4 * _U))
    io = mass * shift + np.asarray(inertia_c, dtype=float)
    io = Aff(io.c, io.g, io.e + mass.mag * shift_err * (1 + 4 * _U))
    return h, io


@dataclass(frozen=True)
class ArmModel:
    """The chain read from a pinocchio model, as exact constants (plus the payload's mass as
    noise symbol 7: m = m_c + m_r eps_7)."""

    links: tuple[Link, ...]              # with the payload (what moves)
    nominal_links: tuple[Link, ...]      # without it (what the gravity compensation models)
    payload_links: tuple[Link, ...]      # zero inertia everywhere but the payload's
    tcp: np.ndarray                      # (3,) end-effector position in joint 7's frame
    payload_point: np.ndarray            # (3,) payload position in joint 7's frame
    payload_mass: tuple[float, float]
    gravity: float


def _const(x: Any) -> Aff:
    return Aff(np.asarray(x, dtype=float))


def arm_model(model: Any, ee_frame: str = "panda_hand_tcp", flange_frame: str = "panda_link8",
              payload_mass: tuple[float, float] = (0.0, 0.0),
              payload_offset: Any = (0.0, 0.0, 0.05)) -> ArmModel:
    """The serial chain of a 7-joint pinocchio model (RZ joints only), with an unmodelled point
    payload of mass in ``payload_mass`` at ``payload_offset`` in the flange frame."""
    if model.nv != N_JOINTS or model.njoints != N_JOINTS + 1:
        raise ConfigError("franka bounds: expected a 7-joint serial model")
    g = np.asarray(model.gravity.linear, dtype=float)
    if not (g[0] == 0.0 and g[1] == 0.0 and g[2] < 0.0):
        raise ConfigError("franka bounds: gravity must point along -z of the base")
    m_lo, m_hi = float(payload_mass[0]), float(payload_mass[1])
    if not (math.isfinite(m_hi) and 0.0 <= m_lo <= m_hi):
        raise ConfigError(f"system.payload_mass: need 0 <= lo <= hi, got {list(payload_mass)!r}")
    flange = model.frames[model.getFrameId(flange_frame)]
    tcp_frame = model.frames[model.getFrameId(ee_frame)]
    if flange.parentJoint != N_JOINTS or tcp_frame.parentJoint != N_JOINTS:
        raise ConfigError("franka bounds: the flange and end-effector must sit on joint 7")
    offset = np.asarray(payload_offset, dtype=float).reshape(3)
    point = np.asarray(flange.placement.act(offset), dtype=float)
    rot, trans = np.asarray(flange.placement.rotation), np.asarray(flange.placement.translation)
    point_err = 8 * _U * float(np.abs(rot).sum() * np.abs(offset).max() + np.abs(trans).max()) \
        + _TINY   # the rounding of flange.placement.act, per coordinate
    pm = symbol_range(m_lo, m_hi, 7)
    links, nominal, pay = [], [], []
    for i in range(1, N_JOINTS + 1):
        if model.parents[i] != i - 1 or model.joints[i].shortname() != "JointModelRZ":
            raise ConfigError("franka bounds: every joint must be a revolute z joint of a chain")
        place = model.jointPlacements[i]
        inert = model.inertias[i]
        ic = np.asarray(inert.inertia, dtype=float)
        if np.min(np.linalg.eigvalsh(ic)) < 0.0 or inert.mass < 0.0:
            raise ConfigError(f"franka bounds: link {i} has a non-physical inertia")
        mass = _const(float(inert.mass))
        h, io = _link_inertia(mass, np.asarray(inert.lever, dtype=float), ic)
        rot_i = np.asarray(place.rotation, dtype=float)
        trans_i = np.asarray(place.translation, dtype=float)
        arma = float(model.armature[i - 1])
        nominal.append(Link(rot_i, trans_i, mass, h, io, arma))
        if i == N_JOINTS and m_hi > 0.0:
            ph, pio = _link_inertia(pm, point, np.zeros((3, 3)), point_err)
            pay.append(Link(rot_i, trans_i, pm, ph, pio, 0.0))
            links.append(Link(rot_i, trans_i, mass + pm, h + ph, io + pio, arma))
        else:
            pay.append(Link(rot_i, trans_i, _const(0.0), _const(np.zeros(3)),
                            _const(np.zeros((3, 3))), 0.0))
            links.append(nominal[-1])
    if not np.array_equal(links[0].rotation, np.eye(3)):
        raise ConfigError("franka bounds: joint 1 must turn about the base's vertical axis")
    return ArmModel(tuple(links), tuple(nominal), tuple(pay),
                    np.asarray(tcp_frame.placement.translation, dtype=float), point,
                    (m_lo, m_hi), float(-g[2]))


# --- rotations of one joint: child <- parent is Rz(q)^T R_p^T, parent <- child is R_p Rz(q) ------

def _to_child(link: Link, c: Aff, s: Aff, v: Aff) -> Aff:
    u = const_matvec(link.rotation.T, v)
    ux, uy = u[..., 0], u[..., 1]
    return stack([c * ux + s * uy, c * uy - s * ux, u[..., 2]])


def _to_parent(link: Link, c: Aff, s: Aff, v: Aff) -> Aff:
    vx, vy = v[..., 0], v[..., 1]
    w = stack([c * vx - s * vy, s * vx + c * vy, v[..., 2]])
    return const_matvec(link.rotation, w)


def _z_times(w: Aff, qd: np.ndarray) -> Aff:
    """w x (z qd) = (w_y qd, -w_x qd, 0) for a constant qd."""
    zero = _const(np.zeros(w.c.shape[:-1]))
    return stack([w[..., 1] * qd, -(w[..., 0] * qd), zero])


def _add_z(v: Aff, a: np.ndarray) -> Aff:
    """v + z a for a constant a (broadcast to v[..., 2])."""
    return stack([v[..., 0], v[..., 1], v[..., 2] + a])


def rnea(arm: ArmModel, sc: list[tuple[Aff, Aff]], qd: np.ndarray | None,
         qdd: np.ndarray | None, gravity: bool,
         links: tuple[Link, ...] | None = None) -> Aff:
    """Affine RNEA: tau (N, B, 7) on the cells (sin, cos per joint, (N,) forms), for B given
    joint velocities and accelerations (``(B, 7)`` exact arrays; None: zero), gravity on or off.
    Armature enters as ``armature_i qdd_i``."""
    links = arm.links if links is None else links
    n = sc[0][0].c.shape[0]
    b = 1 if qd is None and qdd is None else (qd if qd is not None else qdd).shape[0]
    w = dw = _const(np.zeros((n, b, 3)))
    a = _const(np.broadcast_to(np.array([0.0, 0.0, arm.gravity if gravity else 0.0]),
                               (n, b, 3)))
    frames = []
    for i, link in enumerate(links):
        s, c = sc[i]
        s, c = s[:, None], c[:, None]
        p = link.translation
        a_o = a + cross(dw, p)                  # the parent's acceleration at this origin
        if qd is not None:
            a_o = a_o + cross(w, cross(w, p))
        a = _to_child(link, c, s, a_o)
        w_in = _to_child(link, c, s, w)
        dw = _to_child(link, c, s, dw)
        if qd is not None:
            dw = dw + _z_times(w_in, qd[None, :, i])
            w = _add_z(w_in, qd[None, :, i])
        else:
            w = w_in
        if qdd is not None:
            dw = _add_z(dw, qdd[None, :, i])
        frames.append((w, dw, a))
    tau: list[Aff] = [_const(0.0)] * N_JOINTS
    f_up = n_up = None
    for i in range(N_JOINTS - 1, -1, -1):
        link = links[i]
        s, c = sc[i]
        s, c = s[:, None], c[:, None]
        w, dw, a = frames[i]
        f = a * link.mass + cross(dw, link.first_moment)
        nn = matvec(link.inertia, dw) + cross(link.first_moment, a)
        if qd is not None:
            f = f + cross(w, cross(w, link.first_moment))
            nn = nn + cross(w, matvec(link.inertia, w))
        if f_up is not None:
            f, nn = f + f_up, nn + n_up
        ti = nn[..., 2]
        if qdd is not None and link.armature:
            ti = ti + qdd[None, :, i] * link.armature
        tau[i] = ti
        if i > 0:
            fp = _to_parent(link, c, s, f)
            n_up = _to_parent(link, c, s, nn) + cross(link.translation, fp)
            f_up = fp
    return stack(tau, axis=-1)


def jacobian(arm: ArmModel, sc: list[tuple[Aff, Aff]], point: np.ndarray | None = None) -> Aff:
    """Position Jacobian (N, 3, 7) of a point of link 7 (default the end-effector), expressed in
    the frame of joint 1 after its rotation (the world frame turned by q1 about z)."""
    n = sc[0][0].c.shape[0]
    pt = arm.tcp if point is None else np.asarray(point, dtype=float)
    d = _const(np.broadcast_to(pt, (n, 3)))      # from joint j's origin to the point, frame j
    cols: list[Aff] = [_const(0.0)] * N_JOINTS
    for j in range(N_JOINTS - 1, -1, -1):
        cols[j] = stack([-d[..., 1], d[..., 0], _const(np.zeros(n))])   # z x d in frame j
        if j > 0:
            s, c = sc[j]
            d = _to_parent(arm.links[j], c, s, d) + arm.links[j].translation
    out = []
    for j in range(N_JOINTS):          # column j from frame j into frame 1
        v = cols[j]
        for k in range(j, 0, -1):
            s, c = sc[k]
            v = _to_parent(arm.links[k], c, s, v)
        out.append(v)
    return stack(out, axis=-1)


# --- cells and the enclosures -------------------------------------------------------------------

def cells(lower: np.ndarray, upper: np.ndarray, splits: Any) -> tuple[np.ndarray, np.ndarray]:
    """(N, 7) lower and upper corners of a regular grid of the box; ``splits`` (7,) per joint."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    k = np.broadcast_to(np.asarray(splits, dtype=int), (N_JOINTS,))
    if np.any(k < 1) or np.any(upper < lower):
        raise ConfigError("franka bounds: splits must be >= 1 and the box non-empty")
    edges = [np.linspace(lower[i], upper[i], k[i] + 1) for i in range(N_JOINTS)]
    idx = np.stack(np.meshgrid(*[np.arange(x) for x in k], indexing="ij"), axis=-1).reshape(-1, 7)
    lo = np.stack([edges[i][idx[:, i]] for i in range(N_JOINTS)], axis=1)
    hi = np.stack([edges[i][idx[:, i] + 1] for i in range(N_JOINTS)], axis=1)
    lo[:, :], hi[:, :] = np.maximum(lo, lower), np.minimum(hi, upper)
    return lo, hi


@dataclass
class Enclosures:
    """Per-cell enclosures (mid, rad) over a split joint box, and how long they took."""

    q_lo: np.ndarray            # (N, 7) cells (joint 1 spans the whole range: nothing depends on it)
    q_hi: np.ndarray
    qd_bar: np.ndarray          # (7,) joint speed bound used for C qdot
    mass: tuple[np.ndarray, np.ndarray]          # M (N, 7, 7), symmetric, armature included
    mass_inv: tuple[np.ndarray, np.ndarray]      # M^-1 (N, 7, 7), inf where not enclosed
    inv_rho: np.ndarray                          # (N,)
    eig: tuple[np.ndarray, np.ndarray]           # lambda_min lower, lambda_max upper (N,)
    coriolis: tuple[np.ndarray, np.ndarray]      # C(q, qdot) qdot (N, 7) for |qdot_i| <= qd_bar_i
    gravity: tuple[np.ndarray, np.ndarray]       # g(q) of the nominal model (N, 7)
    payload_gravity: tuple[np.ndarray, np.ndarray]  # the payload's g (N, 7), unmodelled
    jac: tuple[np.ndarray, np.ndarray]           # EE position Jacobian (N, 3, 7) in frame 1
    payload_mass: tuple[float, float]
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def cells(self) -> int:
        return int(self.q_lo.shape[0])


def _pairs(n: int) -> list[tuple[int, int]]:
    return [(j, k) for j in range(n) for k in range(j + 1, n)]


def _qd_basis() -> np.ndarray:
    eye = np.eye(N_JOINTS)
    """Joint velocities of the RNEA batches that give C(q, qdot) qdot's quadratic form:
    e_j (7 rows), then e_j + e_k for j < k (21 rows)."""
    return np.vstack([eye, np.array([eye[j] + eye[k] for j, k in _pairs(N_JOINTS)])])


def enclose(arm: ArmModel, q_lo: np.ndarray, q_hi: np.ndarray, qd_bar: Any,
            chunk: int = 2048) -> Enclosures:
    """Every enclosure on the cells ``[q_lo, q_hi]`` (N, 7), joint speeds |qdot_i| <= qd_bar_i.

    Joint 1's range is ignored (M, C, g and J in frame 1 do not depend on q1): it is evaluated
    at q1 = 0.
    """
    start = time.perf_counter()
    q_lo, q_hi = np.atleast_2d(q_lo).astype(float), np.atleast_2d(q_hi).astype(float)
    qd_bar = np.broadcast_to(np.asarray(qd_bar, dtype=float), (N_JOINTS,)).copy()
    basis = _qd_basis()
    pairs = _pairs(N_JOINTS)
    parts: dict[str, list[np.ndarray]] = {}
    for k0 in range(0, q_lo.shape[0], chunk):
        lo, hi = q_lo[k0:k0 + chunk].copy(), q_hi[k0:k0 + chunk].copy()
        lo[:, 0] = hi[:, 0] = 0.0
        sc = [sin_cos(lo[:, i], hi[:, i], i) for i in range(N_JOINTS)]
        m = rnea(arm, sc, None, np.eye(N_JOINTS), gravity=False)   # (n, column j, row i)
        mm, mr = np.swapaxes(m.c, 1, 2), np.swapaxes(m.rad, 1, 2)
        # M is symmetric: intersect the enclosures of M_ij and M_ji
        lo_m = np.maximum(mm - mr, np.swapaxes(mm - mr, 1, 2))
        hi_m = np.minimum(mm + mr, np.swapaxes(mm + mr, 1, 2))
        mm = 0.5 * (lo_m + hi_m)
        mr = _pad(mm, np.maximum(hi_m - mm, mm - lo_m), 2)
        # C(q, u) u is a quadratic form in u: h(e_j) = Q_jj, h(e_j + e_k) - h(e_j) - h(e_k) = 2 Q_jk
        h = rnea(arm, sc, basis, None, gravity=False)                   # (n, 28, 7)
        bound = h[:, :N_JOINTS].mag * (qd_bar ** 2)[None, :, None]
        cq = bound.sum(axis=1)
        for p, (j, k) in enumerate(pairs):
            cross_jk = h[:, N_JOINTS + p] - h[:, j] - h[:, k]
            cq = cq + cross_jk.mag * (qd_bar[j] * qd_bar[k])
        cq = cq * (1 + 64 * _U) + _TINY
        g = rnea(arm, sc, None, None, gravity=True, links=arm.nominal_links)
        gp = rnea(arm, sc, None, None, gravity=True, links=arm.payload_links)
        jac = jacobian(arm, sc)
        for key, val in (("mm", mm), ("mr", mr), ("cr", cq), ("gm", g.c[:, 0]),
                         ("gr", g.rad[:, 0]), ("pm", gp.c[:, 0]), ("pr", gp.rad[:, 0]),
                         ("jm", jac.c), ("jr", jac.rad)):
            parts.setdefault(key, []).append(val)
    cat = {k: np.concatenate(v) for k, v in parts.items()}
    mm, mr = cat["mm"], cat["mr"]
    inv_m, inv_r, rho = inverse_enclosure(mm, mr)
    lam_lo, lam_hi = eig_bounds(mm, mr, min(link.armature for link in arm.links))
    return Enclosures(q_lo, q_hi, qd_bar, (mm, mr), (inv_m, inv_r), rho, (lam_lo, lam_hi),
                      (np.zeros_like(cat["cr"]), cat["cr"]), (cat["gm"], cat["gr"]),
                      (cat["pm"], cat["pr"]), (cat["jm"], cat["jr"]), arm.payload_mass,
                      time.perf_counter() - start)


def widths(enc: Enclosures) -> dict[str, float]:
    """Largest and median enclosure widths (2 rad) over the cells, for the report (M^-1: over
    the cells where it is enclosed)."""
    def w(r: np.ndarray) -> dict[str, float | None]:
        full = 2 * r.reshape(r.shape[0], -1).max(axis=1)
        full = full[np.isfinite(full)]  # cells where it is not enclosed do not count
        if full.size == 0:              # JSON has no NaN: null says "enclosed on no cell"
            return {"max": None, "median": None}
        return {"max": float(full.max()), "median": float(np.median(full))}

    return {"M": w(enc.mass[1]), "C_qdot": w(enc.coriolis[1]), "g": w(enc.gravity[1]),
            "payload_g": w(enc.payload_gravity[1]), "J": w(enc.jac[1]),
            "M_inv": w(np.where(np.isfinite(enc.mass_inv[1]), enc.mass_inv[1], np.inf))}
