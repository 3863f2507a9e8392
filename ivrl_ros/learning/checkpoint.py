"""Checkpoint files and weight blobs.

Checkpoint (``*.pt``, a torch-saved dict of plain data and tensors, loadable with
``weights_only=True``), written atomically (tmp file in the same folder + fsync + ``os.replace``
+ fsync of the folder), so a kill never leaves a corrupt file at ``path``. Its fields beyond
``format_version`` (CHECKPOINT_FORMAT) and ``kind`` ('ivrl_ros.checkpoint') are the training
state's schema: see :mod:`ivrl_ros.learning.training_state`.

Weight blob (``bytes``, what the central trainer ships to robots), format 2::

    magic    8 bytes  b'IVRLWB\\x00\\x01'
    format   uint16   BLOB_FORMAT
    flags    uint16   bit 0: signed (the hmac field holds an HMAC-SHA256)
    version  uint64   policy version, 0..MAX_VERSION
    length   uint64   payload length, at most MAX_BLOB_PAYLOAD
    sha256   32 bytes digest of magic, format, flags, version, length and the payload
    hmac     32 bytes HMAC-SHA256 (shared key) of the same bytes; zeros when unsigned
    payload  torch-saved {'arch': signature dict, 'state': actor state_dict}

(big-endian header). The digest covers the header, so a relabelled version is a checksum
mismatch; it is integrity, not authentication (anyone can recompute a sha256): only the HMAC,
with a key shared by trainer and agents, authenticates a blob. Anything malformed, unsigned
where a key is required, or mismatched raises :class:`WeightBlobError`.
"""
from __future__ import annotations

import hashlib
import hmac
import io
import os
import struct
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_FORMAT = 1
CHECKPOINT_KIND = "ivrl_ros.checkpoint"
BLOB_MAGIC = b"IVRLWB\x00\x01"
BLOB_FORMAT = 2
_COVERED = struct.Struct(">8sHHQQ")      # magic, format, flags, version, length
_HEADER = struct.Struct(">8sHHQQ32s32s")  # ... + sha256 + hmac
HEADER_SIZE = _HEADER.size
FLAG_SIGNED = 1
#: versions travel in int32 actions and float32 needs records (exact below 2**24)
MAX_VERSION = 2 ** 24 - 1
#: largest payload accepted (the actors here are ~0.1-1 MB); larger blobs are rejected unread
MAX_BLOB_PAYLOAD = 16 * 2 ** 20
MAX_BLOB_BYTES = HEADER_SIZE + MAX_BLOB_PAYLOAD
#: parameters of a loaded blob must lie within +-MAX_ABS_WEIGHT (trained ones are << 1e3)
MAX_ABS_WEIGHT = 1e4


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
def load_key(path: str | Path) -> bytes:
    """The shared HMAC key in ``path`` (raw bytes, surrounding whitespace stripped; at least 16
    bytes). Raises :class:`WeightBlobError` when it is missing or too short."""
    try:
        key = Path(path).read_bytes().strip()
    except OSError as e:
        raise WeightBlobError(f"weights key file {path}: {e.strerror}") from None
    if len(key) < 16:
        raise WeightBlobError(f"weights key file {path}: key is {len(key)} bytes, need >= 16")
    return key


def sign(key: bytes, data: bytes) -> bytes:
    """HMAC-SHA256 of ``data`` under ``key``."""
    return hmac.new(key, data, hashlib.sha256).digest()


def encode_blob(payload: dict[str, Any], policy_version: int, key: bytes | None = None) -> bytes:
    """payload (plain data + tensors) -> header + torch-saved payload bytes (signed with
    ``key`` if given)."""
    if not 0 <= int(policy_version) <= MAX_VERSION:
        raise WeightBlobError(f"policy version {policy_version} out of range 0..{MAX_VERSION}")
    buf = io.BytesIO()
    torch.save(payload, buf)
    body = buf.getvalue()
    covered = _COVERED.pack(BLOB_MAGIC, BLOB_FORMAT, FLAG_SIGNED if key else 0,
                            int(policy_version), len(body)) + body
    mac = sign(key, covered) if key else bytes(32)
    return _HEADER.pack(BLOB_MAGIC, BLOB_FORMAT, FLAG_SIGNED if key else 0, int(policy_version),
                        len(body), hashlib.sha256(covered).digest(), mac) + body


def check_blob_header(blob: bytes) -> int:
    """Check a blob's header only (type, size cap, magic, format, version range, length)
    -> policy version; cheap, so a receiver can refuse a blob before copying it."""
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise WeightBlobError(f"weight blob must be bytes, got {type(blob).__name__}")
    if len(blob) > MAX_BLOB_BYTES:
        raise WeightBlobError(f"weight blob of {len(blob)} bytes exceeds the cap of "
                              f"{MAX_BLOB_BYTES} bytes")
    if len(blob) < HEADER_SIZE:
        raise WeightBlobError(f"weight blob truncated: {len(blob)} bytes < header {HEADER_SIZE}")
    magic, fmt, _, version, length, _, _ = _HEADER.unpack_from(blob)
    if magic != BLOB_MAGIC:
        raise WeightBlobError(f"weight blob has wrong magic {magic!r} (expected {BLOB_MAGIC!r})")
    if fmt != BLOB_FORMAT:
        raise WeightBlobError(f"weight blob format {fmt} (this code reads {BLOB_FORMAT})")
    if version > MAX_VERSION:
        raise WeightBlobError(f"weight blob version {version} out of range 0..{MAX_VERSION}")
    body = len(blob) - HEADER_SIZE
    if body != length:
        raise WeightBlobError(f"weight blob payload is {body} bytes, header says {length} "
                              f"({'truncated' if body < length else 'trailing bytes'})")
    return int(version)


def decode_blob(blob: bytes, key: bytes | None = None) -> tuple[int, dict[str, Any]]:
    """Check and split a weight blob -> (policy_version, payload dict); raises WeightBlobError.

    With ``key`` the blob must carry a valid HMAC under it (unsigned or wrongly signed blobs
    are rejected); without one the HMAC is not checked."""
    version = check_blob_header(blob)
    view = memoryview(blob)
    _, _, flags, _, _, digest, mac = _HEADER.unpack_from(view)
    covered = bytes(view[:_COVERED.size]) + bytes(view[HEADER_SIZE:])
    if hashlib.sha256(covered).digest() != digest:
        raise WeightBlobError("weight blob checksum mismatch (sha256 of header and payload)")
    if flags & ~FLAG_SIGNED or (not flags & FLAG_SIGNED and mac != bytes(32)):
        raise WeightBlobError(f"weight blob flags {flags:#x} / hmac field inconsistent "
                              "(malformed header)")
    if key is not None:
        if not flags & FLAG_SIGNED:
            raise WeightBlobError("unsigned weight blob (this node requires blobs signed with "
                                  "its weights key)")
        if not hmac.compare_digest(sign(key, covered), mac):
            raise WeightBlobError("weight blob signature mismatch (HMAC-SHA256: another key, "
                                  "or tampered)")
    try:
        payload = torch.load(io.BytesIO(covered[_COVERED.size:]), map_location="cpu",
                             weights_only=True)
    except Exception as e:
        raise WeightBlobError(f"weight blob payload unreadable ({type(e).__name__})") from None
    if not isinstance(payload, dict) or "arch" not in payload or "state" not in payload:
        raise WeightBlobError("weight blob payload lacks 'arch'/'state'")
    return version, payload


def blob_version(blob: bytes) -> int:
    """Policy version from a blob header (checks the header only: see check_blob_header)."""
    return check_blob_header(blob)
