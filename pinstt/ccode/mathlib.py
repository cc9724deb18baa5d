"""exp, tanh, sigmoid and log for the generated C code, in double, with a proven error bound.

The float32 error bound of the tube (:mod:`pinstt.certify.float32`) assumes each elementwise
function is accurate to ``ABS + REL |f|`` (its ``FUNC_ACCURACY``, 2-16 float32 units). The
generated code computes each such function in double with the routines below and rounds the
result once to float, so its error is at most ``u |f| + D`` with ``u = 2**-24`` and ``D`` the
double routine's own error, which is a million times smaller (``C_FUNC_ACCURACY``); the bound
therefore covers the generated code unchanged. The routines use no C library function (no libm,
no errno, no table), are branch-free and vectorise.

exp(y): y clamped to [-100, 100] branch-free as ``(|y + 100| - |y - 100|) / 2`` (off by at
most ``200 * 2**-53`` inside), ``y = k ln2 + r`` (Cody-Waite, ln2 split so ``k ln2_hi`` is exact;
its rounding ``<= 2**-53 (|y| + |k ln2_hi|)``), ``|r| <= 0.3466``, degree-11 Taylor polynomial of
``e^r`` by Horner (truncation ``e^0.35 0.35^12 / 12! < 9e-15``, rounding ``< 25 * 2**-53``),
times ``2**k`` built from the exponent bits (exact). In all, for |y| <= 100: relative error
below ``2.3e-14 + 2.3e-14 + 9e-15 + 3e-15 < EXP_REL = 1e-13``.

tanh(z) = ``1 - 2 / (exp(2z) + 1)``: for |2z| <= 100 the absolute error is at most
``EXP_REL / 2 + 4 * 2**-53 < 1e-13``; beyond, exp's clamp makes the result exactly +-1, within
``2 e^-100`` of tanh. sigmoid(z) = ``1 / (1 + exp(-z))``: absolute error ``< EXP_REL / 4 +
2**-52 < 1e-13`` for |z| <= 100 and ``< e^-100`` beyond. log(a) for a in [1, 2] (the softplus
tail's argument): ``2 atanh(s)``, ``s = (a - 1)/(a + 1) <= 1/3`` (a - 1 exact), series to
``s**25`` (truncation ``< (1/9)**13 / 27 / (8/9) < 2e-14`` relative), rounding ``< 40 * 2**-53``:
relative error ``< 1e-13``.

The network's activations need far less than that (the bound allows 2-16 float32 units), so they
use a shorter exp: the same reduction and a degree-8 Taylor polynomial (truncation ``e^0.3466
0.3466^9 / 9! < 2.9e-10`` of e^r, so below ``e^{2|r|} 0.3466^9 / 9! < 4.1e-10`` relative to
e^r; rounding and reduction as above, ``< 5e-14``): relative error below ``ACT_EXP_REL =
5e-10`` for |y| <= 100, and the silu activation's sigmoid from it: absolute error ``<=
ACT_EXP_REL / 4 + 2**-52 < SIGMOID_ACT_ABS = 2e-10`` (``e / (1 + e)**2 <= 1/4``), to which the
rounding to float adds ``u |f|`` (below). The tanh activation is float32 throughout, with its
own proof (:mod:`pinstt.ccode.tanh32`). The law's Psi and the radius's exp, sigmoid and log keep
the 1e-13 routines. As for the ONNX model, the bound's rounding model assumes no
float32 underflow: exp(-|z|) only underflows for |z| > 87, where it changes r by < 1e-38.
"""

from __future__ import annotations

from pinstt.ccode.tanh32 import C_SOURCE as TANH32_SOURCE
from pinstt.ccode.tanh32 import tanh32_accuracy

#: float32 unit round-off
U = 2.0 ** -24
#: proven error bounds of the double routines (relative for exp and log, absolute otherwise)
EXP_REL = 1e-13
TANH_ABS = 1e-13
SIGMOID_ABS = 1e-13
LOG_REL = 1e-13
#: the activations' shorter exp, and the sigmoid from it
ACT_EXP_REL = 5e-10
SIGMOID_ACT_ABS = 2e-10
#: (abs, rel) accuracy of each function *after* the rounding to float32, in the form of
#: :data:`pinstt.certify.float32.FUNC_ACCURACY`: ``|fl32(f_d(z)) - f(z)| <= ABS + REL |f(z)|``
#: (``|fl32(y) - y| <= u |y|`` and ``|y| <= |f| + D``); the sigmoid: the larger of its two
#: routines; tanh: the float32 activation's proven accuracy (pinstt.ccode.tanh32)
C_FUNC_ACCURACY: dict[str, tuple[float, float]] = {
    "tanh": tanh32_accuracy(),
    "sigmoid": (max(SIGMOID_ABS, SIGMOID_ACT_ABS) * (1 + U), U),
    "exp": (0.0, U + EXP_REL * (1 + U)),
    "log": (0.0, U + LOG_REL * (1 + U)),
}

