"""``tube.npz``: weights, architecture, provenance, as a numpy archive read without pickles.

The stages after training (verify, export, inspect) read it with numpy alone, so they never
import torch (about 2 s of start-up per stage). An artifact is data, never code: it is loaded
with ``allow_pickle=False``. Layout: ``meta`` and ``architecture`` (JSON strings) and one
float64 array ``w/<name>`` per entry of ``TubeNet.state_dict()`` (:mod:`pinstt.tube.params`).
Format version 1 was a torch file (``tube.pt``); it is refused by name.
"""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pinstt.artifacts import atomic_path, check_meta
from pinstt.errors import ArtifactError
from pinstt.tube.params import NetParams, architecture, net_params, params_from_state, state_arrays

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


def _check_file(path: Path) -> None:
    """Refuse a missing, empty, non-archive or torch-format (version 1) tube with a plain reason."""
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such tube; run 'pinstt train' first") from None
    except OSError as exc:
        raise ArtifactError(f"{path}: cannot read the tube ({exc.strerror})") from None
    if path.is_dir():
        raise ArtifactError(f"{path}: is a folder, expected a tube.npz written by 'pinstt train'")
    if size == 0:
        raise ArtifactError(f"{path}: not a loadable pinstt tube (an empty file); rerun "
                            "'pinstt train'")
    if not zipfile.is_zipfile(path):
        raise ArtifactError(f"{path}: not a loadable pinstt tube (not a file written by "
                            "'pinstt train'); give the tube.npz of this case")
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
    except (zipfile.BadZipFile, OSError, ValueError):
        names = []
    if any(n.endswith("data.pkl") for n in names):  # what torch.save writes
        from pinstt import __version__
        from pinstt.artifacts import FORMAT_VERSIONS

        raise ArtifactError(f"{path}: a torch file, as tube format version 1 (tube.pt) was; "
                            f"this pinstt {__version__} reads tube format version "
                            f"{FORMAT_VERSIONS['tube']} (tube.npz, no torch needed): rebuild it "
                            "with this pinstt ('pinstt train')")


def load_tube(path: str | Path) -> tuple[NetParams, dict[str, Any]]:
    """Load ``tube.npz`` as data (never code): its float64 weights and checked metadata."""
    path = Path(path)
    _check_file(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            if "meta" not in data.files:
                raise ArtifactError(f"{path}: not a pinstt tube (no metadata)")
            meta = json.loads(str(data["meta"]))
            meta = check_meta(meta, "tube", path)
            arch_text = str(data["architecture"]) if "architecture" in data.files else None
            state = {k[len(_WEIGHT):]: data[k] for k in data.files if k.startswith(_WEIGHT)}
    except ArtifactError:
        raise
    except ValueError as exc:  # bad JSON, or an object array that would need a pickle
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ArtifactError(f"{path}: not a loadable pinstt tube ({first[:160]}); rerun "
                            "'pinstt train'") from None
    except (KeyError, TypeError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise ArtifactError(f"{path}: not a loadable pinstt tube (truncated or damaged: "
                            f"{type(exc).__name__}); rerun 'pinstt train'") from None
    try:
        if arch_text is None:
            raise ValueError("no architecture")
        params = params_from_state(json.loads(arch_text), state)
    except (KeyError, TypeError, ValueError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ArtifactError(f"{path}: tube weights do not match its architecture ({first})") \
            from None
    return params, meta
