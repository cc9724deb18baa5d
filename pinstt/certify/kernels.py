"""The installed onnxruntime's float32 kernels (Tanh, Sigmoid, Exp, Log), measured exhaustively.

The float32 error bound (:mod:`pinstt.certify.float32`) models each elementwise kernel as accurate
to ``ABS + REL |f(x)|``. This module turns that model into a measurement: it runs the kernel as
a node of its own, in the session options every pinstt tube session uses (:func:`session_options`:
no fusion, so the tube graph runs the same kernels), on *every* float32 input of every binade
(sign and exponent: 2**23 floats) that meets the range the certificate needs, and compares each
output with a float64 reference. A binade's result is the largest ratio of the error (plus a
bound of the reference's own error) to the modelled accuracy.

Results are cached per binade under the user cache folder (platformdirs; ``XDG_CACHE_HOME`` on
Linux), in one file per installation: the key is the onnxruntime version, the name, size and
modification time of each of its native libraries, the CPU's model and instruction-set flags
(onnxruntime picks kernels by them), numpy's version, the accuracy model and :data:`METHOD`.
A file whose key or content digest does not match is ignored and measured again;
``PINSTT_KERNEL_CACHE=off`` measures every time. onnxruntime is imported only to measure.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import platform
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: version of the measurement itself (part of the cache key)
METHOD = 1
KERNELS = ("tanh", "sigmoid", "exp", "log")
#: floats per binade
BINADE = 1 << 23
#: below this exponent field (|x| < 2**-26) a kernel's exact value is within 2**-26 |x| of its
#: first Taylor terms, so a binade is judged from the output's extremes alone (no reference)
TINY_EXPONENT = 101
#: binades measured at once (threads; each holds about 100 MB of arrays)
WORKERS = max(1, min(4, os.cpu_count() or 1))
#: bound of the float64 reference's relative error (a few float64 ulps, with room)
_REF_REL = 2.0 ** -44


def session_options(threads: int = 1) -> Any:
    """onnxruntime session options of every pinstt session that runs a tube (TubeModel, export's
    probe, this measurement): basic graph optimisations only, so that no kernel is fused into
    another (at the extended level Tanh is fused into Gemm) and each node runs the kernel
    measured here."""
    from pinstt.util.imports import import_held

    ort = import_held("onnxruntime")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = int(threads)
    opts.inter_op_num_threads = 1
    opts.log_severity_level = 3
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_BASIC
    return opts


def _session(kernel: str) -> Any:
    """An onnxruntime session computing ``kernel`` of a (N,) float32 input, (N, 1) output."""
    from pinstt.util.imports import import_held

    ort = import_held("onnxruntime")
    import_held("onnx")
    from onnx import TensorProto, helper

    op = {"tanh": "Tanh", "sigmoid": "Sigmoid", "exp": "Exp", "log": "Log"}[kernel]
    graph = helper.make_graph(
        [helper.make_node(op, ["x"], ["y"])], f"pinstt_kernel_{kernel}",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N"])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N"])])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    return ort.InferenceSession(model.SerializeToString(), session_options(),
                                providers=["CPUExecutionProvider"])


def _reference(kernel: str, x: np.ndarray, negative: bool) -> np.ndarray:
    """float64 value of the kernel at float32 inputs x (one sign per call)."""
    if kernel == "tanh":
        t = np.expm1(-2.0 * np.abs(x))
        out = -t / (2.0 + t)
        return -out if negative else out
    if kernel == "sigmoid":
        e = np.exp(-np.abs(x))
        return e / (1.0 + e) if negative else 1.0 / (1.0 + e)
    if kernel == "exp":
        return np.exp(x)
    return np.log(x)


def binade_ids(lo: float, hi: float) -> list[int]:
    """Binades (sign << 8 | exponent field) holding every float32 in [lo, hi] (rounded out)."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ValueError(f"a finite range is needed, got [{lo}, {hi}]")
    lo32 = float(np.nextafter(np.float32(lo), np.float32(-np.inf))) if float(np.float32(lo)) > lo \
        else float(np.float32(lo))
    hi32 = float(np.nextafter(np.float32(hi), np.float32(np.inf))) if float(np.float32(hi)) < hi \
        else float(np.float32(hi))
    if not (math.isfinite(lo32) and math.isfinite(hi32)):
        raise ValueError(f"[{lo}, {hi}] reaches beyond the float32 range")

    def field(mag: float) -> int:
        return int(np.array(mag, dtype=np.float32).view(np.uint32)) >> 23

    out: list[int] = []
    if lo32 < 0:
        out += [256 | e for e in range(field(max(0.0, -hi32)), field(-lo32) + 1)]
    if hi32 >= 0:
        out += [e for e in range(field(max(0.0, lo32)), field(hi32) + 1)]
    return sorted(set(out))


