"""`pinstt robustness SPEC TRAJECTORY`: robustness at the first sample of a sampled trajectory.

The trajectory is a CSV file whose header starts with ``t`` (or ``time``) followed by one
column per signal component, matched by name (``x``, ``y`` or, for agents, ``a1.x``; extra
columns are ignored), or an NPZ file with arrays ``t`` (N,) and ``x`` (N, dim) in the spec's
component order. The time step must be uniform.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import zipfile
from pathlib import Path

import numpy as np

from pinstt.errors import TrajectoryError
from pinstt.stl import ir
from pinstt.stl.parser import parse_file
from pinstt.stl.semantics import robustness

HELP = "robustness of a sampled trajectory (CSV or NPZ) against a spec"

#: relative tolerance on the spacing of the time stamps
TIME_TOL = 1e-6
_TIME_NAMES = ("t", "time")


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
    """Read ``t`` (N,) and ``x`` (N, dim) from a CSV with a named header."""
    try:
        with path.open(newline="") as fh:
            rows = [(i, row) for i, row in enumerate(csv.reader(fh), start=1)
                    if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")]
    except FileNotFoundError:
        raise _fail(path, "no such trajectory file") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise _fail(path, f"cannot read CSV ({exc})") from None
    if not rows:
        raise _fail(path, "empty CSV; expected a header 't, " + ", ".join(layout.names()) + "'")
    header_line, header = rows[0]
    header = [h.strip() for h in header]
    if header[0].lower() not in _TIME_NAMES:
        raise _fail(path, f"line {header_line}: the first column must be 't' or 'time', "
                          f"got '{header[0]}'")
    seen: set[str] = set()
    for name in header:
        if name in seen:
            raise _fail(path, f"line {header_line}: duplicate column '{name}'")
        seen.add(name)
    missing = [n for n in layout.names() if n not in header]
    if missing:
        raise _fail(path, f"missing column{'s' if len(missing) > 1 else ''} "
                          f"{', '.join(repr(m) for m in missing)} for the spec's signal "
                          f"({', '.join(layout.names())}); the header has {', '.join(header)}")
    cols = [0] + [header.index(n) for n in layout.names()]
    data = np.empty((len(rows) - 1, len(cols)))
    for r, (line, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise _fail(path, f"line {line}: {len(row)} values but the header has {len(header)}")
        for j, c in enumerate(cols):
            try:
                data[r, j] = float(row[c])
            except ValueError:
                raise _fail(path, f"line {line}, column '{header[c]}': not a number: "
                                  f"'{row[c].strip()}'") from None
    return data[:, 0], data[:, 1:]


def _is_npy(path: Path) -> bool:
    """Whether ``path`` starts with the magic bytes of a single ``.npy`` array."""
    with path.open("rb") as handle:
        return handle.read(6) == b"\x93NUMPY"


def load_npz(path: Path, layout: ir.SignalLayout) -> tuple[np.ndarray, np.ndarray]:
    """Read ``t`` (N,) and ``x`` (N, dim) from an NPZ archive."""
    if not path.exists():
        raise _fail(path, "no such trajectory file")
    if path.is_dir() or not zipfile.is_zipfile(path):
        kind = "an empty file" if path.is_file() and path.stat().st_size == 0 else \
            "a single .npy array" if _is_npy(path) else "not an NPZ (zip) archive"
        raise _fail(path, f"cannot read NPZ: {kind}; expected an archive with arrays t (N,) and "
                          "x (N, dim), e.g. numpy.savez(path, t=t, x=x)")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise _fail(path, f"cannot read NPZ ({first})") from None
    for key in ("t", "x"):
        if key not in arrays:
            raise _fail(path, f"NPZ has no array '{key}' (it has: {', '.join(arrays) or 'nothing'}); "
                              "expected t (N,) and x (N, dim)")
    t, x = arrays["t"], arrays["x"]
    if t.ndim != 1:
        raise _fail(path, f"array t must have shape (N,), got {t.shape}")
    if x.ndim == 1 and layout.dim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape != (t.shape[0], layout.dim):
        raise _fail(path, f"array x must have shape (N, dim) = ({t.shape[0]}, {layout.dim}) for the "
                          f"spec's signal ({', '.join(layout.names())}), got {x.shape}")
    try:
        return t.astype(np.float64), x.astype(np.float64)
    except (TypeError, ValueError) as exc:
        raise _fail(path, f"arrays t and x must be numeric ({exc})") from None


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
    dt = float(t[-1] - t[0]) / (t.shape[0] - 1)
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
