"""``tube.npz``: weights, architecture, provenance, as a numpy archive read without pickles.

The stages after training (verify, export, inspect) read it with numpy alone, so they never
import torch (about 2 s of start-up per stage). An artifact is data, never code: it is loaded
with ``allow_pickle=False``. Layout: ``meta`` and ``architecture`` (JSON strings) and one
float64 array ``w/<name>`` per entry of ``TubeNet.state_dict()`` (:mod:`pinstt.certify.params`).
Format version 1 was a torch file (``tube.pt``); it is refused by name.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pinstt.certify.params import (NetParams, architecture, net_params, params_from_state,
                                   state_arrays)
from pinstt.errors import ArtifactError
from pinstt.files.artifacts import atomic_path, check_meta
from pinstt.files.inputs import load_npz, read_input, text_of

if TYPE_CHECKING:
    from pinstt.tube.network import TubeNet

_WEIGHT = "w/"


def save_tube(path: str | Path, net: "TubeNet | NetParams", meta: dict[str, Any]) -> None:
    """Atomically write the tube's weights (float64) and metadata (plain arrays and strings)."""
    p = net_params(net)
    arrays = {_WEIGHT + k: np.ascontiguousarray(v, dtype=np.float64)
              for k, v in state_arrays(p).items()}
    buffer = io.BytesIO()  # serialised in memory: a full disk is then a plain OSError (ENOSPC)
    np.savez(buffer, meta=np.array(json.dumps(meta)),
             architecture=np.array(json.dumps(architecture(p))), **arrays)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buffer.getvalue())


_HINT = "; rerun 'pinstt train'"


def _check_archive(path: Path, data: bytes) -> None:
    """Refuse a torch-format (version 1) tube by name."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            names = archive.namelist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        return
    if any(n.endswith("data.pkl") for n in names):  # what torch.save writes
        from pinstt import __version__
        from pinstt.files.artifacts import FORMAT_VERSIONS

        raise ArtifactError(f"{path}: a torch file, as tube format version 1 (tube.pt) was; "
                            f"this pinstt {__version__} reads tube format version "
                            f"{FORMAT_VERSIONS['tube']} (tube.npz, no torch needed): rebuild it "
                            "with this pinstt ('pinstt train')")


def load_tube(path: str | Path) -> tuple[NetParams, dict[str, Any]]:
    """Load ``tube.npz`` as data (never code): its float64 weights and checked metadata."""
    path = Path(path)
    data = read_input(path, "tube", missing="; run 'pinstt train' first")
    _check_archive(path, data)
    arrays = load_npz(data, path, "loadable pinstt tube", hint=_HINT)
    if "meta" not in arrays:
        raise ArtifactError(f"{path}: not a pinstt tube (no metadata){_HINT}")
    try:
        meta = json.loads(text_of(arrays, "meta"))
        meta = check_meta(meta, "tube", path)
        arch_text = text_of(arrays, "architecture") if "architecture" in arrays else None
    except ArtifactError:
        raise
    except (KeyError, TypeError, ValueError, RecursionError) as exc:
        raise ArtifactError(f"{path}: not a loadable pinstt tube (its metadata is damaged: "
                            f"{type(exc).__name__}){_HINT}") from None
    state = {k[len(_WEIGHT):]: v for k, v in arrays.items() if k.startswith(_WEIGHT)}
    try:
        if arch_text is None:
            raise ValueError("no architecture")
        params = params_from_state(json.loads(arch_text), state)
    except (KeyError, TypeError, ValueError, AttributeError, RecursionError, IndexError) as exc:
        first = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise ArtifactError(f"{path}: tube weights do not match its architecture ({first})") \
            from None
    return params, meta