def _accuracy(kernel: str) -> tuple[float, float]:
    from pinstt.certify.float32 import FUNC_ACCURACY

    return FUNC_ACCURACY[kernel]


def _tiny_bound(kernel: str, y: np.ndarray, e: int) -> list[float] | None:
    """[ratio, error] bounds of a binade with |x| < 2**-26 from the output's extremes, or None.

    There ``|tanh x| <= |x|``, ``|sigmoid x - 1/2| <= |x| / 4`` and ``|exp x - 1| <= |x|``, so the
    error is at most the output's largest distance from 0, 1/2 or 1 plus the binade's largest |x|
    (times 1/4 for sigmoid). None where that does not settle it (the exact check then runs).
    """
    if e >= TINY_EXPONENT or kernel == "log":
        return None
    abs_err, rel_err = _accuracy(kernel)
    top = 2.0 ** (e - 126)  # every |x| in the binade is below this
    ymin, ymax = float(np.min(y)), float(np.max(y))
    if not (math.isfinite(ymin) and math.isfinite(ymax)):
        return None
    if kernel == "tanh":
        err = max(abs(ymin), abs(ymax)) + top
        ratio = err / abs_err
    elif kernel == "sigmoid":
        err = max(abs(ymin - 0.5), abs(ymax - 0.5)) + top / 4
        ratio = err / (abs_err + rel_err * (0.5 - top / 4))
    else:  # exp of x <= 0
        err = max(abs(ymin - 1.0), abs(ymax - 1.0)) + top
        ratio = err / (rel_err * (1.0 - top))
    return [ratio, err] if ratio <= 1.0 else None


def _measure_binade(kernel: str, session: Any, mant: np.ndarray, bid: int) -> list[float]:
    """[max ratio, max |error|] of one binade (every one of its 2**23 float32 inputs)."""
    negative, e = bool(bid >> 8), bid & 0xFF
    if e == 0xFF:
        return [math.inf, math.inf]
    bits = mant | np.uint32((bid >> 8) << 31 | e << 23)
    x = bits.view(np.float32)
    step = 1 << 18  # cache-sized chunks (onnxruntime reuses its buffers)
    y = np.concatenate([session.run(None, {"x": x[i:i + step]})[0]
                        for i in range(0, x.size, step)])
    tiny = _tiny_bound(kernel, y, e)
    if tiny is not None:
        return tiny
    abs_err, rel_err = _accuracy(kernel)
    worst, worst_abs = 0.0, 0.0
    for start in range(0, x.size, step):
        x64 = x[start:start + step].astype(np.float64)
        ref = _reference(kernel, x64, negative)
        mag = np.abs(ref)
        err = np.abs(y[start:start + step].astype(np.float64) - ref) + _REF_REL * mag
        if not np.all(np.isfinite(err)):
            return [math.inf, math.inf]
        allowed = abs_err + rel_err * mag
        ratio = np.divide(err, allowed, out=np.where(err > 0, np.inf, 0.0), where=allowed > 0)
        worst = max(worst, float(np.max(ratio)))
        worst_abs = max(worst_abs, float(np.max(err)))
    return [worst, worst_abs]


def _ort_root() -> Path:
    """onnxruntime's package folder, found without importing it (verify must not load it when
    the cache already holds what it needs)."""
    import importlib.util

    spec = importlib.util.find_spec("onnxruntime")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("onnxruntime is not installed")
    return Path(list(spec.submodule_search_locations)[0])


def _native_libraries() -> list[Path]:
    """onnxruntime's compiled libraries (what computes the kernels)."""
    return sorted(p for p in (_ort_root() / "capi").glob("*")
                  if p.suffix in (".so", ".dylib", ".pyd", ".dll") or ".so." in p.name)


