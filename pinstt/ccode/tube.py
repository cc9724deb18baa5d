"""The tube network as C: float32, the operations of the graph of :mod:`pinstt.certify.export`.

Every float32 operation of the ONNX graph is one float32 operation here, on the same float32
constants (each float64 weight rounded once, the centre's scale folded into the head, the first
layer's derivative ``gain W0`` rounded as one constant), so the proven bound of
:mod:`pinstt.certify.float32` covers this code: its MatMul bound ``gamma_{n+1} (|x| |w| + |b|)``
holds for any summation order of the n products and the bias, with or without FMA; its Mul /
Add / Sub count one rounding each (an FMA rounds once where two are counted); Tanh is the
float32 routine of :mod:`pinstt.ccode.tanh32` and Sigmoid, Exp and Log the double routines of
:mod:`pinstt.ccode.mathlib` rounded once to float, each proven within the accuracy the bound
assumes.

Each layer computes its value and its time derivative together, a two-column product
``W [h, dh]``: every weight is loaded once for both. The outputs are padded to whole vectors of
``VEC`` floats (zero weights and bias; the padded values are never read), and the weights are
stored transposed in blocks of up to ``BLOCK`` outputs (for each input j, that block's weights
in a row), so each input adds ``h[j] * row`` to the block's accumulators (the bias first). A
block of fewer than four vectors splits the inputs over several accumulator sets (j modulo the
split), added pairwise at the end: enough independent sums to keep the multipliers busy. With
GCC or Clang on an AVX target the accumulators are vector-extension registers; elsewhere (or
with ``-DPINSTT_PLAIN_C``) plain C loops do the same sums in input order. Every order here is
one the MatMul bound covers.
"""

from __future__ import annotations

import numpy as np

from pinstt.ccode.literals import c_array, c_float
from pinstt.certify.params import NetParams

#: floats per vector (AVX's 256 bits; without AVX the same blocks run as plain C loops)
VEC = 8
#: outputs per block of accumulators (four vectors, and four more for the derivative)
BLOCK = 32

#: The vector type, its loads and stores, and the plain-C block (shared by every layer).
C_KERNELS = r"""
/* ---- the two-column product of a layer: z = b + W h and dz = W dh, one block of outputs ---- */
#if (defined(__GNUC__) || defined(__clang__)) && defined(__AVX__) && !defined(PINSTT_PLAIN_C)
#define PINSTT_VECTOR 1
typedef float pinstt_v8 __attribute__((vector_size(32)));
#define PINSTT_LD(v, p) memcpy(&(v), (p), sizeof(pinstt_v8))
#define PINSTT_ST(p, v) memcpy((p), &(v), sizeof(pinstt_v8))
/* a weight vector loaded once into a register serves both columns */
#define PINSTT_KEEP(v) __asm__("" : "+x"(v))
#define PINSTT_ALIGN __attribute__((aligned(32)))
#define PINSTT_INLINE static inline __attribute__((always_inline))
#else
#define PINSTT_ALIGN
#define PINSTT_INLINE static inline
#endif

/* outputs [0, bs) of one block: z = b + sum_j h[j] w[j bs + i], dz = sum_j dh[j] w[j bs + i] */
PINSTT_INLINE void pinstt_block_plain(int n_in, int bs, const float *w, const float *b,
                                      const float *h, const float *dh, float *z, float *dz)
{
    int i, j;
    for (i = 0; i < bs; ++i) {
        float acc = b[i], dacc = 0.0f;
        for (j = 0; j < n_in; ++j) {
            acc = acc + h[j] * w[j * bs + i];
            dacc = dacc + dh[j] * w[j * bs + i];
        }
        z[i] = acc;
        dz[i] = dacc;
    }
}
"""


