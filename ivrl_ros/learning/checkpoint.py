"""Checkpoint files and weight blobs.

Checkpoint (``*.pt``, a torch-saved dict of plain data and tensors, loadable with
``weights_only=True``), written atomically (tmp file in the same folder + fsync + ``os.replace``
+ fsync of the folder), so a kill never leaves a corrupt file at ``path``. Its fields beyond
``format_version`` (CHECKPOINT_FORMAT) and ``kind`` ('ivrl_ros.checkpoint') are the training
state's schema: see :mod:`ivrl_ros.learning.training_state`.

Weight blob (``bytes``, what the central trainer ships to robots): a :mod:`blobs` frame with
magic ``WEIGHTS_MAGIC`` around a torch-saved ``{'arch': signature dict, 'state': actor
state_dict}`` (header layout, digest and HMAC: see :mod:`ivrl_ros.learning.blobs`). Anything
malformed, unsigned where a key is required, or mismatched raises :class:`WeightBlobError`.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import torch

from .blobs import (  # noqa: F401
    FLAG_SIGNED,
    HEADER_SIZE,
    MAX_VERSION,
    WEIGHTS_MAGIC,
    WeightBlobError,
    check_frame_header,
    decode_frame,
    encode_frame,
    load_key,
    sign,
)
from .blobs import FRAME_FORMAT as BLOB_FORMAT  # noqa: F401
from .blobs import MAX_PAYLOAD as MAX_BLOB_PAYLOAD  # noqa: F401

CHECKPOINT_FORMAT = 1
CHECKPOINT_KIND = "ivrl_ros.checkpoint"
BLOB_MAGIC = WEIGHTS_MAGIC
#: parameters of a loaded blob must lie within +-MAX_ABS_WEIGHT (trained ones are << 1e3)
MAX_ABS_WEIGHT = 1e4


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or of the wrong format."""


# --------------------------------------------------------------------------------- checkpoints
def save_checkpoint(path: str | Path, data: dict[str, Any]) -> Path:
    """Write ``data`` to ``path`` atomically (tmp + fsync + os.replace + fsync of the folder)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = dict(data)
    payload.setdefault("format_version", CHECKPOINT_FORMAT)
    payload.setdefault("kind", CHECKPOINT_KIND)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            torch.save(payload, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    try:
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:  # pragma: no cover - platforms without directory fsync
        pass
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`; raises CheckpointError."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.pt"
    if not path.exists():
        raise CheckpointError(f"{path}: no such checkpoint")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises a zoo of types for a damaged file
        raise CheckpointError(f"{path}: unreadable checkpoint ({type(e).__name__}: {e})") from None
    if not isinstance(data, dict) or data.get("kind") != CHECKPOINT_KIND:
        raise CheckpointError(f"{path}: not an ivrl_ros checkpoint")
    if data.get("format_version") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"{path}: checkpoint format {data.get('format_version')} "
            f"(this code reads {CHECKPOINT_FORMAT})"
        )
    return data


# --------------------------------------------------------------------------------- weight blobs
def encode_blob(payload: dict[str, Any], policy_version: int, key: bytes | None = None) -> bytes:
    """payload (plain data + tensors) -> a weights frame around the torch-saved payload (signed
    with ``key`` if given)."""
    buf = io.BytesIO()
    torch.save(payload, buf)
    return encode_frame(buf.getvalue(), policy_version, key, WEIGHTS_MAGIC)


def check_blob_header(blob: bytes) -> int:
    """Check a weight blob's header only -> policy version (see blobs.check_frame_header)."""
    return check_frame_header(blob, WEIGHTS_MAGIC)


def decode_blob(blob: bytes, key: bytes | None = None) -> tuple[int, dict[str, Any]]:
    """Check and split a weight blob -> (policy_version, payload dict); raises WeightBlobError.

    With ``key`` the blob must carry a valid HMAC under it (unsigned or wrongly signed blobs
    are rejected); without one the HMAC is not checked."""
    version, body = decode_frame(blob, key, WEIGHTS_MAGIC)
    try:
        payload = torch.load(io.BytesIO(body), map_location="cpu", weights_only=True)
    except Exception as e:
        raise WeightBlobError(f"weight blob payload unreadable ({type(e).__name__})") from None
    if not isinstance(payload, dict) or "arch" not in payload or "state" not in payload:
        raise WeightBlobError("weight blob payload lacks 'arch'/'state'")
    return version, payload


def blob_version(blob: bytes) -> int:
    """Policy version from a blob header (checks the header only: see check_blob_header)."""
    return check_blob_header(blob)