def ort_version() -> str:
    """The installed onnxruntime's version (from its distribution metadata, no import)."""
    from importlib.metadata import PackageNotFoundError, version

    for dist in ("onnxruntime", "onnxruntime-gpu"):
        try:
            return version(dist)
        except PackageNotFoundError:
            continue
    return "unknown"


def _cpu() -> str:
    """The CPU's model name and instruction-set flags (Linux), else the platform's processor."""
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return platform.processor()
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            fields.setdefault(k.strip(), v.strip())
    return f"{fields.get('model name', '')} | {' '.join(sorted(fields.get('flags', '').split()))}"


@functools.lru_cache(maxsize=1)
def _installation() -> dict[str, str]:
    """onnxruntime (version; each native library's name, size and modification time: a
    reinstalled or rebuilt onnxruntime is measured again), the CPU, numpy."""
    files = [f"{p.name}:{p.stat().st_size}:{p.stat().st_mtime_ns}" for p in _native_libraries()]
    return {"method": str(METHOD), "onnxruntime": ort_version(),
            "onnxruntime_libraries": hashlib.sha256("|".join(files).encode()).hexdigest(),
            "machine": platform.machine(),
            "cpu": hashlib.sha256(_cpu().encode()).hexdigest(),
            "numpy": np.__version__}


def installation_key() -> dict[str, str]:
    """What a cached measurement depends on: the installation and the accuracy model the ratios
    are measured against (pinstt.certify.float32.FUNC_ACCURACY)."""
    from pinstt.certify.float32 import FUNC_ACCURACY

    return {**_installation(), "model": json.dumps(FUNC_ACCURACY, sort_keys=True)}


def key_id(key: dict[str, str]) -> str:
    """A short name of an installation key (file name, certificate)."""
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def cache_file(key: dict[str, str]) -> Path:
    """The cache file of this installation in the user cache folder."""
    import platformdirs

    return Path(platformdirs.user_cache_dir("pinstt")) / f"kernels-{key_id(key)}.json"


def _digest(key: dict[str, str], results: dict[str, dict[str, list[float]]]) -> str:
    return hashlib.sha256(json.dumps({"key": key, "results": results}, sort_keys=True,
                                     allow_nan=True).encode()).hexdigest()


def _load(path: Path, key: dict[str, str]) -> dict[str, dict[str, list[float]]]:
    """Cached binades if the file is this installation's and intact, else nothing."""
    try:
        data = json.loads(path.read_text())
        results = data["results"]
        if data.get("key") != key or data.get("digest") != _digest(key, results):
            return {}
        return {k: {str(b): [float(v) for v in r] for b, r in results.get(k, {}).items()}
                for k in KERNELS}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def _store(path: Path, key: dict[str, str], results: dict[str, dict[str, list[float]]]) -> None:
    """Write the cache atomically; a cache that cannot be written is only slower next time."""
    from pinstt.files.artifacts import write_json

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, {"key": key, "digest": _digest(key, results), "results": results})
    except Exception:  # noqa: BLE001 - a read-only or full cache folder must not fail a proof
        pass


@dataclass(frozen=True)
class KernelMeasurement:
    """One kernel over the inputs a certificate needs: every float32 of ``binades``."""

    kernel: str
    lo: float
    hi: float
    binades: int
    #: largest error / (ABS + REL |f|) over those inputs, under the modelled accuracy
    max_ratio: float
    max_abs_error: float

    def as_json(self) -> dict[str, Any]:
        from pinstt.certify.checks import _finite

        abs_err, rel_err = _accuracy(self.kernel)
        return {"input_range": [self.lo, self.hi], "binades": self.binades,
                "floats_checked": self.binades * BINADE,
                "modelled_accuracy": {"abs": abs_err, "rel": rel_err},
                "max_error_over_modelled": _finite(self.max_ratio),
                "max_abs_error": _finite(self.max_abs_error)}


