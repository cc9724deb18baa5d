"""Compile a generated controller with the system C compiler and call it through ctypes.

:class:`CompiledController` is the compiled library as a Python object: the tube, one control
step, the law alone (for tests, benchmarks and the closed loop of :mod:`pinstt.ccode.loop`).
"""

from __future__ import annotations

import ctypes
import os
import shlex
import shutil
import subprocess
from pathlib import Path
import numpy as np

from pinstt.ccode.source import HEADER_NAME, SOURCE_NAME
from pinstt.errors import ArtifactError, ConfigError

#: flags of every build: ISO C99, without FMA contraction, never -ffast-math
CFLAGS = ("-std=c99", "-O2", "-ffp-contract=off")
#: the fast build for the CPU it runs on (vectors, FMA: both covered by the proven bound)
NATIVE_FLAGS = ("-O3", "-march=native", "-ffp-contract=fast")
_VEC = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_DBL = ctypes.c_double
_PTR = ctypes.POINTER(ctypes.c_double)


def find_compiler() -> list[str]:
    """The C compiler command: ``$CC`` if set, else ``cc``, ``gcc`` or ``clang`` on PATH."""
    if os.environ.get("CC"):
        return shlex.split(os.environ["CC"])
    for name in ("cc", "gcc", "clang"):
        found = shutil.which(name)
        if found:
            return [found]
    raise ConfigError("no C compiler found (cc, gcc or clang on PATH, or $CC): the generated "
                      "controller is compiled and checked before it is written or run")


def compile_shared(folder: Path, out_dir: Path, extra_flags: tuple[str, ...] = ()) -> Path:
    """Build ``folder/controller.c`` into a shared library in ``out_dir``; return its path."""
    source = folder / SOURCE_NAME
    if not source.is_file() or not (folder / HEADER_NAME).is_file():
        raise ArtifactError(f"{folder}: no {SOURCE_NAME} and {HEADER_NAME}; write them with "
                            "'pinstt export --controller'")
    lib = out_dir / "libpinstt_controller.so"
    cmd = [*find_compiler(), *CFLAGS, *extra_flags, "-fPIC", "-shared", "-I", str(folder),
           str(source), "-o", str(lib), "-lm"]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise ConfigError(f"{source}: the C compiler could not run ({exc})") from None
    if done.returncode != 0:
        message = (done.stderr or done.stdout).strip().splitlines()[:12]
        raise ArtifactError(f"{source}: does not compile with {' '.join(cmd[:1])} "
                            f"(exit {done.returncode}):\n  " + "\n  ".join(message))
    return lib


class CompiledController:
    """A compiled controller library: the tube and the law, one ctypes call per step.

    Parameters
    ----------
    lib_path: the shared library from :func:`compile_shared`.
    arm: whether it is the arm's law (inputs x, q, dq, J) rather than a point mass's (x, v).
    m, p: signal and input axes.
    """

    def __init__(self, lib_path: Path, *, arm: bool, m: int, p: int) -> None:
        """Load the library and declare the functions' C signatures."""
        self.lib = ctypes.CDLL(str(lib_path))
        self.arm, self.m, self.p = arm, int(m), int(p)
        lib = self.lib
        lib.pinstt_tube.argtypes = [_DBL, _VEC, _PTR, _VEC, _PTR]
        lib.pinstt_tube.restype = ctypes.c_int
        lib.pinstt_provenance.restype = ctypes.c_char_p
        if arm:
            lib.pinstt_control.argtypes = [_DBL, _VEC, _VEC, _VEC, _VEC, _VEC]
            lib.pinstt_control_ex.argtypes = [_DBL, _VEC, _VEC, _VEC, _VEC, _VEC, _VEC, _VEC,
                                              _VEC, _VEC]
            lib.pinstt_law.argtypes = [_DBL, _VEC, _DBL, _VEC, _DBL, _VEC, _VEC, _VEC, _VEC,
                                       _VEC, _VEC, _VEC, _VEC, _VEC]
            lib.pinstt_control_many.argtypes = [_DBL, ctypes.c_int, _VEC, _VEC, _VEC, _VEC, _VEC]
        else:
            lib.pinstt_control.argtypes = [_DBL, _VEC, _VEC, _VEC]
            lib.pinstt_control_ex.argtypes = [_DBL, _VEC, _VEC, _VEC, _VEC, _VEC, _VEC]
            lib.pinstt_law.argtypes = [_DBL, _VEC, _DBL, _VEC, _DBL, _VEC, _VEC, _VEC, _VEC,
                                       _VEC, _VEC]
            lib.pinstt_control_many.argtypes = [_DBL, ctypes.c_int, _VEC, _VEC, _VEC]
        for name in ("pinstt_control", "pinstt_control_ex", "pinstt_law", "pinstt_control_many"):
            getattr(lib, name).restype = ctypes.c_int

    @property
    def provenance(self) -> str:
        """The provenance record compiled into the library (JSON text)."""
        return self.lib.pinstt_provenance().decode()

    def tube(self, t: float) -> tuple[np.ndarray, float, np.ndarray, float]:
        """(c, r, dc, dr) of the compiled float32 tube at t."""
        c, dc = np.zeros(self.m), np.zeros(self.m)
        r, dr = ctypes.c_double(), ctypes.c_double()
        self.lib.pinstt_tube(float(t), c, ctypes.byref(r), dc, ctypes.byref(dr))
        return c, r.value, dc, dr.value

    def tube_many(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The compiled tube at every time of ``t`` (N,): c (N, m), r (N,), dc (N, m), dr (N,)."""
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        c, dc = np.zeros((t.size, self.m)), np.zeros((t.size, self.m))
        r, dr = np.zeros(t.size), np.zeros(t.size)
        for k, tk in enumerate(t):
            c[k], r[k], dc[k], dr[k] = self.tube(float(tk))
        return c, r, dc, dr

    def control_ex(self, t: float, *state: np.ndarray) -> tuple[int, list[np.ndarray]]:
        """One step: (status, [u, v_ref, e_v, gamma]) for a point mass from (x, v), or
        (status, [tau, v_ref, qdot_ref, e_v, gamma]) for the arm from (x, q, dq, jac)."""
        args = [np.ascontiguousarray(s, dtype=np.float64).reshape(-1) for s in state]
        outs = self._outputs()
        status = self.lib.pinstt_control_ex(float(t), *args, *outs)
        return int(status), outs

    def law(self, t: float, c: np.ndarray, r: float, dc: np.ndarray, dr: float,
            *state: np.ndarray) -> tuple[int, list[np.ndarray]]:
        """The compiled law alone on given tube values (outputs as :meth:`control_ex`)."""
        args = [np.ascontiguousarray(s, dtype=np.float64).reshape(-1) for s in state]
        outs = self._outputs()
        status = self.lib.pinstt_law(float(t), np.ascontiguousarray(c, dtype=np.float64),
                                     float(r), np.ascontiguousarray(dc, dtype=np.float64),
                                     float(dr), *args, *outs)
        return int(status), outs

    def _outputs(self) -> list[np.ndarray]:
        """Fresh output arrays of the control functions."""
        if self.arm:
            return [np.zeros(self.p), np.zeros(self.m), np.zeros(self.p), np.zeros(self.p),
                    np.zeros(self.p)]
        return [np.zeros(self.p), np.zeros(self.m), np.zeros(self.p), np.zeros(self.p)]
