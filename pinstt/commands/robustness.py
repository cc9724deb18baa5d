"""`pinstt robustness SPEC TRAJECTORY`: robustness at the first sample of a sampled trajectory.

The trajectory is a CSV file whose header starts with ``t`` (or ``time``) followed by one
column per signal component, matched by name (``x``, ``y`` or, for agents, ``a1.x``; extra
columns are ignored), or an NPZ file with arrays ``t`` (N,) and ``x`` (N, dim) in the spec's
component order. The time step must be uniform.
"""

from __future__ import annotations

import argparse
import array
import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from pinstt.errors import TrajectoryError
from pinstt.files.inputs import TRAJECTORY_LIMIT, read_npz, read_text
from pinstt.stl import ir
from pinstt.stl.parser import parse_file
from pinstt.stl.semantics import robustness

HELP = "robustness of a sampled trajectory (CSV or NPZ) against a spec"

#: relative tolerance on the spacing of the time stamps
TIME_TOL = 1e-6
_TIME_NAMES = ("t", "time")
#: most samples a trajectory may have (the verifier's grid holds at most as many points)
MAX_SAMPLES = 2_000_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `pinstt robustness`."""
    parser.add_argument("spec", type=Path, metavar="SPEC", help=".stl spec file")
    parser.add_argument("trajectory", type=Path, metavar="TRAJECTORY",
                        help="CSV (header t,<components>) or NPZ (arrays t, x)")
    parser.add_argument("--json", action="store_true", help="print a JSON object")


def _fail(path: Path, message: str) -> TrajectoryError:
    """A trajectory error naming the file."""
    return TrajectoryError(f"{path}: {message}")


def load_csv(path: Path, layout: ir.SignalLayout) -> tuple[np.ndarray, np.ndarray]:
    """Read ``t`` (N,) and ``x`` (N, dim) from a CSV with a named header (streamed into
    arrays row by row; at most ``MAX_SAMPLES`` rows)."""
    text = read_text(path, "trajectory file", limit=TRAJECTORY_LIMIT, error=TrajectoryError)
    lines = csv.reader(io.StringIO(text, newline=""))
    header_line, header = 0, None
    values = array.array("d")
    cols: list[int] = []
    rows = 0
    try:
        for line, row in enumerate(lines, start=1):
            if not row or not any(c.strip() for c in row) or row[0].lstrip().startswith("#"):
                continue
            if header is None:
                header_line, header = line, [h.strip() for h in row]
                cols = _columns(path, header, header_line, layout)
                continue
            if len(row) != len(header):
                raise _fail(path, f"line {line}: {len(row)} values but the header has "
                                  f"{len(header)}")
            rows += 1
            if rows > MAX_SAMPLES:
                raise _fail(path, f"more than {MAX_SAMPLES} samples; resample it coarser (the "
                                  "robustness of a longer trajectory is evaluated in parts)")
            for c in cols:
                try:
                    values.append(float(row[c]))
                except ValueError:
                    raise _fail(path, f"line {line}, column '{header[c]}': not a number: "
                                      f"'{_clip(row[c].strip())}'") from None
    except csv.Error as exc:
        raise _fail(path, f"cannot read CSV ({exc})") from None
    if header is None:
        raise _fail(path, "empty CSV; expected a header 't, " + ", ".join(layout.names()) + "'")
    data = np.frombuffer(values, dtype=np.float64).reshape(rows, len(cols))
    return data[:, 0].copy(), data[:, 1:].copy()


def _clip(text: str) -> str:
    """A cell for a message: at most 40 characters."""
    return text if len(text) <= 40 else text[:37] + "..."


def _columns(path: Path, header: list[str], line: int, layout: ir.SignalLayout) -> list[int]:
    """The CSV columns of t and of each signal component, from the header; refused with the
    line when a name is missing or repeated."""
    if header[0].lower() not in _TIME_NAMES:
        raise _fail(path, f"line {line}: the first column must be 't' or 'time', "
                          f"got '{_clip(header[0])}'")
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise _fail(path, f"line {line}: duplicate column '{_clip(name)}'")
        seen.add(name)
    missing = [n for n in layout.names() if n not in header]
    if missing:
        shown = ", ".join(_clip(h) for h in header[:20]) + (", ..." if len(header) > 20 else "")
        raise _fail(path, f"missing column{'s' if len(missing) > 1 else ''} "
                          f"{', '.join(repr(m) for m in missing)} for the spec's signal "
                          f"({', '.join(layout.names())}); the header has {shown}")
    return [0] + [header.index(n) for n in layout.names()]


def load_npz(path: Path, layout: ir.SignalLayout) -> tuple[np.ndarray, np.ndarray]:
    """Read ``t`` (N,) and ``x`` (N, dim) from an NPZ archive."""
    hint = ("; expected an archive with arrays t (N,) and x (N, dim), e.g. "
            "numpy.savez(path, t=t, x=x)")
    _, arrays = read_npz(path, "trajectory file", limit=TRAJECTORY_LIMIT, error=TrajectoryError,
                         hint=hint)
    for key in ("t", "x"):
        if key not in arrays:
            names = ", ".join(_clip(k) for k in list(arrays)[:20]) or "nothing"
            raise _fail(path, f"NPZ has no array '{key}' (it has: {names}); "
                              "expected t (N,) and x (N, dim)")
    t, x = arrays["t"], arrays["x"]
    for key, values in (("t", t), ("x", x)):
        if values.dtype.kind not in "biuf":
            raise _fail(path, f"array {key} holds {values.dtype} values; expected real numbers"
                              + (" (a complex value has no robustness)"
                                 if values.dtype.kind == "c" else ""))
    if t.ndim != 1:
        raise _fail(path, f"array t must have shape (N,), got {t.shape}")
    if t.shape[0] > MAX_SAMPLES:
        raise _fail(path, f"{t.shape[0]} samples, more than {MAX_SAMPLES}; resample it coarser")
    if x.ndim == 1 and layout.dim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape != (t.shape[0], layout.dim):
        raise _fail(path, f"array x must have shape (N, dim) = ({t.shape[0]}, {layout.dim}) for the "
                          f"spec's signal ({', '.join(layout.names())}), got {x.shape}")
    return t.astype(np.float64), x.astype(np.float64)


def load_trajectory(path: Path, layout: ir.SignalLayout) -> tuple[np.ndarray, float, np.ndarray]:
    """Read a trajectory file: times (N,), the uniform step dt, and values (N, dim)."""
    if path.suffix.lower() == ".npz":
        t, x = load_npz(path, layout)
    else:
        t, x = load_csv(path, layout)
    names = ("t",) + layout.names()
    bad = np.argwhere(~np.isfinite(np.column_stack([t, x])))
    if bad.size:
        row, col = bad[0]
        raise _fail(path, f"sample {row} ({names[col]}) is not finite")
    if t.shape[0] < 2:
        raise _fail(path, f"{t.shape[0]} sample(s); at least two are needed to know the time step")
    steps = np.diff(t)
    dt = (float(t[-1]) - float(t[0])) / (t.shape[0] - 1)  # Python floats: inf, no warning
    if not math.isfinite(dt):
        raise _fail(path, f"time step {dt:g} s is not finite (times from {t[0]:g} to "
                          f"{t[-1]:g} s)")
    if not dt > 0 or np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise _fail(path, f"time does not increase: t[{k}] = {t[k]:g}, t[{k + 1}] = {t[k + 1]:g}")
    tol = TIME_TOL * dt + 1e-12 * float(np.max(np.abs(t)))
    if np.any(np.abs(steps - dt) > tol):
        differs = np.abs(steps - steps[0]) > 2 * tol
        k = int(np.argmax(differs)) if differs.any() else int(np.argmax(np.abs(steps - dt)))
        raise _fail(path, f"time step is not uniform: t[{k + 1}] - t[{k}] = {steps[k]:.9g} s but "
                          f"t[1] - t[0] = {steps[0]:.9g} s; resample on a uniform grid")
    return t, dt, x


def _json_number(x: float) -> float | str:
    """``x``, or ``"inf"`` / ``"-inf"`` (JSON has no infinities)."""
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def verdict(rho: float) -> str:
    """``satisfied`` (rho > 0), ``violated`` (rho < 0) or ``boundary`` (rho = 0)."""
    return "satisfied" if rho > 0 else "violated" if rho < 0 else "boundary"


def run(args: argparse.Namespace) -> int:
    """Evaluate and print rho at the first sample."""
    spec = parse_file(args.spec)
    t, dt, x = load_trajectory(args.trajectory, spec.layout)
    try:
        rho = float(robustness(spec, x, dt))
    except TrajectoryError as exc:
        raise _fail(args.trajectory, str(exc)) from None
    t0 = float(t[0])
    if args.json:
        print(json.dumps({"spec": str(args.spec), "trajectory": str(args.trajectory),
                          "t0": t0, "dt": dt, "samples": int(t.shape[0]),
                          "formula_horizon": ir.formula_horizon(spec.formula),
                          "rho": _json_number(rho), "satisfied": rho > 0,
                          "verdict": verdict(rho)}, allow_nan=False))
    else:
        at = "0" if t0 == 0 else f"t0 = {t0:g}"
        print(f"rho({at}) = {rho:.9g}  {verdict(rho)}")
    return 0