def _padded(n: int) -> int:
    """``n`` rounded up to whole vectors."""
    return -(-n // VEC) * VEC


def _blocks(n_out: int) -> list[tuple[int, int]]:
    """(first output, vectors) of each block of a layer with ``n_out`` (padded) outputs."""
    per = BLOCK // VEC
    total = _padded(n_out) // VEC
    return [(VEC * v, min(per, total - v)) for v in range(0, total, per)]


def _split(vectors: int) -> int:
    """Accumulator sets over the inputs for a block of ``vectors`` vectors (at least 4 sums)."""
    return 1 if vectors >= 3 else (2 if vectors == 2 else 4)


def _blocked(w: np.ndarray) -> np.ndarray:
    """(n_out, n_in) weights as the flat blocked-transposed float64 array the C code reads."""
    n_out, n_in = w.shape
    pad = np.zeros((_padded(n_out), n_in))
    pad[:n_out] = w
    parts = [pad[k:k + VEC * v].T.reshape(-1) for k, v in _blocks(n_out)]
    return np.concatenate(parts)


def vector_block(vectors: int, split: int, n_in: int) -> str:
    """C of ``pinstt_block_<vectors>_<split>_<n_in>``: one block of ``n_in`` inputs by the vector
    extension, the inputs over ``split`` accumulator sets (j modulo split), added pairwise at
    the end."""
    name = f"pinstt_block_{vectors}_{split}_{n_in}"
    bs = VEC * vectors
    acc = [[f"a{s}_{q}" for q in range(vectors)] for s in range(split)]
    dacc = [[f"d{s}_{q}" for q in range(vectors)] for s in range(split)]
    lines = [f"PINSTT_INLINE void {name}(const float *w, const float *b, const float *h,",
             "                              const float *dh, float *z, float *dz)",
             "{",
             "    const pinstt_v8 zero = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};",
             "    pinstt_v8 " + ", ".join(x for row in acc + dacc for x in row) + ";",
             "    int j;"]
    for s in range(split):
        for q in range(vectors):
            if s == 0:
                lines.append(f"    PINSTT_LD({acc[s][q]}, b + {VEC * q});")
            else:
                lines.append(f"    {acc[s][q]} = zero;")
            lines.append(f"    {dacc[s][q]} = zero;")

    def step(s: int, offset: str) -> list[str]:
        out = [f"        {{ const float hs = h[j{offset}], ds = dh[j{offset}];",
               "          const pinstt_v8 hv = {hs, hs, hs, hs, hs, hs, hs, hs};",
               "          const pinstt_v8 dv = {ds, ds, ds, ds, ds, ds, ds, ds};",
               "          pinstt_v8 wv;"]
        for q in range(vectors):
            out.append(f"          PINSTT_LD(wv, w + (j{offset}) * {bs} + {VEC * q}); "
                       f"PINSTT_KEEP(wv); {acc[s][q]} = {acc[s][q]} + hv * wv; "
                       f"{dacc[s][q]} = {dacc[s][q]} + dv * wv;")
        out.append("        }")
        return out

    whole = n_in - n_in % split
    lines.append(f"    for (j = 0; j < {whole}; j += {split}) {{")
    for s in range(split):
        lines += step(s, f" + {s}" if s else "")
    lines.append("    }")
    for j in range(whole, n_in):  # the inputs beyond the last whole round go to set 0
        lines.append(f"    j = {j};")
        lines += step(0, "")
    sets = list(range(split))
    while len(sets) > 1:  # pairwise: set s += set s + half
        half = len(sets) // 2
        for s in range(half):
            for q in range(vectors):
                lines.append(f"    {acc[s][q]} = {acc[s][q]} + {acc[s + half][q]}; "
                             f"{dacc[s][q]} = {dacc[s][q]} + {dacc[s + half][q]};")
        sets = sets[:half]
    for q in range(vectors):
        lines.append(f"    PINSTT_ST(z + {VEC * q}, {acc[0][q]}); "
                     f"PINSTT_ST(dz + {VEC * q}, {dacc[0][q]});")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _layer_calls(name: str, n_out: int, n_in: int, src: str, dst: str, indent: str) -> list[str]:
    """C lines computing (dst, d + dst) of one layer from (src, d + src), block by block."""
    vec, plain = [], []
    base = 0
    for k, v in _blocks(n_out):
        args = f"{name} + {base}, {name}_b + {k}, {src}, d{src}, {dst} + {k}, d{dst} + {k}"
        vec.append(f"{indent}pinstt_block_{v}_{_split(v)}_{n_in}({args});")
        plain.append(f"{indent}pinstt_block_plain({n_in}, {VEC * v}, {name} + {base}, "
                     f"{name}_b + {k}, {src}, d{src}, {dst} + {k}, d{dst} + {k});")
        base += VEC * v * n_in
    return ["#ifdef PINSTT_VECTOR", *vec, "#else", *plain, "#endif"]


def _activation(kind: str, n: int, indent: str) -> list[str]:
    """C lines turning z[i], dz[i] into h[i], dh[i] exactly as the ONNX graph's nodes do."""
    lines = [f"{indent}for (i = 0; i < {n}; ++i) {{"]
    if kind == "tanh":
        lines += [f"{indent}    const float a = pinstt_m_tanh32(z[i]);",
                  f"{indent}    const float hh = a * a;",
                  f"{indent}    const float slope = one - hh;",
                  f"{indent}    h[i] = a;",
                  f"{indent}    dh[i] = slope * dz[i];"]
    else:
        lines += [f"{indent}    const float sig = (float)pinstt_m_sigmoid_act((double)z[i]);",
                  f"{indent}    const float a = z[i] * sig;",
                  f"{indent}    const float oms = one - sig;",
                  f"{indent}    const float zoms = z[i] * oms;",
                  f"{indent}    const float inner = one + zoms;",
                  f"{indent}    const float slope = sig * inner;",
                  f"{indent}    h[i] = a;",
                  f"{indent}    dh[i] = slope * dz[i];"]
    return lines + [f"{indent}}}"]


def _weights(name: str, values: np.ndarray, note: str = "") -> str:
    """A static const float array definition, aligned for vector loads."""
    return (f"static const float {name}[{values.size}] PINSTT_ALIGN = {c_array(values)};"
            + (f"  /* {note} */" if note else ""))


def _pad(values: np.ndarray) -> np.ndarray:
    """A vector of values padded with zeros to whole vectors."""
    out = np.zeros(_padded(values.size))
    out[:values.size] = values
    return out


def tube_source(p: NetParams) -> str:
    """C definitions of the weights and of ``static void pinstt_tube32(double t, ...)``."""
    gain = 2.0 / p.t_final
    d = p.dim
    wc = (p.c_scale[:, None] * p.head_w[:d]).T  # (width, dim), as export folds it
    bc = p.c_offset + p.c_scale * p.head_b[:d]
    head = np.concatenate([wc.T, p.head_w[d][None, :]], axis=0)  # (dim + 1, width)
    head_b = np.append(bc, p.head_b[d])
    layers = [(f"pinstt_w{i}", w, b) for i, (w, b) in enumerate(p.hidden)][1:]
    layers.append(("pinstt_head", head, head_b))
    shapes = sorted({(v, _split(v), w.shape[1]) for _, w, _ in layers
                     for _, v in _blocks(w.shape[0])})
    out: list[str] = [C_KERNELS, "#ifdef PINSTT_VECTOR",
                      *(vector_block(*shape) for shape in shapes), "#endif"]
    out.append(f"/* ---- the tube network: {len(p.hidden)} x {p.head_w.shape[1]} "
               f"{p.activation}, {d} + 1 outputs ---- */")
    if p.hidden:
        w0, b0 = p.hidden[0]
        out.append(_weights("pinstt_w0", _pad(w0[:, 0])))
        out.append(_weights("pinstt_dz0", _pad(gain * w0[:, 0])))
        out.append(_weights("pinstt_b0", _pad(b0)))
    for name, w, b in layers:
        note = ("blocked: c_scale-folded centre rows, then the radius row" if name == "pinstt_head"
                else "blocked")
        out.append(_weights(name, _blocked(w), f"{w.shape[0]} x {w.shape[1]}, {note}"))
        out.append(_weights(f"{name}_b", _pad(b)))
    widths = [w.shape[0] for w, _ in p.hidden] or [1]
    buf = _padded(max(max(widths), d + 1))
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
        f"    float h[{buf}] PINSTT_ALIGN, dh[{buf}] PINSTT_ALIGN;",
        f"    float z[{buf}] PINSTT_ALIGN, dz[{buf}] PINSTT_ALIGN;",
        "    float o, dout, abs_zr, ex, one_ex, tail, relu, sp, r_scaled, sg, r_sig;",
        "    int i;",
    ]
    if not p.hidden:
        body += ["    h[0] = s;", f"    dh[0] = {c_float(gain)};"]
    n_in = 1
    for i, (w, _) in enumerate(p.hidden):
        n_out = w.shape[0]
        body.append(f"    /* hidden layer {i}: {w.shape[1]} -> {n_out} */")
        if i == 0:
            body += [f"    for (i = 0; i < {_padded(n_out)}; ++i) {{",
                     "        const float hw = s * pinstt_w0[i];",
                     "        z[i] = hw + pinstt_b0[i];",
                     "        dz[i] = pinstt_dz0[i];", "    }"]
        else:
            body += _layer_calls(f"pinstt_w{i}", n_out, n_in, "h", "z", "    ")
        body += _activation(p.activation, _padded(n_out), "    ")
        n_in = n_out
    body.append("    /* head: centre (scale folded in) and the radius's pre-activation zr */")
    body += _layer_calls("pinstt_head", d + 1, n_in, "h", "z", "    ")
    body += [
        f"    for (i = 0; i < {d}; ++i) {{ c[i] = z[i]; dc[i] = dz[i]; }}",
        f"    o = z[{d}];",
        f"    dout = dz[{d}];",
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
