"""Checkpoint files and weight blobs.

Checkpoint (``*.pt``, a torch-saved dict of plain data and tensors, loadable with
``weights_only=True``), written atomically (tmp file in the same folder + fsync + ``os.replace``
+ fsync of the folder), so a kill never leaves a corrupt file at ``path``. Its fields beyond
``format_version`` (CHECKPOINT_FORMAT) and ``kind`` ('ivrl_ros.checkpoint') are the training
state's schema: see :mod:`ivrl_ros.learning.training_state`.

Weight blob (``bytes``, what the central trainer ships to robots): a :mod:`blobs` frame with
magic ``WEIGHTS_MAGIC`` around a torch-saved ``{'arch': signature dict, 'state': actor
state_dict}`` (header layout, digest and HMAC: see :mod:`ivrl_ros.learning.deploy.blobs`). Anything
malformed, unsigned where a key is required, or mismatched raises :class:`WeightBlobError`.
"""

from __future__ import annotations

import io
import os
import pickle
from pathlib import Path
from typing import Any

import torch

from .deploy.blobs import (  # noqa: F401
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
from .deploy.blobs import FRAME_FORMAT as BLOB_FORMAT  # noqa: F401
from .deploy.blobs import MAX_PAYLOAD as MAX_BLOB_PAYLOAD  # noqa: F401

CHECKPOINT_FORMAT = 1
CHECKPOINT_KIND = "ivrl_ros.checkpoint"
BLOB_MAGIC = WEIGHTS_MAGIC
#: parameters of a loaded blob must lie within +-MAX_ABS_WEIGHT (trained ones are << 1e3)
MAX_ABS_WEIGHT = 1e4


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or of the wrong format (one line: the CLIs print
    it and exit 2; a node logs it)."""


class CheckpointMissingError(CheckpointError):
    """No file at the checkpoint path (or no checkpoint.pt in the run folder given)."""


class NotACheckpointError(CheckpointError):
    """The file is not an ivrl_ros checkpoint (another file type, damaged, or a foreign .pt)."""


class OnnxFileError(NotACheckpointError):
    """An ONNX model where a torch checkpoint was expected: the onnx backend acts from it."""


ZIP_MAGIC = b"PK\x03\x04"  # torch.save's (zip) format
PICKLE_MAGIC = b"\x80"  # torch's legacy format: a pickle protocol 2+ stream


def looks_like_onnx(path: Path, head: bytes) -> bool:
    """An ONNX model: the ``.onnx`` suffix, or a protobuf ModelProto's start (field 1,
    ``ir_version``, a small varint, then a further field tag)."""
    if path.suffix.lower() == ".onnx":
        return True
    return len(head) >= 3 and head[0] == 0x08 and head[1] < 0x80 and head[2] & 0x07 in (0, 2)


def _check_file(path: Path) -> None:
    """Refuse what cannot be a checkpoint before torch.load sees it (its errors run to a dozen
    lines and name no cause)."""
    if not path.exists():
        raise CheckpointMissingError(f"{path}: no such checkpoint")
    if not path.is_file():
        raise NotACheckpointError(f"{path}: not a file")
    with open(path, "rb") as f:
        head = f.read(8)
    if looks_like_onnx(path, head) and not head.startswith(ZIP_MAGIC):
        raise OnnxFileError(
            f"{path}: an ONNX model, not a torch checkpoint: act from it with the onnx backend "
            "(agent_node -p backend:=onnx, team --backend onnx); evaluating, exporting and "
            "resuming need the run's checkpoint.pt"
        )
    if not head:
        raise NotACheckpointError(f"{path}: an empty file, not a checkpoint")
    if not (head.startswith(ZIP_MAGIC) or head.startswith(PICKLE_MAGIC)):
        raise NotACheckpointError(
            f"{path}: not a checkpoint (not a torch file; checkpoints are the .pt files of a "
            "run folder: checkpoint.pt, best.pt)"
        )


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
    """Read a checkpoint written by :func:`save_checkpoint` (a file, or a run folder's
    checkpoint.pt); raises CheckpointMissingError, OnnxFileError or NotACheckpointError (all
    CheckpointError), each one line."""
    path = Path(path)
    if path.is_dir():
        if not (path / "checkpoint.pt").exists():
            raise CheckpointMissingError(f"{path}: no checkpoint.pt in this folder")
        path = path / "checkpoint.pt"
    _check_file(path)
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:  # a pickle with objects a weights-only load refuses
        raise NotACheckpointError(
            f"{path}: a torch file holding objects a safe (weights_only) load refuses: "
            "not an ivrl_ros checkpoint"
        ) from None
    except Exception as e:  # torch raises a zoo of types for a damaged file
        first = (str(e).strip().splitlines() or [""])[0].split(". ")[0][:160]
        raise NotACheckpointError(
            f"{path}: damaged checkpoint, e.g. cut short ({type(e).__name__}: {first})"
        ) from None
    if not isinstance(data, dict) or data.get("kind") != CHECKPOINT_KIND:
        raise NotACheckpointError(
            f"{path}: a torch file but not an ivrl_ros checkpoint (no kind {CHECKPOINT_KIND!r})"
        )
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
