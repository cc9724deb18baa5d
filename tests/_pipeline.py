"""A case's whole stage chain run through the CLI in a scratch folder (shared test fixture)."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from pinstt.commands.cli import main

ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def built_case(root: Path, case: str, *, simulate: bool = False) -> Iterator[Path]:
    """Copy specs/ into ``root``, build every artifact of ``case`` there with ``pinstt`` (sample,
    train, verify, export and, with ``simulate``, the nominal run), and keep ``root`` the working
    directory until the block ends."""
    shutil.copytree(ROOT / "specs", root / "specs")
    old = os.getcwd()
    os.chdir(root)
    try:
        a, settings = f"artifacts/{case}", f"specs/{case}.yaml"
        steps = [["sample", "--case", settings, "-o", f"{a}/collocation.npz"],
                 ["train", "--case", settings, "--collocation", f"{a}/collocation.npz",
                  "-o", f"{a}/tube.npz", "--log", f"{a}/logs/train.mcap", "--quiet"],
                 ["verify", "--case", settings, "--tube", f"{a}/tube.npz",
                  "-o", f"{a}/certificate.json", "--log", f"{a}/logs/verify.mcap"],
                 ["export", "--case", settings, "--tube", f"{a}/tube.npz", "--certificate",
                  f"{a}/certificate.json", "-o", f"{a}/verified.onnx"]]
        if simulate:
            steps.append(["simulate", "--case", settings, "--tube", f"{a}/verified.onnx",
                          "--scenario", "nominal", "-o", f"{a}/sim/nominal.mcap"])
        for argv in steps:
            assert main(argv) == 0, argv
        yield root
    finally:
        os.chdir(old)