def measure(ranges: dict[str, tuple[float, float]], *, use_cache: bool = True
            ) -> dict[str, KernelMeasurement]:
    """Measure every kernel of ``ranges`` ({kernel: (lo, hi)}) over every float32 input there."""
    key = installation_key()
    path = cache_file(key)
    cached = _load(path, key) if use_cache else {k: {} for k in KERNELS}
    added = False
    mant = None
    out: dict[str, KernelMeasurement] = {}
    for kernel, (lo, hi) in ranges.items():
        try:
            ids = binade_ids(lo, hi)
        except ValueError:
            out[kernel] = KernelMeasurement(kernel, lo, hi, 0, math.inf, math.inf)
            continue
        done = cached.setdefault(kernel, {})
        missing = [b for b in ids if str(b) not in done]
        if missing:
            session = _session(kernel)
            mant = np.arange(BINADE, dtype=np.uint32) if mant is None else mant
            # binades in parallel: onnxruntime and numpy's ufuncs release the GIL
            with ThreadPoolExecutor(max_workers=WORKERS) as pool:
                for b, result in zip(missing, pool.map(
                        lambda bid: _measure_binade(kernel, session, mant, bid), missing)):
                    done[str(b)] = result
            added = True
        rows = [done[str(b)] for b in ids]
        out[kernel] = KernelMeasurement(kernel, float(lo), float(hi), len(ids),
                                        max(r[0] for r in rows),
                                        max(r[1] for r in rows))
    if added and use_cache:
        _store(path, key, cached)
    return out


def cache_disabled() -> bool:
    """``PINSTT_KERNEL_CACHE=off`` measures every time (nothing read or written)."""
    return os.environ.get("PINSTT_KERNEL_CACHE", "").lower() in ("off", "0", "no")


#: rounds of measure-and-widen before a bound is given up (the ranges grow with the accuracy)
WIDEN_ROUNDS = 4


def measured_bound(net: Any, cells: int) -> tuple[Any, dict[str, Any]]:
    """The float32 error bound with the kernels' accuracy measured on every input it needs.

    Under the modelled accuracy (FUNC_ACCURACY) first; a kernel the measurement finds less
    accurate is widened to what was measured (its ABS and REL scaled by the largest ratio, which
    then holds on every input measured), the bound recomputed and its new input ranges measured,
    until the model holds on all of them. Returns the bound and the record for the certificate;
    where no finite model holds, the bound is infinite (the float32 check then fails).
    """
    from pinstt.certify.float32 import FUNC_ACCURACY, float32_error_bound

    factors = {k: 1.0 for k in FUNC_ACCURACY}
    use_cache = not cache_disabled()
    for _ in range(WIDEN_ROUNDS):
        accuracy = {k: (a * factors[k], r * factors[k]) for k, (a, r) in FUNC_ACCURACY.items()}
        bound = float32_error_bound(net, cells, accuracy)
        found = measure(bound.kernel_inputs, use_cache=use_cache)
        short = {k: m.max_ratio for k, m in found.items() if not m.max_ratio <= factors[k]}
        if not short or not all(math.isfinite(v) for v in short.values()):
            break
        for k, ratio in short.items():
            factors[k] = float(f"{ratio * 1.0625:.3g}")  # rounded up, a little room
    holds = not short
    if not holds:
        from pinstt.certify.float32 import Float32Bound

        bound = Float32Bound(bound.t_lo, bound.t_hi, np.full_like(bound.cover, math.inf),
                             np.full_like(bound.rates, math.inf), bound.kernel_inputs, accuracy)
    # certificate text, fixed by the certificate format (a re-derived certificate must match an
    # earlier one): the module it names is this one, pinstt.certify.kernels
    record: dict[str, Any] = {
        "label": "measured",
        "how": "each kernel run by this onnxruntime on every float32 input of every binade "
               "meeting the range of computed inputs the bound needs, against a float64 "
               "reference (pinstt.tube.kernels)",
        "onnxruntime": ort_version(), "installation": key_id(installation_key()),
        "holds": holds, "kernels": {}}
    for k, m in found.items():
        entry = m.as_json()
        entry["accuracy_used"] = {"abs": accuracy[k][0], "rel": accuracy[k][1]}
        entry["status"] = ("within the model" if factors[k] == 1.0 and m.max_ratio <= 1.0 else
                           "widened to the measured accuracy" if m.max_ratio <= factors[k] else
                           "no finite accuracy holds")
        record["kernels"][k] = entry
    return bound, record
