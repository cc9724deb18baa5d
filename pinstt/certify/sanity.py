"""Structural checks of a tube network against its spec, run before any proof.

A proof about the wrong network is worthless: a 1-D tube for a 2-D spec was once certified
because numpy broadcast its centre onto the diagonal, and NaN weights make every comparison
false. So the verifier first refuses a network whose output dimension, horizon, depth or width
do not fit the spec, or whose weights, buffers or scalars are not finite.
"""

from __future__ import annotations

import math

import numpy as np

from pinstt.certify.bounds import NetParams, net_params
from pinstt.certify.params import ACTIVATIONS, Network
from pinstt.errors import ArtifactError
from pinstt.stl import ir


#: Largest hidden depth and width accepted (far above any trained tube; keeps proofs bounded).
MAX_DEPTH = 32
MAX_WIDTH = 4096


def check_network(net: Network, spec: ir.Spec | None, where: str = "tube") -> NetParams:
    """Refuse ``net`` unless it is a finite MLP tube of ``spec``'s dimension and horizon (of
    its own, consistent across layers, without a spec)."""
    activation = getattr(net, "activation", None)
    if activation is not None and activation not in ACTIVATIONS:
        raise ArtifactError(f"{where}: unknown activation {activation!r}; expected one of "
                            f"{', '.join(ACTIVATIONS)}")
    try:
        p = net_params(net)
    except TypeError:
        raise ArtifactError(f"{where}: not a tube network ({type(net).__name__})") from None
    n = spec.layout.dim if spec is not None else p.dim
    if p.dim != n and spec is not None:
        raise ArtifactError(f"{where}: the tube has a {p.dim}-dimensional centre but the spec's "
                            f"signal has {n} components ({', '.join(spec.layout.names())}); "
                            "train a tube for this spec")
    if not (math.isfinite(p.t_final) and p.t_final > 0):
        raise ArtifactError(f"{where}: horizon t_final={p.t_final} must be positive and finite")
    if spec is not None and not math.isclose(p.t_final, spec.horizon, rel_tol=1e-12,
                                             abs_tol=0.0):
        raise ArtifactError(f"{where}: the tube was built for horizon {p.t_final:g} s, the spec "
                            f"has horizon {spec.horizon:g} s; train a tube for this spec")
    depth = len(p.hidden)
    if depth > MAX_DEPTH:
        raise ArtifactError(f"{where}: depth {depth} exceeds the limit {MAX_DEPTH}")
    width = p.head_w.shape[1]
    if not 1 <= width <= MAX_WIDTH:
        raise ArtifactError(f"{where}: width {width} outside 1..{MAX_WIDTH}")
    expected_in = 1
    for i, (w, b) in enumerate(p.hidden):
        if w.ndim != 2 or w.shape[1] != expected_in or b.shape != (w.shape[0],):
            raise ArtifactError(f"{where}: hidden layer {i} has weight {w.shape} and bias "
                                f"{b.shape}; expected ({width}, {expected_in}) and ({width},)")
        expected_in = w.shape[0]
    if p.head_w.shape != (n + 1, expected_in) or p.head_b.shape != (n + 1,):
        raise ArtifactError(f"{where}: head has weight {p.head_w.shape} and bias "
                            f"{p.head_b.shape}; expected ({n + 1}, {expected_in}) and ({n + 1},)")
    if p.c_offset.shape != (n,) or p.c_scale.shape != (n,):
        raise ArtifactError(f"{where}: c_offset {p.c_offset.shape} / c_scale {p.c_scale.shape} "
                            f"must have {n} components")
    arrays = {f"hidden layer {i} {k}": a for i, (w, b) in enumerate(p.hidden)
              for k, a in (("weight", w), ("bias", b))}
    arrays.update({"head weight": p.head_w, "head bias": p.head_b, "c_offset": p.c_offset,
                   "c_scale": p.c_scale, "r_floor": np.array(p.r_floor),
                   "r_scale": np.array(p.r_scale)})
    for name, a in arrays.items():
        bad = ~np.isfinite(a)
        if np.any(bad):
            raise ArtifactError(f"{where}: {name} has {int(bad.sum())} non-finite value(s) "
                                f"(first: {a[bad].flat[0]}); every weight must be finite")
    check_signs(p, where)
    return p


def check_signs(p: NetParams, where: str = "tube") -> None:
    """Refuse the sign assumptions the bounds and the tracking proof read off the head: the
    radius r = r_floor + r_scale softplus(o_r) is positive and grows with o_r only when
    r_scale > 0 and r_floor >= 0 (a negative scale turns the radius lower bound into an upper
    one; the tracking proof divides by r)."""
    if not p.r_scale > 0:
        raise ArtifactError(f"{where}: r_scale = {p.r_scale!r} must be > 0 (the radius head "
                            "r = r_floor + r_scale * softplus(o) is assumed increasing and "
                            "positive); retrain the tube with 'pinstt train'")
    if not p.r_floor >= 0:
        raise ArtifactError(f"{where}: r_floor = {p.r_floor!r} must be >= 0 (the radius "
                            "r = r_floor + r_scale * softplus(o) must be positive); retrain the "
                            "tube with 'pinstt train'")
