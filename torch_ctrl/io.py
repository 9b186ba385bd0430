"""Atomic, verified files: ``summary.json`` and checkpoints.

A checkpoint is written to a temporary file and renamed into place, so a crash never leaves a
half-written file under the real name. Its payload carries a SHA-256 digest of the tensors and the
resolved config, so a damaged file or one from another configuration is refused, not loaded.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import torch

from torch_ctrl.errors import CheckpointError


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    _atomic_write_bytes(Path(path), (json.dumps(obj, indent=2, allow_nan=False) + "\n").encode())


def config_digest(config: dict) -> str:
    """Stable digest of the parts of a config that decide a checkpoint's shapes and meaning."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()


def save_checkpoint(path: Path, state: dict[str, Any], config: dict) -> None:
    """Save ``state`` (tensors, RNG states, counters) with ``config`` atomically.

    The file holds ``{"payload": bytes, "sha256": hex, "config_digest": hex}``; ``payload`` is the
    ``torch.save`` of ``{"state": state, "config": config}``.
    """
    buf = io.BytesIO()
    torch.save({"state": state, "config": config}, buf)
    payload = buf.getvalue()
    outer = io.BytesIO()
    torch.save({"payload": payload, "sha256": hashlib.sha256(payload).hexdigest(),
                "config_digest": config_digest(config)}, outer)
    _atomic_write_bytes(Path(path), outer.getvalue())


def load_checkpoint(path: Path, config: dict | None = None) -> dict[str, Any]:
    """Load and verify a checkpoint; with ``config``, refuse one written for another config.

    Raises ``CheckpointError`` naming the problem (missing, damaged, digest mismatch, config
    mismatch with the differing keys).
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        outer = torch.load(path, map_location="cpu", weights_only=False)
        payload = outer["payload"]
        digest = outer["sha256"]
    except Exception as exc:
        raise CheckpointError(f"checkpoint {path} is damaged or not a torch_ctrl checkpoint: "
                              f"{exc}") from exc
    if hashlib.sha256(payload).hexdigest() != digest:
        raise CheckpointError(f"checkpoint {path} is damaged: its SHA-256 digest does not match")
    inner = torch.load(io.BytesIO(payload), map_location="cpu", weights_only=False)
    if config is not None and config_digest(config) != outer["config_digest"]:
        saved = inner["config"]
        diff = sorted(k for k in set(saved) | set(config) if saved.get(k) != config.get(k))
        raise CheckpointError(f"checkpoint {path} was written for another configuration "
                              f"(differs in: {', '.join(diff) or 'unknown keys'})")
    return inner
