"""``tube.pt``: weights, architecture, provenance; loaded with ``weights_only=True``."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import torch

from pinstt.artifacts import atomic_path, check_meta
from pinstt.errors import ArtifactError
from pinstt.tube.network import TubeNet


def save_tube(path: str | Path, net: TubeNet, meta: dict[str, Any]) -> None:
    """Atomically write the tube network and its metadata (plain tensors and strings only)."""
    payload = {
        "meta_json": json.dumps(meta),
        "architecture_json": json.dumps(net.architecture()),
        "state_dict": {k: v.detach().cpu().clone() for k, v in net.state_dict().items()},
    }
    buffer = io.BytesIO()  # serialised in memory: a full disk is then a plain OSError (ENOSPC)
    torch.save(payload, buffer)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buffer.getvalue())


def _read_payload(path: str | Path) -> Any:
    """The object stored in ``path`` by ``torch.save``, loaded as plain data only."""
    path = Path(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such tube; run 'pinstt train' first") from None
    except OSError as exc:
        raise ArtifactError(f"{path}: cannot read the tube ({exc.strerror})") from None
    if path.is_dir():
        raise ArtifactError(f"{path}: is a folder, expected a tube.pt written by 'pinstt train'")
    if size == 0:
        raise ArtifactError(f"{path}: not a loadable pinstt tube (an empty file); rerun "
                            "'pinstt train'")
    if not zipfile.is_zipfile(path):
        raise ArtifactError(f"{path}: not a loadable pinstt tube (not a file written by "
                            "'pinstt train'); give the tube.pt of this case")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # noqa: BLE001 - torch raises many types; its advice must not be shown
        raise ArtifactError(f"{path}: not a loadable pinstt tube (truncated, or it holds objects "
                            "other than tensors and strings, which are never loaded); rerun "
                            "'pinstt train'") from None


def load_tube(path: str | Path) -> tuple[TubeNet, dict[str, Any]]:
    """Load ``tube.pt`` as data (never code) and rebuild the network; check its format."""
    payload = _read_payload(path)
    if not isinstance(payload, dict) or not isinstance(payload.get("meta_json"), str):
        raise ArtifactError(f"{path}: not a pinstt tube (no metadata)")
    try:
        meta = json.loads(payload["meta_json"])
    except ValueError:
        raise ArtifactError(f"{path}: not a pinstt tube (its metadata is not JSON)") from None
    meta = check_meta(meta, "tube", path)
    try:
        net = TubeNet.from_architecture(json.loads(payload["architecture_json"]))
        net.load_state_dict(payload["state_dict"])
    except (KeyError, RuntimeError, TypeError, ValueError, AttributeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ArtifactError(f"{path}: tube weights do not match its architecture ({first})") \
            from None
    net.eval()
    return net, meta
