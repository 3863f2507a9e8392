"""Signed, versioned byte frames: the control channel's wire format (no torch).

A frame wraps a payload (a torch-saved weight dict, or an ONNX model) for the trainer -> robot
topics ``/trainer/weights`` and ``/trainer/policy_onnx``::

    magic    8 bytes  what the payload is (WEIGHTS_MAGIC, ONNX_MAGIC)
    format   uint16   FRAME_FORMAT
    flags    uint16   bit 0: signed (the hmac field holds an HMAC-SHA256)
    version  uint64   policy version, 0..MAX_VERSION
    length   uint64   payload length, at most MAX_PAYLOAD
    sha256   32 bytes digest of magic, format, flags, version, length and the payload
    hmac     32 bytes HMAC-SHA256 (shared key) of the same bytes; zeros when unsigned
    payload

(big-endian header). The digest covers the header, so a relabelled version is a checksum
mismatch; it is integrity, not authentication (anyone can recompute a sha256): only the HMAC,
with a key shared by trainer and agents, authenticates a frame. Anything malformed, unsigned
where a key is required, or of the wrong kind raises :class:`WeightBlobError`.

Kept free of torch so that the ONNX agent backend checks its models with the same code.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from pathlib import Path

WEIGHTS_MAGIC = b"IVRLWB\x00\x01"
ONNX_MAGIC = b"IVRLOX\x00\x01"
_KINDS = {WEIGHTS_MAGIC: "weight blob", ONNX_MAGIC: "ONNX policy blob"}
FRAME_FORMAT = 2
_COVERED = struct.Struct(">8sHHQQ")  # magic, format, flags, version, length
_HEADER = struct.Struct(">8sHHQQ32s32s")  # ... + sha256 + hmac
HEADER_SIZE = _HEADER.size
FLAG_SIGNED = 1
#: versions travel in int32 actions and float32 needs records (exact below 2**24)
MAX_VERSION = 2**24 - 1
#: largest payload accepted (the actors here are ~0.1-1 MB); larger frames are rejected unread
MAX_PAYLOAD = 16 * 2**20
MAX_FRAME_BYTES = HEADER_SIZE + MAX_PAYLOAD


class WeightBlobError(ValueError):
    """A weight / ONNX blob is malformed (magic, format, checksum, length, signature) or does
    not fit the policy that should load it."""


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


def encode_frame(
    body: bytes, policy_version: int, key: bytes | None = None, magic: bytes = WEIGHTS_MAGIC
) -> bytes:
    """``body`` -> header + body, signed with ``key`` if given."""
    if not 0 <= int(policy_version) <= MAX_VERSION:
        raise WeightBlobError(f"policy version {policy_version} out of range 0..{MAX_VERSION}")
    flags = FLAG_SIGNED if key else 0
    covered = _COVERED.pack(magic, FRAME_FORMAT, flags, int(policy_version), len(body)) + body
    mac = sign(key, covered) if key else bytes(32)
    return (
        _HEADER.pack(
            magic,
            FRAME_FORMAT,
            flags,
            int(policy_version),
            len(body),
            hashlib.sha256(covered).digest(),
            mac,
        )
        + body
    )


def check_frame_header(blob: bytes, magic: bytes = WEIGHTS_MAGIC) -> int:
    """Check a frame's header only (type, size cap, magic, format, version range, length)
    -> policy version; cheap, so a receiver can refuse a frame before copying it."""
    what = _KINDS.get(magic, "blob")
    if not isinstance(blob, (bytes, bytearray, memoryview)):
        raise WeightBlobError(f"{what} must be bytes, got {type(blob).__name__}")
    if len(blob) > MAX_FRAME_BYTES:
        raise WeightBlobError(
            f"{what} of {len(blob)} bytes exceeds the cap of {MAX_FRAME_BYTES} bytes"
        )
    if len(blob) < HEADER_SIZE:
        raise WeightBlobError(f"{what} truncated: {len(blob)} bytes < header {HEADER_SIZE}")
    got, fmt, _, version, length, _, _ = _HEADER.unpack_from(blob)
    if got != magic:
        other = f" (a {_KINDS[got]})" if got in _KINDS else ""
        raise WeightBlobError(f"{what} has wrong magic {got!r}{other} (expected {magic!r})")
    if fmt != FRAME_FORMAT:
        raise WeightBlobError(f"{what} format {fmt} (this code reads {FRAME_FORMAT})")
    if version > MAX_VERSION:
        raise WeightBlobError(f"{what} version {version} out of range 0..{MAX_VERSION}")
    body = len(blob) - HEADER_SIZE
    if body != length:
        raise WeightBlobError(
            f"{what} payload is {body} bytes, header says {length} "
            f"({'truncated' if body < length else 'trailing bytes'})"
        )
    return int(version)


def decode_frame(
    blob: bytes, key: bytes | None = None, magic: bytes = WEIGHTS_MAGIC
) -> tuple[int, bytes]:
    """Check a frame -> (policy_version, payload bytes); raises WeightBlobError.

    With ``key`` the frame must carry a valid HMAC under it (unsigned or wrongly signed frames
    are rejected); without one the HMAC is not checked."""
    what = _KINDS.get(magic, "blob")
    version = check_frame_header(blob, magic)
    view = memoryview(blob)
    _, _, flags, _, _, digest, mac = _HEADER.unpack_from(view)
    covered = bytes(view[: _COVERED.size]) + bytes(view[HEADER_SIZE:])
    if hashlib.sha256(covered).digest() != digest:
        raise WeightBlobError(f"{what} checksum mismatch (sha256 of header and payload)")
    if flags & ~FLAG_SIGNED or (not flags & FLAG_SIGNED and mac != bytes(32)):
        raise WeightBlobError(
            f"{what} flags {flags:#x} / hmac field inconsistent (malformed header)"
        )
    if key is not None:
        if not flags & FLAG_SIGNED:
            raise WeightBlobError(
                f"unsigned {what} (this node requires blobs signed with its weights key)"
            )
        if not hmac.compare_digest(sign(key, covered), mac):
            raise WeightBlobError(
                f"{what} signature mismatch (HMAC-SHA256: another key, or tampered)"
            )
    return version, covered[_COVERED.size :]