#: The C source of the routines (static inline, prefix ``pinstt_m_``).
C_SOURCE = r"""
/* ---- exp, tanh, sigmoid, log in double: error bounds in pinstt/ccode/mathlib.py ---- */
static inline double pinstt_m_exp(double y)
{
    const double log2e = 0x1.71547652b82fep+0;
    const double shift = 0x1.8p+52;             /* 1.5 * 2^52: rounds to an integer */
    const double ln2_hi = 0x1.62e42fee00000p-1; /* k * ln2_hi is exact for |k| < 2^20 */
    const double ln2_lo = 0x1.a39ef35793c76p-33;
    double kd, r, p, scale;
    uint64_t bits;
    y = 0.5 * (fabs(y + 100.0) - fabs(y - 100.0));  /* clamp to [-100, 100], branch-free */
    kd = y * log2e + shift;
    memcpy(&bits, &kd, sizeof bits);
    kd = kd - shift;                            /* k = round(y / ln2) */
    r = (y - kd * ln2_hi) - kd * ln2_lo;        /* |r| <= 0.3466 */
    p = 0x1.ae64567f544e4p-26;                  /* 1/11! */
    p = p * r + 0x1.27e4fb7789f5cp-22;          /* 1/10! */
    p = p * r + 0x1.71de3a556c734p-19;          /* 1/9! */
    p = p * r + 0x1.a01a01a01a01ap-16;          /* 1/8! */
    p = p * r + 0x1.a01a01a01a01ap-13;          /* 1/7! */
    p = p * r + 0x1.6c16c16c16c17p-10;          /* 1/6! */
    p = p * r + 0x1.1111111111111p-7;           /* 1/5! */
    p = p * r + 0x1.5555555555555p-5;           /* 1/4! */
    p = p * r + 0x1.5555555555555p-3;           /* 1/3! */
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    bits = (bits - UINT64_C(0x4338000000000000) + UINT64_C(1023)) << 52;  /* 2^k */
    memcpy(&scale, &bits, sizeof scale);
    return p * scale;
}

/* exp(y) to 5e-10 relative (|y| <= 100; clamped beyond), for the network's activations */
static inline double pinstt_m_exp_act(double y)
{
    const double log2e = 0x1.71547652b82fep+0;
    const double shift = 0x1.8p+52;
    const double ln2_hi = 0x1.62e42fee00000p-1;
    const double ln2_lo = 0x1.a39ef35793c76p-33;
    double kd, r, p, scale;
    uint64_t bits;
    y = 0.5 * (fabs(y + 100.0) - fabs(y - 100.0));
    kd = y * log2e + shift;
    memcpy(&bits, &kd, sizeof bits);
    kd = kd - shift;
    r = (y - kd * ln2_hi) - kd * ln2_lo;
    p = 0x1.a01a01a01a01ap-16;                  /* 1/8! */
    p = p * r + 0x1.a01a01a01a01ap-13;          /* 1/7! */
    p = p * r + 0x1.6c16c16c16c17p-10;          /* 1/6! */
    p = p * r + 0x1.1111111111111p-7;           /* 1/5! */
    p = p * r + 0x1.5555555555555p-5;           /* 1/4! */
    p = p * r + 0x1.5555555555555p-3;           /* 1/3! */
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    bits = (bits - UINT64_C(0x4338000000000000) + UINT64_C(1023)) << 52;
    memcpy(&scale, &bits, sizeof scale);
    return p * scale;
}

static inline double pinstt_m_sigmoid_act(double z)
{
    return 1.0 / (1.0 + pinstt_m_exp_act(-z));
}

static inline double pinstt_m_tanh(double z)
{
    const double e = pinstt_m_exp(2.0 * z);
    return 1.0 - 2.0 / (e + 1.0);
}

static inline double pinstt_m_sigmoid(double z)
{
    return 1.0 / (1.0 + pinstt_m_exp(-z));
}

/* log(a) for a in [1, 2] */
static inline double pinstt_m_log12(double a)
{
    const double s = (a - 1.0) / (a + 1.0);
    const double s2 = s * s;
    double p = 1.0 / 25.0;
    p = p * s2 + 1.0 / 23.0;
    p = p * s2 + 1.0 / 21.0;
    p = p * s2 + 1.0 / 19.0;
    p = p * s2 + 1.0 / 17.0;
    p = p * s2 + 1.0 / 15.0;
    p = p * s2 + 1.0 / 13.0;
    p = p * s2 + 1.0 / 11.0;
    p = p * s2 + 1.0 / 9.0;
    p = p * s2 + 1.0 / 7.0;
    p = p * s2 + 1.0 / 5.0;
    p = p * s2 + 1.0 / 3.0;
    p = p * s2 + 1.0;
    return 2.0 * s * p;
}
"""
C_SOURCE += TANH32_SOURCE
