"""``tube.pt``: weights, architecture, provenance; loaded with ``weights_only=True``."""

from __future__ import annotations

import json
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
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def load_tube(path: str | Path) -> tuple[TubeNet, dict[str, Any]]:
    """Load ``tube.pt`` as data (never code) and rebuild the network; check its format."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such tube; run 'pinstt train' first") from None
    except Exception as exc:  # torch raises many types for corrupt or unsafe files
        raise ArtifactError(f"{path}: not a loadable pinstt tube ({type(exc).__name__}: "
                            f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if not isinstance(payload, dict) or "meta_json" not in payload:
        raise ArtifactError(f"{path}: not a pinstt tube (no metadata)")
    meta = check_meta(json.loads(payload["meta_json"]), "tube", path)
    try:
        net = TubeNet.from_architecture(json.loads(payload["architecture_json"]))
        net.load_state_dict(payload["state_dict"])
    except (KeyError, RuntimeError, TypeError, ValueError) as exc:
        raise ArtifactError(f"{path}: tube weights do not match its architecture ({exc})") from None
    net.eval()
    return net, meta
