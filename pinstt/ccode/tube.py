"""The tube network as C: float32, node for node the graph of :mod:`pinstt.certify.export`.

Every float32 operation of the ONNX graph is one float32 operation here, on the same float32
constants (each float64 weight rounded once, the centre's scale folded into the head, the first
layer's derivative ``gain W0`` rounded as one constant), so the proven bound of
:mod:`pinstt.certify.float32` covers this code: its MatMul bound holds for any summation order
(and for FMA), its Mul / Add / Sub count one rounding each (an FMA rounds once where two are
counted), and Tanh, Sigmoid, Exp and Log are the routines of :mod:`pinstt.ccode.mathlib`,
rounded once to float, within the accuracy the bound assumes.

Dot products run over ``LANES`` partial sums (so a compiler vectorises them without
reordering anything itself); the bound covers that order like any other.
"""

from __future__ import annotations

import numpy as np

from pinstt.ccode.literals import c_array, c_float
from pinstt.certify.params import NetParams

#: partial sums of each dot product
LANES = 8


def _dot_loop(n: int, weights: str, pairs: list[tuple[str, str]], indent: str) -> list[str]:
    """C lines summing ``acc[l] += src[j] * weights[j]`` over j < n in LANES partial sums, for
    every (src, acc) pair; the tail beyond the last whole group goes to lane 0."""
    lines = []
    whole = n - n % LANES
    if whole:
        lines += [f"{indent}for (j = 0; j < {whole}; j += {LANES}) {{",
                  f"{indent}    for (l = 0; l < {LANES}; ++l) {{"]
        lines += [f"{indent}        {acc}[l] = {acc}[l] + {src}[j + l] * {weights}[j + l];"
                  for src, acc in pairs]
        lines += [f"{indent}    }}", f"{indent}}}"]
    if n % LANES:
        lines += [f"{indent}for (j = {whole}; j < {n}; ++j) {{"]
        lines += [f"{indent}    {acc}[0] = {acc}[0] + {src}[j] * {weights}[j];"
                  for src, acc in pairs]
        lines += [f"{indent}}}"]
    return lines


def _lane_sum(acc: str) -> str:
    """The C expression adding the LANES partial sums pairwise."""
    terms = [f"{acc}[{i}]" for i in range(LANES)]
    while len(terms) > 1:
        terms = [f"({a} + {b})" for a, b in zip(terms[::2], terms[1::2])]
    return terms[0]


def _activation(kind: str, indent: str) -> list[str]:
    """C lines turning z[i], dz[i] into h[i], dh[i] exactly as the ONNX graph's nodes do."""
    if kind == "tanh":
        return [f"{indent}a = (float)pinstt_m_tanh((double)z[i]);",
                f"{indent}hh = a * a;",
                f"{indent}slope = one - hh;",
                f"{indent}h[i] = a;",
                f"{indent}dh[i] = slope * dz[i];"]
    return [f"{indent}sig = (float)pinstt_m_sigmoid((double)z[i]);",
            f"{indent}a = z[i] * sig;",
            f"{indent}oms = one - sig;",
            f"{indent}zoms = z[i] * oms;",
            f"{indent}inner = one + zoms;",
            f"{indent}slope = sig * inner;",
            f"{indent}h[i] = a;",
            f"{indent}dh[i] = slope * dz[i];"]


