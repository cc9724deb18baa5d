"""What hostile inputs cost pinstt now: time and peak memory until each is refused.

    python benchmarks/hostile_inputs.py

Each case runs ``pinstt`` in a fresh process (as a user would) and prints the exit code, the
wall time and the peak resident memory of that process (``ru_maxrss`` of the child), beside a
valid input of the same kind for reference. The inputs are made in a temporary folder: a YAML
alias bomb of 10^9 values, ``/dev/zero`` as the spec, an NPZ whose header declares a
10^6 x 10^6 array, a 300 MiB deflate bomb, and trajectories of 2e6 (the cap) and 1e7 rows.
"""

from __future__ import annotations

import io
import os
import platform
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "quadrotor.stl"
CASE = ROOT / "specs" / "quadrotor.yaml"


def run(argv: list[str]) -> tuple[int, float, float]:
    """(exit code, wall seconds, peak RSS in MiB) of ``pinstt argv`` in a fresh process."""
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "pinstt.commands.cli", *argv],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    return os.waitstatus_to_exitcode(status), wall, usage.ru_maxrss / 1024


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, array)
    return buffer.getvalue()


def make_inputs(d: Path, write: bool = True) -> list[tuple[str, list[str]]]:
    """The cases: (label, argv); with ``write``, their files are made in ``d``."""
    if write:
        _write(d)
    return _cases(d)


def _write(d: Path) -> None:
    """The hostile files."""
    lines = ["a: &a [x, x, x, x, x, x, x, x, x, x]"]
    for prev, name in zip("abcdefgh", "bcdefghi"):
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 10) + "]")
    (d / "bomb.yaml").write_text("\n".join(lines) + "\n" + CASE.read_text().replace(
        "spec: quadrotor.stl", f"spec: {SPEC}"))
    huge = io.BytesIO()
    np.lib.format.write_array_header_1_0(huge, {"descr": "<f8", "fortran_order": False,
                                                "shape": (10**6, 10**6)})
    t = np.arange(200) * 0.05
    with zipfile.ZipFile(d / "huge-header.npz", "w") as archive:
        archive.writestr("t.npy", _npy(t))
        archive.writestr("x.npy", huge.getvalue() + b"\0" * 64)
    with zipfile.ZipFile(d / "deflate-bomb.npz", "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("t.npy", _npy(t))
        with archive.open("x.npy", "w", force_zip64=True) as handle:
            for _ in range(300):
                handle.write(b"\0" * (1 << 20))
    for rows, name in ((2_000_000, "rows-2e6.npz"), (10_000_000, "rows-1e7.npz")):
        times = np.arange(rows) * 0.01
        np.savez(d / name, t=times, x=np.stack([np.sin(times), np.cos(times), 0 * times], 1))


def _cases(d: Path) -> list[tuple[str, list[str]]]:
    """(label, argv) of every case."""
    return [
        ("settings: shipped quadrotor.yaml (pinstt design)", ["design", "--case", str(CASE)]),
        ("settings: YAML alias bomb, 10^9 values", ["design", "--case", str(d / "bomb.yaml")]),
        ("spec: /dev/zero", ["check", "/dev/zero"]),
        ("trajectory: NPZ header declaring 10^12 floats", ["robustness", str(SPEC),
                                                           str(d / "huge-header.npz")]),
        ("trajectory: 300 MiB deflate bomb (292 KiB file)", ["robustness", str(SPEC),
                                                             str(d / "deflate-bomb.npz")]),
        ("trajectory: 2e6 rows NPZ (the cap)", ["robustness", str(SPEC), str(d / "rows-2e6.npz")]),
        ("trajectory: 1e7 rows NPZ (refused)", ["robustness", str(SPEC), str(d / "rows-1e7.npz")]),
    ]


def main() -> None:
    """Print the table (the inputs are made in another process, so that this one stays small:
    a child starts with its parent's peak memory)."""
    if len(sys.argv) == 3 and sys.argv[1] == "--make":
        make_inputs(Path(sys.argv[2]))
        return
    print(f"# {platform.machine()} {os.cpu_count()}-core, Python {platform.python_version()}")
    with tempfile.TemporaryDirectory() as folder:
        subprocess.run([sys.executable, __file__, "--make", folder], check=True)
        cases = make_inputs(Path(folder), write=False)
        print("| input | exit | wall s | peak MiB |")
        print("|---|---|---|---|")
        for label, argv in cases:
            code, wall, peak = run(argv)
            print(f"| {label} | {code} | {wall:.2f} | {peak:.0f} |")


if __name__ == "__main__":
    main()
