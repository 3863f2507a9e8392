"""Checkpoint files and weight blobs.

Checkpoint (``*.pt``, a torch-saved dict of plain data and tensors, loadable with
``weights_only=True``), written atomically (tmp file in the same folder + fsync + ``os.replace``
+ fsync of the folder), so a kill never leaves a corrupt file at ``path``. Its fields beyond
``format_version`` (CHECKPOINT_FORMAT) and ``kind`` ('ivrl_ros.checkpoint') are the training
state's schema: see :mod:`ivrl_ros.learning.training_state`.

Weight blob (``bytes``, what the central trainer ships to robots)::

    magic    8 bytes  b'IVRLWB\\x00\\x01'
    format   uint16   BLOB_FORMAT
    version  uint64   policy version
    sha256   32 bytes digest of the payload
    length   uint64   payload length
    payload  torch-saved {'arch': signature dict, 'state': actor state_dict}

(big-endian header). Anything malformed or mismatched raises :class:`WeightBlobError`.
"""
from __future__ import annotations

import hashlib
import io
import os
import struct
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_FORMAT = 1
CHECKPOINT_KIND = "ivrl_ros.checkpoint"
BLOB_MAGIC = b"IVRLWB\x00\x01"
BLOB_FORMAT = 1
_HEADER = struct.Struct(">8sHQ32sQ")
HEADER_SIZE = _HEADER.size


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or of the wrong format."""


class WeightBlobError(ValueError):
    """A weight blob is malformed (magic, format, checksum, length) or does not fit the actor."""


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
        raise CheckpointError(f"{path}: checkpoint format {data.get('format_version')} "
                              f"(this code reads {CHECKPOINT_FORMAT})")
    return data


# --------------------------------------------------------------------------------- weight blobs
def encode_blob(payload: dict[str, Any], policy_version: int) -> bytes:
    """payload (plain data + tensors) -> header + torch-saved payload bytes."""
    buf = io.BytesIO()
    torch.save(payload, buf)
    body = buf.getvalue()
    header = _HEADER.pack(BLOB_MAGIC, BLOB_FORMAT, int(policy_version),
                          hashlib.sha256(body).digest(), len(body))
    return header + body


def decode_blob(blob: bytes) -> tuple[int, dict[str, Any]]:
    """Check and split a weight blob -> (policy_version, payload dict); raises WeightBlobError."""
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise WeightBlobError(f"weight blob must be bytes, got {type(blob).__name__}")
    blob = bytes(blob)
    if len(blob) < HEADER_SIZE:
        raise WeightBlobError(f"weight blob truncated: {len(blob)} bytes < header {HEADER_SIZE}")
    magic, fmt, version, digest, length = _HEADER.unpack_from(blob)
    if magic != BLOB_MAGIC:
        raise WeightBlobError(f"weight blob has wrong magic {magic!r} (expected {BLOB_MAGIC!r})")
    if fmt != BLOB_FORMAT:
        raise WeightBlobError(f"weight blob format {fmt} (this code reads {BLOB_FORMAT})")
    body = blob[HEADER_SIZE:]
    if len(body) != length:
        raise WeightBlobError(f"weight blob payload is {len(body)} bytes, header says {length} "
                              f"({'truncated' if len(body) < length else 'trailing bytes'})")
    if hashlib.sha256(body).digest() != digest:
        raise WeightBlobError("weight blob checksum mismatch (sha256 of payload)")
    try:
        payload = torch.load(io.BytesIO(body), map_location="cpu", weights_only=True)
    except Exception as e:
        raise WeightBlobError(f"weight blob payload unreadable ({type(e).__name__})") from None
    if not isinstance(payload, dict) or "arch" not in payload or "state" not in payload:
        raise WeightBlobError("weight blob payload lacks 'arch'/'state'")
    return int(version), payload


def blob_version(blob: bytes) -> int:
    """Policy version from a blob header (checks magic and length only)."""
    if len(blob) < HEADER_SIZE:
        raise WeightBlobError("weight blob truncated")
    magic, _, version, _, _ = _HEADER.unpack_from(bytes(blob[:HEADER_SIZE]))
    if magic != BLOB_MAGIC:
        raise WeightBlobError(f"weight blob has wrong magic {magic!r}")
    return int(version)