def tube_source(p: NetParams) -> str:
    """C definitions of the weights and of ``static void pinstt_tube32(float t, ...)``."""
    gain = 2.0 / p.t_final
    d = p.dim
    out: list[str] = [f"/* ---- the tube network: {len(p.hidden)} x {p.head_w.shape[1]} "
                      f"{p.activation}, {d} + 1 outputs ---- */"]
    width_in = 1
    for i, (w, b) in enumerate(p.hidden):
        n_out = w.shape[0]
        if i == 0:
            out.append(f"static const float pinstt_w0[{n_out}] = {c_array(w[:, 0])};")
            out.append(f"static const float pinstt_dz0[{n_out}] = {c_array(gain * w.T[0])};")
        else:
            out.append(f"static const float pinstt_w{i}[{n_out * width_in}] = "
                       f"{c_array(w.reshape(-1))};  /* (out, in) */")
        out.append(f"static const float pinstt_b{i}[{n_out}] = {c_array(b)};")
        width_in = n_out
    wc = (p.c_scale[:, None] * p.head_w[:d]).T  # (width, dim), as export folds it
    bc = p.c_offset + p.c_scale * p.head_b[:d]
    head = np.concatenate([wc.T, p.head_w[d][None, :]], axis=0)  # (dim + 1, width)
    out.append(f"static const float pinstt_head[{head.size}] = {c_array(head.reshape(-1))};"
               "  /* (dim + 1, width): c_scale-folded centre rows, then the radius row */")
    out.append(f"static const float pinstt_head_b[{d + 1}] = "
               f"{c_array(np.append(bc, p.head_b[d]))};")
    width = width_in
    body = [
        "",
        "/* c, r, dc/dt, dr/dt at t in float32, in the ONNX graph's operations */",
        f"static void pinstt_tube32(double t, float c[{d}], float *r, float dc[{d}], float *dr)",
        "{",
        f"    const float one = {c_float(1.0)};",
        f"    const float gain = {c_float(gain)};",
        "    const float tf = (float)t;",
        "    const float t_scaled = tf * gain;",
        "    const float s = t_scaled - one;",
        f"    float h[{max(width, 1)}], dh[{max(width, 1)}];",
        f"    float z[{max(width, 1)}], dz[{max(width, 1)}];",
        f"    float acc[{LANES}], dacc[{LANES}];",
        "    float a, hh, slope, sig, oms, zoms, inner, hw, o, dout;",
        "    float abs_zr, ex, one_ex, tail, relu, sp, r_scaled, sg, r_sig;",
        "    int i, j, l;",
        "    (void)hh; (void)sig; (void)oms; (void)zoms; (void)inner; (void)hw;",
    ]
    if not p.hidden:
        body += ["    h[0] = s;", f"    dh[0] = {c_float(gain)};"]
    for i, (w, _) in enumerate(p.hidden):
        n_out, n_in = w.shape
        body.append(f"    /* hidden layer {i}: {n_in} -> {n_out} */")
        body.append(f"    for (i = 0; i < {n_out}; ++i) {{")
        if i == 0:
            body += ["        hw = s * pinstt_w0[i];",
                     "        z[i] = hw + pinstt_b0[i];",
                     "        dz[i] = pinstt_dz0[i];", "    }"]
        else:
            body += [f"        const float *w = &pinstt_w{i}[i * {n_in}];",
                     f"        for (l = 0; l < {LANES}; ++l) {{ acc[l] = 0.0f; dacc[l] = 0.0f; }}"]
            body += _dot_loop(n_in, "w", [("h", "acc"), ("dh", "dacc")], "        ")
            body += [f"        z[i] = {_lane_sum('acc')} + pinstt_b{i}[i];",
                     f"        dz[i] = {_lane_sum('dacc')};", "    }"]
        body.append(f"    for (i = 0; i < {n_out}; ++i) {{")
        body += _activation(p.activation, "        ")
        body.append("    }")
    n_in = width if p.hidden else 1
    body += [
        f"    /* head: centre (scale folded in) and the radius's pre-activation zr */",
        f"    for (i = 0; i < {d + 1}; ++i) {{",
        f"        const float *w = &pinstt_head[i * {n_in}];",
        f"        for (l = 0; l < {LANES}; ++l) {{ acc[l] = 0.0f; dacc[l] = 0.0f; }}",
    ]
    body += _dot_loop(n_in, "w", [("h", "acc"), ("dh", "dacc")], "        ")
    body += [
        f"        o = {_lane_sum('acc')} + pinstt_head_b[i];",
        f"        dout = {_lane_sum('dacc')};",
        f"        if (i < {d}) {{ c[i] = o; dc[i] = dout; }}",
        "    }",
        "    /* o, dout: zr and dzr/dt, the last output */",
        "    /* softplus(zr) = relu(zr) + log(1 + exp(-|zr|)) */",
        "    abs_zr = o < 0.0f ? -o : o;",
        "    ex = (float)pinstt_m_exp((double)(-abs_zr));",
        "    one_ex = one + ex;",
        "    tail = (float)pinstt_m_log12((double)one_ex);",
        "    relu = o > 0.0f ? o : 0.0f;",
        "    sp = relu + tail;",
        f"    r_scaled = {c_float(p.r_scale)} * sp;",
        f"    *r = {c_float(p.r_floor)} + r_scaled;",
        "    sg = (float)pinstt_m_sigmoid((double)o);",
        f"    r_sig = {c_float(p.r_scale)} * sg;",
        "    *dr = r_sig * dout;",
        "}",
    ]
    return "\n".join(out + body) + "\n"
